"""The one episode runner: every agent of the project (LCRS, heuristics, SB3 models) goes through it."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import gymnasium as gym

# Coverage levels whose first-reaching step is recorded (Fig. 5 uses 5 %, 10 %, ..., 80 %).
COVERAGE_MARKS: tuple[float, ...] = tuple(round(0.05 * k, 2) for k in range(1, 21))


@runtime_checkable
class Policy(Protocol):
    """What the runner needs of an agent. Fixed policies make ``observe`` a no-op."""

    def begin_episode(self, obs: Any) -> None:
        """Called after each reset with the first observation."""

    def act(self, obs: Any) -> int:
        """The action to take in ``obs``."""

    def observe(self, reward: float, next_obs: Any, terminated: bool, truncated: bool) -> None:
        """The outcome of the last action (learners learn here)."""


@dataclass
class EpisodeResult:
    """What one episode did. ``coverage`` and ``coverage_steps`` need ``info["coverage"]``."""

    steps: int
    ret: float
    terminated: bool
    truncated: bool
    coverage: float | None
    coverage_steps: dict[float, int] = field(default_factory=dict)
    """First step at which coverage reached each of COVERAGE_MARKS (only those reached)."""
    lower_bound_steps: int | None = None
    seconds: float = 0.0


def run_episode(env: gym.Env, policy: Policy, seed: int | None = None, max_steps: int | None = None) -> EpisodeResult:
    """Run one episode of ``policy`` in ``env``, from ``env.reset(seed=seed)`` to its end.

    ``max_steps`` (optional) truncates the episode early; the policy then sees
    ``truncated=True`` like a TimeLimit.
    """
    t0 = time.perf_counter()
    obs, info = env.reset(seed=seed)
    policy.begin_episode(obs)
    marks = COVERAGE_MARKS
    cov = info.get("coverage")
    reached: dict[float, int] = {}
    i_mark = 0
    if cov is not None:
        while i_mark < len(marks) and cov >= marks[i_mark]:
            reached[marks[i_mark]] = 0
            i_mark += 1
    steps, ret = 0, 0.0
    next_mark = marks[i_mark] if i_mark < len(marks) else 2.0
    terminated = truncated = False
    while not (terminated or truncated):
        action = policy.act(obs)
        obs, reward, terminated, truncated, info = env.step(action)
        steps += 1
        ret += reward
        if max_steps is not None and steps >= max_steps and not terminated:
            truncated = True
        policy.observe(reward, obs, terminated, truncated)
        if cov is not None:
            cov = info["coverage"]
            while cov >= next_mark:
                reached[next_mark] = steps
                i_mark += 1
                next_mark = marks[i_mark] if i_mark < len(marks) else 2.0
    return EpisodeResult(
        steps=steps,
        ret=float(ret),
        terminated=bool(terminated),
        truncated=bool(truncated),
        coverage=None if cov is None else float(cov),
        coverage_steps=reached,
        lower_bound_steps=info.get("lower_bound_steps"),
        seconds=time.perf_counter() - t0,
    )


def episode_seed(seed: int, episode: int) -> int:
    """The reset seed of episode ``episode`` of a run seeded ``seed``: independent of how the run was split."""
    import numpy as np

    return int(np.random.SeedSequence([seed, episode]).generate_state(1)[0])
