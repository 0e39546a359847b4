"""Training (the paper's protocol: steps measured while learning) and frozen evaluation."""

from __future__ import annotations

import random
from collections.abc import Callable
from dataclasses import dataclass, field

import gymnasium as gym

from lcrs_agent.agent import LCRSAgent
from lcrs_agent.runner import EpisodeResult, episode_seed, run_episode

CSV_COLUMNS = ("episode", "steps", "return", "coverage", "n_macros", "max_macro_length", "seconds")


@dataclass
class EpisodeRecord:
    """One training or evaluation episode of an LCRS agent."""

    episode: int
    steps: int
    ret: float
    coverage: float | None
    n_macros: int
    max_macro_length: int
    seconds: float
    coverage_steps: dict[float, int] = field(default_factory=dict)
    lower_bound_steps: int | None = None
    terminated: bool = False
    truncated: bool = False

    def csv_row(self) -> list[object]:
        cov = "" if self.coverage is None else f"{self.coverage:.6f}"
        return [
            self.episode,
            self.steps,
            f"{self.ret:.6f}",
            cov,
            self.n_macros,
            self.max_macro_length,
            f"{self.seconds:.4f}",
        ]


def _record(episode: int, res: EpisodeResult, agent: LCRSAgent) -> EpisodeRecord:
    return EpisodeRecord(
        episode=episode,
        steps=res.steps,
        ret=res.ret,
        coverage=res.coverage,
        n_macros=agent.n_macros,
        max_macro_length=agent.max_macro_length,
        seconds=res.seconds,
        coverage_steps=res.coverage_steps,
        lower_bound_steps=res.lower_bound_steps,
        terminated=res.terminated,
        truncated=res.truncated,
    )


def train(
    env: gym.Env,
    agent: LCRSAgent,
    episodes: int,
    *,
    seed: int = 0,
    callback: Callable[[EpisodeRecord, LCRSAgent], bool | None] | None = None,
    progress: bool = False,
) -> list[EpisodeRecord]:
    """Run ``episodes`` more learning episodes; return one record per episode.

    Episode ``e`` (counted over the agent's life, ``agent.episodes``) resets the
    env with ``episode_seed(seed, e)``, so a run split by save/load resets
    exactly like an uninterrupted one. ``callback(record, agent)`` runs after
    each episode; returning False stops training.
    """
    if not (isinstance(episodes, int) and episodes >= 0):
        raise ValueError(f"episodes must be an integer >= 0, got {episodes!r}")
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=episodes, unit="ep")
    agent.learning = True
    records = []
    try:
        for _ in range(episodes):
            ep = agent.episodes
            res = run_episode(env, agent, seed=episode_seed(seed, ep))
            rec = _record(ep, res, agent)
            records.append(rec)
            if bar is not None:
                bar.update(1)
                bar.set_postfix(steps=rec.steps, macros=rec.n_macros)
            if callback is not None and callback(rec, agent) is False:
                break
    finally:
        if bar is not None:
            bar.close()
    return records


def evaluate(env: gym.Env, agent: LCRSAgent, episodes: int, *, seed: int = 10_000) -> list[EpisodeRecord]:
    """Run a frozen agent: macros applied as learned, no Q updates, no generation.

    Selection draws from its own RNG seeded ``seed``, so evaluating leaves the
    agent's training RNG, and so any later training, untouched.
    """
    if not (isinstance(episodes, int) and episodes >= 0):
        raise ValueError(f"episodes must be an integer >= 0, got {episodes!r}")
    saved_rng, saved_learning = agent.rng, agent.learning
    agent.rng, agent.learning = random.Random(seed), False
    try:
        records = [_record(e, run_episode(env, agent, seed=episode_seed(seed, e)), agent) for e in range(episodes)]
    finally:
        agent.rng, agent.learning = saved_rng, saved_learning
    return records
