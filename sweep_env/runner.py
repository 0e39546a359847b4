"""The one episode runner: every agent of the project (LCRS, heuristics, SB3 models) goes through it."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import gymnasium as gym
import numpy as np

# Coverage levels whose first-reaching step is recorded: 5 %, 10 %, ..., 100 % (Fig. 5 uses 5-80 %), and 99 %.
COVERAGE_MARKS: tuple[float, ...] = tuple(sorted({round(0.05 * k, 2) for k in range(1, 21)} | {0.99}))
FORWARD = 0  # SweepField-v0's forward action: the motion metrics below count it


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
    """What one episode did. ``coverage`` and ``coverage_steps`` need ``info["coverage"]``; the motion
    metrics (``forward`` ... ``gain_max_sum``) need SweepField's ``info`` (``gain_cells``, ``collided``, ...)."""

    steps: int
    ret: float
    terminated: bool
    truncated: bool
    coverage: float | None
    coverage_steps: dict[float, int] = field(default_factory=dict)
    """First step at which coverage reached each of COVERAGE_MARKS (only those reached)."""
    lower_bound_steps: int | None = None
    seconds: float = 0.0
    forward: int | None = None
    """Forward moves that moved the robot."""
    path_px: float | None = None
    """Length of the path its centre travelled, in px."""
    rotations: int | None = None
    blocked: int | None = None
    """Forward moves that an obstacle (or another robot) blocked."""
    gained: int | None = None
    """Cells swept by the moves (the start footprint not counted)."""
    gain_max_sum: int | None = None
    """Delta S_max summed over the forward moves that moved: what they would sweep with zero overlap."""
    curve: list[float] | None = None
    """Coverage after every ``curve_every`` steps (only when the runner was asked for it)."""
    coverage_at: dict[int, float] = field(default_factory=dict)
    """Coverage after each of the step counts the runner was asked for (``at_steps``); an episode that ended
    before one holds its final coverage there."""

    @property
    def overlap(self) -> float | None:
        """Overlap of the path: 1 - gained / gain_max_sum (docs/metrics.md); None without a forward move."""
        if not self.gain_max_sum:
            return None
        return 1.0 - self.gained / self.gain_max_sum


class EpisodeTracker:
    """Per-episode bookkeeping: steps, return, the step each coverage mark was first reached, motion metrics.

    ``run_episode`` feeds it; so does any loop we do not own (SB3's ``learn``),
    through :class:`TrackEpisodes`.
    """

    def __init__(self, info: dict[str, Any], curve_every: int | None = None, at_steps: tuple[int, ...] = ()) -> None:
        self.t0 = time.perf_counter()
        self.at_steps = at_steps
        self.coverage_at: dict[int, float] = {}
        self.steps, self.ret = 0, 0.0
        self.coverage = info.get("coverage")
        self.reached: dict[float, int] = {}
        self._i = 0
        self._next = 2.0
        if self.coverage is not None:
            self._advance()
        self.motion = "gain_cells" in info
        self.forward = self.rotations = self.blocked = self.gained = self.gain_max_sum = 0
        self.path = 0.0
        if self.motion:
            pos = info["position"]
            self._x, self._y = float(pos[0]), float(pos[1])
        self.curve_every = curve_every
        self.curve: list[float] | None = [] if curve_every else None

    def _advance(self) -> None:
        marks, cov = COVERAGE_MARKS, self.coverage
        while self._i < len(marks) and cov >= marks[self._i]:
            self.reached[marks[self._i]] = self.steps
            self._i += 1
        self._next = marks[self._i] if self._i < len(marks) else 2.0

    def step(self, action: Any, reward: float, info: dict[str, Any]) -> None:
        self.steps += 1
        self.ret += reward
        if self.coverage is not None:
            self.coverage = info["coverage"]
            if self.coverage >= self._next:
                self._advance()
        if self.motion:
            # a move: forward, or a continuous (forward, turn) pair that asks for any distance (steering.distance_of)
            if action == FORWARD if np.ndim(action) == 0 else float(action[0]) > -1.0:
                if info["collided"]:
                    self.blocked += 1
                else:
                    self.forward += 1
                    self.gained += info["gain_cells"]
                    self.gain_max_sum += info["gain_max"]
                    pos = info["position"]
                    x, y = float(pos[0]), float(pos[1])
                    self.path += math.hypot(x - self._x, y - self._y)
                    self._x, self._y = x, y
            else:
                self.rotations += 1
        if self.curve is not None and self.steps % self.curve_every == 0:
            self.curve.append(self.coverage)
        if self.steps in self.at_steps:
            self.coverage_at[self.steps] = self.coverage

    def result(self, terminated: bool, truncated: bool, info: dict[str, Any]) -> EpisodeResult:
        m = self.motion
        return EpisodeResult(
            steps=self.steps,
            ret=float(self.ret),
            terminated=bool(terminated),
            truncated=bool(truncated),
            coverage=None if self.coverage is None else float(self.coverage),
            coverage_steps=self.reached,
            lower_bound_steps=info.get("lower_bound_steps"),
            seconds=time.perf_counter() - self.t0,
            forward=self.forward if m else None,
            path_px=self.path if m else None,
            rotations=self.rotations if m else None,
            blocked=self.blocked if m else None,
            gained=self.gained if m else None,
            gain_max_sum=self.gain_max_sum if m else None,
            curve=self.curve,
            coverage_at={k: self.coverage_at.get(k, self.coverage) for k in self.at_steps}
            if self.coverage is not None
            else {},
        )


def run_episode(
    env: gym.Env,
    policy: Policy,
    seed: int | None = None,
    max_steps: int | None = None,
    curve_every: int | None = None,
    options: dict[str, Any] | None = None,
    at_steps: Callable[[dict[str, Any]], tuple[int, ...]] | tuple[int, ...] = (),
) -> EpisodeResult:
    """Run one episode of ``policy`` in ``env``, from ``env.reset(seed=seed, options=options)`` to its end.

    ``max_steps`` (optional) truncates the episode early; the policy then sees
    ``truncated=True`` like a TimeLimit. ``curve_every=k`` records the coverage
    after every k steps (:attr:`EpisodeResult.curve`); ``at_steps`` the coverage after those step counts
    (:attr:`EpisodeResult.coverage_at`), or a function of the reset's info that gives them.
    """
    obs, info = env.reset(seed=seed, options=options)
    policy.begin_episode(obs)
    tracker = EpisodeTracker(info, curve_every, at_steps(info) if callable(at_steps) else at_steps)
    terminated = truncated = False
    while not (terminated or truncated):
        action = policy.act(obs)
        obs, reward, terminated, truncated, info = env.step(action)
        tracker.step(action, reward, info)
        if max_steps is not None and tracker.steps >= max_steps and not terminated:
            truncated = True
        policy.observe(reward, obs, terminated, truncated)
    return tracker.result(terminated, truncated, info)


class TrackEpisodes(gym.Wrapper):
    """Records an :class:`EpisodeResult` for every episode that runs through the wrapped env."""

    def __init__(self, env: gym.Env, curve_every: int | None = None) -> None:
        super().__init__(env)
        self.results: list[EpisodeResult] = []
        self._tracker: EpisodeTracker | None = None
        self._curve_every = curve_every

    def reset(self, **kwargs: Any):
        obs, info = self.env.reset(**kwargs)
        self._tracker = EpisodeTracker(info, self._curve_every)
        return obs, info

    def step(self, action: Any):
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._tracker.step(action, float(reward), info)
        if terminated or truncated:
            self.results.append(self._tracker.result(terminated, truncated, info))
        return obs, reward, terminated, truncated, info


def episode_seed(seed: int, episode: int) -> int:
    """The reset seed of episode ``episode`` of a run seeded ``seed``: independent of how the run was split."""
    return int(np.random.SeedSequence([seed, episode]).generate_state(1)[0])
