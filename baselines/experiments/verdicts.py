"""The verdict on each of the paper's claims, decided once, by a stated rule on named statistics.

Each rule takes per-trial scores (each trial's mean steps over the window, episodes 100-199) and returns a
:class:`Verdict`: reproduced, partly or not reproduced, the statistic it rests on and the figures behind it.
The report's discussion, its verdict block (README, docs/verdict.md) and docs/paper-notes.md all take their
words from here (:data:`RULES`, :meth:`Verdict.line`). The statistics are those of
:mod:`sweep_env.stats`: IQM over trials with a 95 % stratified-bootstrap confidence interval, and the
probability of improvement. Figures print with enough digits that a rule's outcome shows in them.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from sweep_env import stats

REPRODUCED, PARTLY, NOT = "reproduced", "partly reproduced", "not reproduced"
SPEARMAN_FALL = -0.7
"""Fig. 4: a falling curve has Spearman(theta, IQM) at most this."""
FIG5_BAND = (0.85, 1.15)
"""Fig. 5: "almost equal to 1" is a ratio within this band."""
AS_WELL_TOLERANCE = 1.05
"""The rules "cnn", "epochs" and "narrow": "at least as well" allows a ratio of steps up to this."""

RULES: dict[str, str] = {
    "Fig. 4": (
        "steps fall as theta grows, least at 100 %. Per theta, the IQM over trials (95 % CI). Reproduced: the CI "
        "at 100 % lies below the CI at 0 % (steps fall), Spearman(theta, IQM) <= -0.7 (they keep falling) and the "
        "CI at 100 % overlaps that of the lowest IQM (least at 100 %). Partly: steps fall but not both of the "
        "others; the curve then flattens at the smallest theta from which every CI overlaps the CI at 100 %. "
        "Not: the CIs at 0 % and 100 % overlap, or 100 % lies above."
    ),
    "Fig. 5": (
        "the ratio of steps (theta 100 % over 50 %) to reach S_t is about 1 up to 40 % and falls after. The ratio "
        "of the IQMs over trials of each trial's mean steps to S_t, 95 % CI (each theta's trials resampled). First "
        "half: every ratio up to 40 % within 0.85-1.15. Second half: the CI at 80 % lies below 1. Reproduced: "
        "both; partly: one; not: neither."
    ),
    "Table IV": (
        "LCRS < sarsa_s < sarsa_m < sarsa in steps. The IQM over trials per variant, and P(A needs fewer steps "
        "than B) with its 95 % CI for each pair. Reproduced: the IQMs in the paper's order and each adjacent pair "
        "separated (the CI of P above 0.5). Not: some pair significantly in the reverse order (the CI of P below "
        "0.5). Partly: otherwise."
    ),
    "ratio": (
        "a ratio of the paper's (LCRS / Heuristics 0.81, sarsa / LCRS 1.63). The ratio of the IQMs over trials, "
        "95 % CI. Reproduced: the paper's value inside the CI. Partly: the CI on the same side of 1 as the "
        "paper's value. Not: otherwise."
    ),
    "gap": (
        "experiment 9's generalization gap (the package's question, not the paper's). At N training layouts the "
        "gap is IQM(test) / IQM(train) of T80 / lower bound, 95 % CI (each side resampled). It is closed at N when "
        "the CI holds 1 or lies below it; the gap closes at the smallest N from which it is closed at every larger "
        "N, and stays open if it is open at N = all."
    ),
    "cnn": (
        "which egocentric CNN is PPOVector's default (the package's question, issue 31): a candidate replaces "
        "the CNN before it if it learns at least as well on the 10 x run. A trial's score is its mean steps over its "
        "last 100 training episodes; the ratio IQM(candidate) / IQM(default) over trials, 95 % CI (each side "
        "resampled). At least as well: the ratio at most 1.05 and its CI reaching 1 or lying below it."
    ),
    "epochs": (
        "whether the egocentric PPOVector trains 2 update epochs per rollout instead of CleanRL's 4 (issue 31: the "
        "trainer's env-steps/s; stated before its runs): the candidate replaces the default if it learns at least "
        "as well on the 10 x run, scored, compared and judged as in the rule 'cnn'."
    ),
    "narrow": (
        "whether the egocentric PPOVector's scale-grouped CNN has 8 channels per scale in its second convolution "
        "instead of 16 (issue 31: the trainer's env-steps/s; stated before its runs): the candidate replaces the "
        "default if it learns at least as well on the 10 x run, scored, compared and judged as in the rule 'cnn'."
    ),
}
"""Each claim's rule in one paragraph: docs/paper-notes.md prints them (docs/generated/verdict_rules.md)."""


@dataclass(frozen=True)
class Verdict:
    """One claim's outcome, the statistic it rests on, and the figures behind it."""

    claim: str
    statement: str
    outcome: str
    statistic: str
    evidence: str

    def line(self) -> str:
        """The verdict block's line: claim, outcome, statistic and evidence."""
        return f"**{self.claim}** ({self.statement}): {self.outcome}; {self.statistic}: {self.evidence}"


def _agg(xs: Sequence[float]) -> stats.Aggregate:
    return stats.aggregate(np.asarray(xs, dtype=float))


def _steps(a: stats.Aggregate) -> str:
    return f"{a.iqm:.0f} {a.ci()}"


@dataclass(frozen=True)
class ThetaCurve:
    """Fig. 4's figures: per theta, the IQM and CI over trials; Spearman of theta against the IQMs."""

    thetas: tuple[float, ...]
    aggregates: tuple[stats.Aggregate, ...]
    rho: float
    flat_from: float | None
    """The smallest theta from which every CI overlaps the CI at the largest theta."""


def theta_curve(scores: Mapping[float, Sequence[float]]) -> ThetaCurve:
    """The statistics of Fig. 4 from each theta's per-trial scores."""
    thetas = tuple(sorted(scores))
    aggs = tuple(_agg(scores[t]) for t in thetas)
    rho = stats.spearman(thetas, [a.iqm for a in aggs]) if len(thetas) > 2 else float("nan")
    last = aggs[-1]
    flat_from = None
    for k in range(len(thetas)):
        if all(a.overlaps(last) for a in aggs[k:]):
            flat_from = thetas[k]
            break
    return ThetaCurve(thetas, aggs, rho, flat_from)


def fig4(scores: Mapping[float, Sequence[float]], trials: int | None = None) -> Verdict:
    """Fig. 4: steps fall as theta grows, least at 100 % (:data:`RULES`)."""
    c = theta_curve(scores)
    first, last = c.aggregates[0], c.aggregates[-1]
    lowest = min(c.aggregates, key=lambda a: a.iqm)
    falls = last.high < first.low
    keeps = c.rho <= SPEARMAN_FALL
    least = last.overlaps(lowest)
    outcome = REPRODUCED if falls and keeps and least else PARTLY if falls else NOT
    best = c.thetas[c.aggregates.index(lowest)]
    n = trials if trials is not None else first.runs
    evidence = (
        f"{_steps(first)} steps at theta = {c.thetas[0]:.0%}, {_steps(last)} at {c.thetas[-1]:.0%}, lowest "
        f"{lowest.iqm:.0f} at {best:.0%}; Spearman(theta, IQM) = {c.rho:+.3f}"
    )
    if outcome == PARTLY and c.flat_from is not None:
        evidence += f"; flat from theta = {c.flat_from:.0%} (every CI from there overlaps the CI at {c.thetas[-1]:.0%})"
    return Verdict("Fig. 4", "steps fall as theta grows", outcome, f"IQM over {n} trials [95 % CI]", evidence)


def fig5(ratios: Mapping[float, tuple[float, float, float]], trials: int) -> Verdict:
    """Fig. 5: ``ratios[S_t] = (ratio of IQMs, CI low, CI high)`` of theta 100 % over 50 % (:data:`RULES`)."""
    first = [ratios[m][0] for m in ratios if m <= 0.4]
    lo, hi = FIG5_BAND
    flat = all(lo <= r <= hi for r in first)
    r80, l80, h80 = ratios[max(ratios)]
    falls = h80 < 1.0
    outcome = REPRODUCED if flat and falls else PARTLY if flat or falls else NOT
    evidence = (
        f"first half {min(first):.3f}-{max(first):.3f} ({'within' if flat else 'not within'} {lo:.2f}-{hi:.2f}), "
        f"second half at S_t = {max(ratios):.0%}: {r80:.3f} [{l80:.3f}, {h80:.3f}] "
        f"({'below 1' if falls else 'the CI reaches 1 or more'})"
    )
    statistic = f"ratio of IQMs over {trials} trials [95 % CI]"
    return Verdict("Fig. 5", "about 1 up to S_t = 40 %, falling after", outcome, statistic, evidence)


def table4(scores: Mapping[str, Sequence[float]], order: Sequence[str]) -> Verdict:
    """Table IV: ``order`` is the paper's, fewest steps first; ``scores`` each variant's per-trial scores."""
    present = [v for v in order if v in scores]
    aggs = {v: _agg(scores[v]) for v in present}
    ours = sorted(present, key=lambda v: aggs[v].iqm)
    pairs = {
        (a, b): stats.probability_of_improvement(scores[a], scores[b])
        for i, a in enumerate(present)
        for b in present[i + 1 :]
    }
    adjacent = [pairs[(a, b)] for a, b in zip(present, present[1:], strict=False)]
    reversed_pairs = [ab for ab, (_, _, high) in pairs.items() if high < 0.5]
    if ours == present and all(low > 0.5 for _, low, _ in adjacent):
        outcome = REPRODUCED
    elif reversed_pairs:
        outcome = NOT
    else:
        outcome = PARTLY
    n = min(a.runs for a in aggs.values())
    p_text = ", ".join(
        f"P({a} < {b}) = {p:.2f} [{lo:.2f}, {hi:.2f}]"
        for (a, b), (p, lo, hi) in ((ab, pairs[ab]) for ab in zip(present, present[1:], strict=False))
    )
    evidence = f"{' < '.join(f'{v} {aggs[v].iqm:.0f} {aggs[v].ci()}' for v in ours)}; {p_text}"
    if reversed_pairs:
        evidence += "; reversed: " + ", ".join(f"{b} < {a}" for a, b in reversed_pairs)
    return Verdict(
        "Table IV's order", " < ".join(order), outcome, f"IQM over {n} trials [95 % CI], P(fewer steps)", evidence
    )


def paper_ratio(name: str, top: Sequence[float], bottom: Sequence[float], paper: float) -> Verdict:
    """A ratio of the paper's: IQM(top) / IQM(bottom) against the paper's ``paper`` (:data:`RULES`)."""
    r, lo, hi = stats.ratio_of_iqms(np.asarray(top, dtype=float), np.asarray(bottom, dtype=float))
    if lo <= paper <= hi:
        outcome = REPRODUCED
    elif (hi < 1.0 and paper < 1.0) or (lo > 1.0 and paper > 1.0):
        outcome = PARTLY
    else:
        outcome = NOT
    evidence = f"{r:.3f} [{lo:.3f}, {hi:.3f}] against the paper's {paper:.2f}"
    return Verdict(name, f"the paper: {paper:.2f}", outcome, "ratio of IQMs over trials [95 % CI]", evidence)


def gap_closes(what: str, gaps: Mapping[int | None, tuple[float, float, float]]) -> Verdict:
    """Experiment 9: ``gaps[N] = (test / train, CI low, CI high)`` per training-set size N (None: all), in
    increasing N (:data:`RULES`, "gap")."""
    order = sorted(gaps, key=lambda n: float("inf") if n is None else n)
    closed = [gaps[n][1] <= 1.0 for n in order]
    at = None
    for i in range(len(order)):
        if all(closed[i:]):
            at = order[i]
            break
    figures = ", ".join(
        f"N={'all' if n is None else n}: {gaps[n][0]:.3f} [{gaps[n][1]:.3f}, {gaps[n][2]:.3f}]" for n in order
    )
    if not order or not closed[-1]:
        outcome = "the gap stays open"
    else:
        outcome = f"the gap closes at N = {'all' if at is None else at}"
    return Verdict(what, "where does the test/train gap close?", outcome, "test / train IQM ratio [95 % CI]", figures)


LEARNS_AS_WELL = {
    "cnn": "Egocentric CNN",
    "epochs": "Egocentric PPO's update epochs",
    "narrow": "Egocentric CNN's width",
}
"""The rules that judge a candidate default of the egocentric PPO on the 10 x run, and what each decides."""
JUDGES = {"cnn": "cnn", "update_epochs": "epochs", "scale_channels": "narrow"}
"""The ``PPOVectorConfig`` field each rule of :data:`LEARNS_AS_WELL` judges a candidate on."""


def learns_as_well(rule: str, candidate: str, default: str, cand: Sequence[float], base: Sequence[float]) -> Verdict:
    """The rules "cnn", "epochs" and "narrow" (:data:`RULES`): per-trial scores of the candidate and the default."""
    r, lo, hi = stats.ratio_of_iqms(np.asarray(cand, dtype=float), np.asarray(base, dtype=float))
    ok = r <= AS_WELL_TOLERANCE and lo <= 1.0
    outcome = f"{candidate} {'learns at least' if ok else 'does not learn'} as well as {default}"
    evidence = (
        f"{r:.3f} [{lo:.3f}, {hi:.3f}] ({len(cand)} and {len(base)} trials; IQM {stats.iqm(cand):.0f} and "
        f"{stats.iqm(base):.0f} steps)"
    )
    what = LEARNS_AS_WELL[rule]
    return Verdict(what, f"{candidate} against {default}", outcome, "ratio of IQMs [95 % CI]", evidence)
