"""The paper's three experiments (sections IV-V) as runs for :mod:`baselines.experiments.jobs`, and their analysis.

Experiment 1: LCRS at theta = 0, 5, ..., 100 % (Fig. 4), and for theta = 100 %
vs 50 % the ratio of the steps needed to reach each sweeping rate (Fig. 5).
Experiment 2: LCRS, sarsa_s, sarsa_m, sarsa at theta = 100 % (Table IV).
Experiment 3: LCRS vs Heuristics over episodes 0-199 (Fig. 9), with
RandomBounce, DQN and PPO on the same budget and the zero-overlap lower bound.
Fig. 6: the field at task completion of a trained LCRS agent.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from baselines.experiments.jobs import RunSpec
from baselines.experiments.protocol import TrialRecord

# The paper's own numbers (NOTES.md).
PAPER_TABLE4 = {"lcrs": 4490, "sarsa_s": 6000, "sarsa_m": 6360, "sarsa": 7320}
PAPER_FIG4_MIN = 4470  # mean steps, episodes 100-199, at theta = 100 %
PAPER_HEURISTICS = 5560  # mean steps, episodes 0-199
PAPER_LCRS_0_199 = 4490
VARIANTS = ("lcrs", "sarsa_s", "sarsa_m", "sarsa")
HEURISTICS = ("heuristic", "random_bounce")
DEEP = ("dqn", "ppo")
FIG5_MARKS = tuple(round(0.05 * k, 2) for k in range(1, 17))  # 5 % ... 80 %


@dataclass(frozen=True)
class Plan:
    """What a reproduction runs. ``FULL`` is the paper's protocol; ``QUICK`` a first look."""

    name: str = "full"
    trials: int = 10
    episodes: int = 200
    thetas: tuple[float, ...] = tuple(round(0.05 * i, 2) for i in range(21))
    deep_trials: int = 3
    deep_steps: int | None = None
    """SB3 budget per trial; None: the steps of the LCRS (theta = 100 %) run of the same trial."""
    env_kwargs: dict[str, Any] = field(default_factory=lambda: {"max_episode_steps": 30_000})
    """30k steps truncate only policies that never finish (the deterministic Heuristic loops for ever)."""

    @property
    def window(self) -> tuple[int, int]:
        """The episodes Fig. 4, Fig. 5 and Table IV average over: the second half (100-199)."""
        return self.episodes // 2, self.episodes

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Plan:
        return cls(**{**d, "thetas": tuple(d["thetas"])})


FULL = Plan()
QUICK = Plan(name="quick", trials=3, episodes=100, thetas=(0.0, 0.5, 1.0), deep_trials=3, deep_steps=30_000)


def lcrs_spec(plan: Plan, theta: float, trial: int, variant: str = "lcrs") -> RunSpec:
    # The LCRS run at theta = 1, trial 0 also draws Fig. 6 (a picture, no video).
    media = "fig6" if variant == "lcrs" and theta == 1.0 and trial == 0 else None
    return RunSpec(variant, trial, plan.episodes, {**plan.env_kwargs, "theta": theta}, media=media, video=False)


def plan_runs(plan: Plan) -> dict[str, list[tuple[str, RunSpec]]]:
    """(setting label, run) per stage: 'paper' (experiments 1-3 without SB3) and 'deep' (DQN, PPO)."""
    paper: list[tuple[str, RunSpec]] = []
    for theta in plan.thetas:
        paper += [(f"exp1 theta={theta:.2f}", lcrs_spec(plan, theta, t)) for t in range(plan.trials)]
    for v in VARIANTS:
        paper += [(f"exp2 {v}", lcrs_spec(plan, 1.0, t, v)) for t in range(plan.trials)]
    for h in HEURISTICS:
        paper += [
            (f"exp3 {h}", RunSpec(h, t, plan.episodes, {**plan.env_kwargs, "theta": 1.0})) for t in range(plan.trials)
        ]
    deep = []
    for d in DEEP:
        for t in range(plan.deep_trials):
            budget_from = None if plan.deep_steps else lcrs_spec(plan, 1.0, t).key
            deep.append(
                (
                    f"exp3 {d}",
                    RunSpec(
                        d,
                        t,
                        plan.episodes,
                        {**plan.env_kwargs, "theta": 1.0},
                        budget_from=budget_from,
                        sb3_steps=plan.deep_steps,
                    ),
                )
            )
    return {"paper": paper, "deep": deep}


# ---------------------------------------------------------------- analysis
def steps_to_marks(rec: TrialRecord, lo: int, hi: int, marks: tuple[float, ...] = FIG5_MARKS) -> dict[float, float]:
    """Mean over episodes lo..hi-1 of the first step at which S_t reached each mark (episodes that did)."""
    out = {}
    for m in marks:
        vals = [e["coverage_steps"][f"{m:.2f}"] for e in rec.episodes[lo:hi] if f"{m:.2f}" in e["coverage_steps"]]
        out[m] = float(np.mean(vals)) if vals else float("nan")
    return out


def fig5_ratio(high: list[TrialRecord], low: list[TrialRecord], lo: int, hi: int) -> dict[float, float]:
    """Fig. 5: mean steps to reach each S_t for the first runs, divided by that for the second ones.

    Each side is the mean over its runs of :func:`steps_to_marks`.
    """

    def mean_marks(recs: list[TrialRecord]) -> dict[float, float]:
        per = [steps_to_marks(r, lo, hi) for r in recs]
        return {m: float(np.mean([p[m] for p in per])) for m in FIG5_MARKS}

    a, b = mean_marks(high), mean_marks(low)
    return {m: a[m] / b[m] for m in FIG5_MARKS}


def spearman(x: list[float], y: list[float]) -> float:
    """Spearman rank correlation (no ties expected in x; ties in y get average ranks)."""

    def ranks(v: list[float]) -> np.ndarray:
        v = np.asarray(v, dtype=float)
        order = np.argsort(v, kind="stable")
        r = np.empty(len(v))
        r[order] = np.arange(len(v), dtype=float)
        for val in np.unique(v):
            idx = v == val
            r[idx] = r[idx].mean()
        return r

    rx, ry = ranks(x), ranks(y)
    return float(np.corrcoef(rx, ry)[0, 1])
