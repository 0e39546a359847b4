"""Speed of SweepField-v0, printed as figures (not asserted): run ``python benchmarks/env_speed.py``.

All figures come from one process, so the ratios compare like with like:
SweepField-v0 against CartPole-v1 under uniform-random actions with resets,
field_size 800 against 200 (a step must cost O(robot), not O(field)),
reset time with a fresh and with a pinned layout, the native vector env's reset per env with a new layout each
time and over a cached set of layouts, and rgb_array frames/s.
"""

from __future__ import annotations

import argparse
import platform
import time

import gymnasium as gym
import numpy as np

import sweep_env  # noqa: F401  (registers SweepField-v0)
from sweep_env.speed import random_steps_per_second


def best_interleaved(envs: list[gym.Env], n_steps: int, rounds: int = 3) -> list[float]:
    """Best of ``rounds`` runs per env, the envs taking turns so all see the same machine state."""
    best = [0.0] * len(envs)
    for rep in range(rounds):
        for i, env in enumerate(envs):
            best[i] = max(best[i], random_steps_per_second(env, n_steps, seed=rep))
    return best


def reset_ms(env: gym.Env, n: int) -> float:
    env.reset(seed=0)
    t0 = time.perf_counter()
    for i in range(n):
        env.reset(seed=i + 1)
    return (time.perf_counter() - t0) / n * 1e3


def vector_reset_ms(n_envs: int, rounds: int, **kwargs) -> float:
    """ms per env of ``reset`` on a native vector env of ``n_envs`` (after one warm-up reset)."""
    envs = gym.make_vec("SweepField-v0", num_envs=n_envs, **kwargs)
    envs.reset(seed=0)
    t0 = time.perf_counter()
    for r in range(rounds):
        envs.reset(seed=(r + 1) * n_envs)
    return (time.perf_counter() - t0) / (rounds * n_envs) * 1e3


def render_fps(env: gym.Env, n: int) -> float:
    env.reset(seed=0)
    for _ in range(200):
        env.step(0)
    t0 = time.perf_counter()
    for _ in range(n):
        env.render()
    return n / (time.perf_counter() - t0)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--steps", type=int, default=100_000, help="random steps per measurement")
    args = p.parse_args()
    n = args.steps
    print(
        f"python {platform.python_version()}, numpy {np.__version__}, gymnasium {gym.__version__}, {platform.machine()}"
    )
    sweep, cart = best_interleaved([gym.make("SweepField-v0"), gym.make("CartPole-v1")], n)
    print(f"SweepField-v0 (default, new layout each reset): {sweep:10.0f} steps/s")
    print(f"CartPole-v1:                                    {cart:10.0f} steps/s")
    print(f"ratio SweepField / CartPole:                    {sweep / cart:10.2f}   (target >= 0.5)")
    small, large = best_interleaved(
        [
            gym.make("SweepField-v0", field_size=200, layout_seed=0),
            gym.make("SweepField-v0", field_size=800, layout_seed=0),
        ],
        n,
    )
    print(f"field_size 200: {small:10.0f} steps/s;  field_size 800: {large:10.0f} steps/s")
    print(f"ratio 800 / 200:                                {large / small:10.2f}   (target >= 0.8)")
    print(f"reset, new layout each time (layout_seed=None): {reset_ms(gym.make('SweepField-v0'), 30):8.1f} ms")
    pinned = reset_ms(gym.make("SweepField-v0", layout_seed=0), 300)
    print(f"reset, pinned layout (layout_seed=0):           {pinned:8.3f} ms")
    new = vector_reset_ms(64, 2)
    for _ in range(3):  # warm the cache: every layout of the set built once
        vector_reset_ms(64, 2, layout_seeds=range(64))
    cached = vector_reset_ms(64, 20, layout_seeds=range(64))
    print(f"vector env, N = 64, reset per env: new layouts {new:8.2f} ms; a cached set of 64 {cached:8.3f} ms")
    fps1 = render_fps(gym.make("SweepField-v0", render_mode="rgb_array", layout_seed=0), 300)
    fps2 = render_fps(gym.make("SweepField-v0", render_mode="rgb_array", layout_seed=0, render_scale=2), 100)
    print(f"rgb_array: {fps1:8.0f} frames/s at render_scale 1, {fps2:8.0f} at render_scale 2")


if __name__ == "__main__":
    main()
