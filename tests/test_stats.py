"""The field's statistics (IQM, stratified-bootstrap CIs, probability of improvement) with hand-computed values, and
each verdict rule fed hand-made tables that must come out reproduced, partly and not."""

from __future__ import annotations

import numpy as np
import pytest

from baselines.experiments import verdicts
from baselines.experiments.verdicts import NOT, PARTLY, REPRODUCED
from sweep_env import stats

THETAS = [round(0.05 * k, 2) for k in range(21)]


def test_iqm_is_the_25_percent_trimmed_mean():
    assert stats.iqm(range(1, 9)) == 4.5  # cut 2 of 8 each end: mean of 3, 4, 5, 6
    assert stats.iqm([5, 1, 100, 2, 3, 4, 7, 6, 9, 8]) == pytest.approx(np.mean([3, 4, 5, 6, 7, 8]))  # cut 2 of 10
    assert stats.iqm([7.0]) == 7.0 and stats.iqm([1, 2, 3]) == 2.0  # nothing cut below 4 scores
    # One trapped trial moves the mean by a third, the IQM not at all: why the verdicts use it.
    trials = [2300, 2400, 2350, 2280, 2410, 2330, 2390, 2310, 2360, 30000]
    assert np.mean(trials) > 5000 and stats.iqm(trials) == pytest.approx(np.mean(sorted(trials)[2:8]))


def test_the_interval_of_constant_scores_is_a_point_and_others_hold_their_iqm():
    a = stats.aggregate([3.0] * 10)
    assert (a.iqm, a.low, a.high, a.median, a.runs) == (3.0, 3.0, 3.0, 3.0, 10)
    rng = np.random.default_rng(1)
    x = rng.normal(100, 10, size=20)
    b = stats.aggregate(x)
    assert b.low < b.iqm < b.high and 2 < b.high - b.low < 25 and b == stats.aggregate(x)  # seeded: the same
    with pytest.raises(ValueError, match="finite"):
        stats.aggregate([1.0, float("nan")])


def test_the_bootstrap_is_stratified_by_task():
    scores = np.array([[0.0, 100.0], [1.0, 101.0], [2.0, 102.0]])  # 3 runs, 2 tasks of distinct ranges
    draws = stats.resample(scores, 500, np.random.default_rng(0))
    assert draws.shape == (500, 6)
    assert ((draws < 50).sum(axis=1) == 3).all()  # every resample holds 3 scores of each task


def test_probability_of_improvement_by_hand():
    assert stats.probability_of_improvement([1, 1], [2, 3]) == (1.0, 1.0, 1.0)
    p, _, _ = stats.probability_of_improvement([1, 2, 3], [2, 2, 2])  # 3 of 9 pairs better, 3 ties
    assert p == pytest.approx(0.5)
    p, _, _ = stats.probability_of_improvement([1, 2, 3], [2, 2, 2], lower_is_better=False)
    assert p == pytest.approx(0.5)
    p, lo, hi = stats.probability_of_improvement(np.arange(10.0), np.arange(10.0) + 5)  # 85 + 5 x 0.5 of 100
    assert p == pytest.approx(0.875) and lo < p < hi
    # Two tasks: the average over tasks of each task's P.
    x, y = np.array([[1.0, 5.0], [2.0, 5.0]]), np.array([[3.0, 4.0], [3.0, 4.0]])
    assert stats.probability_of_improvement(x, y)[0] == pytest.approx(0.5)  # 1 on task 0, 0 on task 1


def test_ratio_of_iqms():
    r, lo, hi = stats.ratio_of_iqms([2.0] * 8, [4.0] * 8)
    assert (r, lo, hi) == (0.5, 0.5, 0.5)


def _noisy(center: float, n: int = 20, spread: float = 60.0, seed: int = 0) -> list[float]:
    return list(center + np.random.default_rng(seed).normal(0, spread, size=n))


def test_fig4_rule_reproduced_partly_and_not():
    falling = {t: _noisy(4000 - 1500 * t, seed=k) for k, t in enumerate(THETAS)}  # falls all the way
    v = verdicts.fig4(falling)
    assert v.outcome == REPRODUCED and "Spearman(theta, IQM) = -" in v.evidence
    # Falls from 0 % to 10 %, then flat (the robust figures of the result files); one trapped trial at 100 %.
    flat = {t: _noisy(3400 if t == 0 else 2900 if t == 0.05 else 2300, seed=k) for k, t in enumerate(THETAS)}
    flat[1.0] = flat[1.0][:-1] + [30000.0]
    v = verdicts.fig4(flat)
    assert v.outcome == PARTLY and "flat from theta = 10%" in v.evidence
    assert verdicts.fig4({t: _noisy(2500, seed=k) for k, t in enumerate(THETAS)}).outcome == NOT
    rising = {t: _noisy(2000 + 1000 * t, seed=k) for k, t in enumerate(THETAS)}
    assert verdicts.fig4(rising).outcome == NOT


def test_fig5_rule_reproduced_partly_and_not():
    marks = [round(0.05 * k, 2) for k in range(1, 17)]

    def table(first: float, last: float, width: float) -> dict[float, tuple[float, float, float]]:
        out = {}
        for m in marks:
            r = first if m <= 0.4 else first + (last - first) * (m - 0.4) / 0.4
            out[m] = (r, r - width, r + width)
        return out

    assert verdicts.fig5(table(1.0, 0.8, 0.05), 20).outcome == REPRODUCED
    v = verdicts.fig5(table(1.0, 0.905, 0.1), 20)  # falls to 0.905, but its CI reaches 1
    assert v.outcome == PARTLY and "0.905" in v.evidence
    assert verdicts.fig5(table(1.3, 0.8, 0.05), 20).outcome == PARTLY  # first half not about 1
    assert verdicts.fig5(table(1.3, 1.2, 0.05), 20).outcome == NOT


def test_table4_rule_reproduced_partly_and_not():
    order = ["lcrs", "sarsa_s", "sarsa_m", "sarsa"]
    clear = {v: _noisy(3000 + 1000 * k, seed=k) for k, v in enumerate(order)}
    v = verdicts.table4(clear, order)
    assert v.outcome == REPRODUCED and "P(lcrs < sarsa_s) = 1.00" in v.evidence
    close = {**clear, "sarsa_m": _noisy(4010, seed=9)}  # sarsa_s and sarsa_m level: not separated
    assert verdicts.table4(close, order).outcome == PARTLY
    swapped = {**clear, "lcrs": _noisy(4500, seed=7)}  # LCRS clearly behind sarsa_s
    v = verdicts.table4(swapped, order)
    assert v.outcome == NOT and "reversed: sarsa_s < lcrs" in v.evidence


def test_paper_ratio_rule():
    heur = [30000.0] * 10
    assert verdicts.paper_ratio("LCRS / Heuristics", _noisy(24300, 10), heur, 0.81).outcome == REPRODUCED
    assert verdicts.paper_ratio("LCRS / Heuristics", _noisy(2500, 10), heur, 0.81).outcome == PARTLY
    assert verdicts.paper_ratio("LCRS / Heuristics", _noisy(36000, 10), heur, 0.81).outcome == NOT


def test_cnn_rule_takes_the_candidate_only_when_it_learns_at_least_as_well():
    plain = [1000.0, 1020.0, 1100.0]
    v = verdicts.learns_as_well("cnn", "scales", "plain", [900.0, 950.0, 1000.0], plain)
    assert v.outcome == "scales learns at least as well as plain" and v.evidence.startswith("0.913 [")
    # 4 % more steps, CI reaching 1: within the tolerance
    assert (
        "at least as well" in verdicts.learns_as_well("cnn", "scales", "plain", [1040.0, 1060.0, 1144.0], plain).outcome
    )
    # 30 % more steps: not
    worse = verdicts.learns_as_well("cnn", "scales", "plain", [1300.0, 1350.0, 1400.0], plain)
    assert worse.outcome == "scales does not learn as well as plain" and worse.evidence.startswith("1.298 [")
    # within the tolerance but significantly worse: a CI above 1
    assert "does not" in verdicts.learns_as_well("cnn", "scales", "plain", [1082.0] * 3, [1040.0] * 3).outcome
    # a ratio of 1.065 is over the tolerance though its wide CI reaches 1
    wide = verdicts.learns_as_well("cnn", "scales", "plain", [700.0, 1122.0, 1500.0], [800.0, 1020.0, 1300.0])
    assert wide.evidence.startswith("1.065 [0.6") and "does not" in wide.outcome
