"""The one episode runner: every agent of the project (LCRS, heuristics, SB3 models) goes through it."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import gymnasium as gym
import numpy as np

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


class EpisodeTracker:
    """Per-episode bookkeeping: steps, return, and the step each coverage mark was first reached.

    ``run_episode`` feeds it; so does any loop we do not own (SB3's ``learn``),
    through :class:`TrackEpisodes`.
    """

    def __init__(self, info: dict[str, Any]) -> None:
        self.t0 = time.perf_counter()
        self.steps, self.ret = 0, 0.0
        self.coverage = info.get("coverage")
        self.reached: dict[float, int] = {}
        self._i = 0
        self._next = 2.0
        if self.coverage is not None:
            self._advance()

    def _advance(self) -> None:
        marks, cov = COVERAGE_MARKS, self.coverage
        while self._i < len(marks) and cov >= marks[self._i]:
            self.reached[marks[self._i]] = self.steps
            self._i += 1
        self._next = marks[self._i] if self._i < len(marks) else 2.0

    def step(self, reward: float, info: dict[str, Any]) -> None:
        self.steps += 1
        self.ret += reward
        if self.coverage is not None:
            self.coverage = info["coverage"]
            if self.coverage >= self._next:
                self._advance()

    def result(self, terminated: bool, truncated: bool, info: dict[str, Any]) -> EpisodeResult:
        return EpisodeResult(
            steps=self.steps,
            ret=float(self.ret),
            terminated=bool(terminated),
            truncated=bool(truncated),
            coverage=None if self.coverage is None else float(self.coverage),
            coverage_steps=self.reached,
            lower_bound_steps=info.get("lower_bound_steps"),
            seconds=time.perf_counter() - self.t0,
        )


def run_episode(env: gym.Env, policy: Policy, seed: int | None = None, max_steps: int | None = None) -> EpisodeResult:
    """Run one episode of ``policy`` in ``env``, from ``env.reset(seed=seed)`` to its end.

    ``max_steps`` (optional) truncates the episode early; the policy then sees
    ``truncated=True`` like a TimeLimit.
    """
    obs, info = env.reset(seed=seed)
    policy.begin_episode(obs)
    tracker = EpisodeTracker(info)
    terminated = truncated = False
    while not (terminated or truncated):
        action = policy.act(obs)
        obs, reward, terminated, truncated, info = env.step(action)
        tracker.step(reward, info)
        if max_steps is not None and tracker.steps >= max_steps and not terminated:
            truncated = True
        policy.observe(reward, obs, terminated, truncated)
    return tracker.result(terminated, truncated, info)


class TrackEpisodes(gym.Wrapper):
    """Records an :class:`EpisodeResult` for every episode that runs through the wrapped env."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.results: list[EpisodeResult] = []
        self._tracker: EpisodeTracker | None = None

    def reset(self, **kwargs: Any):
        obs, info = self.env.reset(**kwargs)
        self._tracker = EpisodeTracker(info)
        return obs, info

    def step(self, action: Any):
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._tracker.step(float(reward), info)
        if terminated or truncated:
            self.results.append(self._tracker.result(terminated, truncated, info))
        return obs, reward, terminated, truncated, info


def episode_seed(seed: int, episode: int) -> int:
    """The reset seed of episode ``episode`` of a run seeded ``seed``: independent of how the run was split."""
    return int(np.random.SeedSequence([seed, episode]).generate_state(1)[0])
