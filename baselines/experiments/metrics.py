"""The field's coverage metrics over runs (docs/metrics.md), and the per-agent summaries built from them.

Per-episode values are recorded by the episode runner (:class:`sweep_env.runner.EpisodeResult`): steps
(T80, or the steps at the time limit), path length, rotations, blocked moves, overlap, the first step at
each 5 % of coverage (so T90 and T99 where an episode ran that far), a coverage curve. Here they are averaged
the same way everywhere: over each run's last ``last`` episodes, then over runs (trials).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from baselines.experiments.protocol import CURVE_EVERY, TrialRecord, window_mean

MOTION_METRICS = ("path_px", "rotations", "blocked", "overlap")


def last_episodes(rec: TrialRecord, last: int) -> list[dict]:
    """A run's last ``last`` learning episodes (all of them if it has fewer)."""
    return rec.episodes[-last:] if last < len(rec.episodes) else rec.episodes


def _mean(values: list) -> float | None:
    vals = [v for v in values if v is not None]
    return float(np.mean(vals)) if vals else None


def episode_metrics(recs: list[TrialRecord], last: int) -> dict[str, float | None]:
    """``t80`` and the motion metrics: the mean over runs of each run's mean over its last ``last`` episodes.

    ``t80`` is the steps an episode took: to the goal, or to the time limit when cut, like every step count
    of the reports. The motion metrics are None for envs without them.
    """
    out: dict[str, float | None] = {"t80": _mean([_mean([e["steps"] for e in last_episodes(r, last)]) for r in recs])}
    for k in MOTION_METRICS:
        out[k] = _mean([_mean([e.get(k) for e in last_episodes(r, last)]) for r in recs])
    return out


def time_to(recs: list[TrialRecord], goal: float, last: int) -> tuple[float | None, float]:
    """(mean steps to reach coverage ``goal`` over the episodes that did, the share of episodes that did)."""
    key = f"{goal:.2f}"
    steps, reached = [], []
    for rec in recs:
        for e in last_episodes(rec, last):
            hit = e["coverage_steps"].get(key)
            reached.append(hit is not None)
            if hit is not None:
                steps.append(hit)
    return (float(np.mean(steps)) if steps else None), (float(np.mean(reached)) if reached else 0.0)


def mean_coverage_curve(recs: list[TrialRecord]) -> tuple[np.ndarray, ...] | None:
    """Coverage against steps: (steps, mean, min, max) over runs of each run's mean curve.

    A run's curve is the mean over its episodes that recorded one (its last learning episodes and its
    evaluation episodes); an episode that ended early holds its final coverage from then on. None if no
    episode recorded a curve.
    """
    per_run = []
    for rec in recs:
        curves = [e["curve"] for e in rec.episodes + rec.eval_episodes if e.get("curve")]
        if not curves:
            continue
        n = max(len(c) for c in curves)
        per_run.append(np.array([c + [c[-1]] * (n - len(c)) for c in curves]).mean(axis=0))
    if not per_run:
        return None
    n = max(len(c) for c in per_run)
    arr = np.array([np.concatenate([c, np.full(n - len(c), c[-1])]) for c in per_run])
    return CURVE_EVERY * np.arange(1, n + 1), arr.mean(axis=0), arr.min(axis=0), arr.max(axis=0)


@dataclass
class AgentSummary:
    """Table IV and the coverage metrics for one agent, over trials."""

    agent: str
    trials: int
    last_mean: float
    """T80: mean over trials of each trial's mean steps over its last ``last`` learning episodes."""
    last_std: float
    """Std over trials of those per-trial means (ddof 0)."""
    all_mean: float
    """The same over all learning episodes (the paper's Fig. 9 figure for Heuristics)."""
    completed: float
    """Fraction of learning episodes that reached the coverage goal."""
    eval_mean: float | None
    lower_bound: float
    last: int
    """The window: each run's last ``last`` episodes."""
    path_px: float | None = None
    rotations: float | None = None
    blocked: float | None = None
    overlap: float | None = None
    t90: float | None = None
    """Mean steps to 90 % coverage over the window's episodes that reached it (None: none did)."""
    t90_reached: float = 0.0
    t99: float | None = None
    t99_reached: float = 0.0
    final_coverage: float | None = None
    """Mean coverage at the end of the window's episodes (at the goal, or at the time limit)."""
    ratio_heuristic: float | None = None
    ratio_lower_bound: float = float("nan")


def summarize(records: list[TrialRecord], last: int = 100, reference: str = "heuristic") -> list[AgentSummary]:
    """Per-agent summaries, in the order agents first appear in ``records``."""
    by_agent: dict[str, list[TrialRecord]] = {}
    for r in records:
        by_agent.setdefault(r.agent, []).append(r)
    out = []
    for name, recs in by_agent.items():
        per_last = [window_mean(r, max(0, len(r.episodes) - last), len(r.episodes)) for r in recs]
        per_all = [window_mean(r, 0, len(r.episodes)) for r in recs]
        done = [e["terminated"] for r in recs for e in r.episodes]
        evals = [e["steps"] for r in recs for e in r.eval_episodes]
        lower = _mean([r.lower_bound_steps for r in recs])
        lower = float("nan") if lower is None else lower
        metrics = episode_metrics(recs, last)
        (t90, r90), (t99, r99) = time_to(recs, 0.9, last), time_to(recs, 0.99, last)
        s = AgentSummary(
            agent=name,
            trials=len(recs),
            last_mean=float(np.mean(per_last)),
            last_std=float(np.std(per_last)),
            all_mean=float(np.mean(per_all)),
            completed=float(np.mean(done)),
            eval_mean=float(np.mean(evals)) if evals else None,
            lower_bound=lower,
            last=last,
            **{k: metrics[k] for k in MOTION_METRICS},
            t90=t90,
            t90_reached=r90,
            t99=t99,
            t99_reached=r99,
            final_coverage=_mean([e["coverage"] for r in recs for e in last_episodes(r, last)]),
        )
        s.ratio_lower_bound = s.last_mean / lower
        out.append(s)
    ref = next((s for s in out if s.agent == reference), None)
    if ref is not None:
        for s in out:
            s.ratio_heuristic = s.last_mean / ref.last_mean
    return out
