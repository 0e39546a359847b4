"""Speed measurement shared by the benchmarks and the experiment logs: steps/s under uniform-random actions."""

from __future__ import annotations

import time

import gymnasium as gym
import numpy as np


def random_steps_per_second(env: gym.Env, n_steps: int, seed: int = 0) -> float:
    """Steps/s of ``n_steps`` uniform-random actions in ``env``, resetting at each episode's end."""
    space = env.action_space
    if isinstance(space, gym.spaces.Discrete):
        actions = np.random.default_rng(seed).integers(0, space.n, size=n_steps).tolist()
    else:  # continuous steering: uniform in the box
        actions = list(np.random.default_rng(seed).uniform(space.low, space.high, (n_steps, *space.shape)))
    env.reset(seed=seed)
    t0 = time.perf_counter()
    for a in actions:
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset()
    return n_steps / (time.perf_counter() - t0)


def cartpole_rate(n_steps: int = 50_000) -> float:
    """CartPole-v1 steps/s on this machine now: the yardstick that wall times are quoted beside."""
    return random_steps_per_second(gym.make("CartPole-v1"), n_steps)
