"""Training (the paper's protocol: steps measured while learning) and frozen evaluation."""

from __future__ import annotations

import random
from collections.abc import Callable
from dataclasses import dataclass

import gymnasium as gym

from lcrs_agent.agent import LCRSAgent
from sweep_env.runner import EpisodeResult, episode_seed, run_episode

CSV_COLUMNS = ("episode", "steps", "applications", "return", "coverage", "n_macros", "max_macro_length", "seconds")


@dataclass(kw_only=True)
class EpisodeRecord(EpisodeResult):
    """One training or evaluation episode of an LCRS agent: the runner's result and the agent's macro statistics."""

    episode: int
    applications: int
    """Macro applications in the episode, each closed by one eq. (19) update while learning
    (equal to ``steps`` for per-step SARSA: sarsa and sarsa_s)."""
    n_macros: int
    max_macro_length: int

    def csv_row(self) -> list[object]:
        cov = "" if self.coverage is None else f"{self.coverage:.6f}"
        return [
            self.episode,
            self.steps,
            self.applications,
            f"{self.ret:.6f}",
            cov,
            self.n_macros,
            self.max_macro_length,
            f"{self.seconds:.4f}",
        ]


def _run(env: gym.Env, agent: LCRSAgent, episode: int, seed: int, curve_every: int | None = None) -> EpisodeRecord:
    """One episode through the runner, recorded with the agent's macro statistics."""
    applied = agent.applied
    res = run_episode(env, agent, seed=seed, curve_every=curve_every)
    return EpisodeRecord(
        **vars(res),
        episode=episode,
        applications=agent.applied - applied,
        n_macros=agent.n_macros,
        max_macro_length=agent.max_macro_length,
    )


def train(
    env: gym.Env,
    agent: LCRSAgent,
    episodes: int,
    *,
    seed: int = 0,
    callback: Callable[[EpisodeRecord, LCRSAgent], bool | None] | None = None,
    progress: bool = False,
    curve_every: int | None = None,
) -> list[EpisodeRecord]:
    """Run ``episodes`` more learning episodes; return one record per episode.

    Episode ``e`` (counted over the agent's life, ``agent.episodes``) resets the
    env with ``episode_seed(seed, e)``, so a run split by save/load resets
    exactly like an uninterrupted one. ``callback(record, agent)`` runs after
    each episode; returning False stops training. ``curve_every=k`` records
    each episode's coverage after every k steps.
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
            rec = _run(env, agent, ep, episode_seed(seed, ep), curve_every)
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


def evaluate(
    env: gym.Env, agent: LCRSAgent, episodes: int, *, seed: int = 10_000, curve_every: int | None = None
) -> list[EpisodeRecord]:
    """Run a frozen agent: macros applied as learned, no Q updates, no generation.

    Selection draws from its own RNG seeded ``seed``, so evaluating leaves the
    agent's training RNG, and so any later training, untouched.
    """
    if not (isinstance(episodes, int) and episodes >= 0):
        raise ValueError(f"episodes must be an integer >= 0, got {episodes!r}")
    saved = agent.rng, agent.learning, agent.applied
    agent.rng, agent.learning = random.Random(seed), False
    try:
        records = [_run(env, agent, e, episode_seed(seed, e), curve_every) for e in range(episodes)]
    finally:
        agent.rng, agent.learning, agent.applied = saved
    return records
