"""Aggregate statistics over trials, as Agarwal et al. 2021 define them ("Deep RL at the Edge of the Statistical
Precipice"): the interquartile mean (IQM) with a 95 % stratified-bootstrap confidence interval, the median, and
the probability of improvement.

Scores are a (runs, tasks) matrix: one row per run (a trial, a seed), one column per task (a layout, a family;
one column where the runs share one task). The IQM is the mean of the middle 50 % of all scores (the 25 %
trimmed mean of the flattened matrix, ``scipy.stats.trim_mean(x, 0.25)``'s rule: ``floor(n / 4)`` cut from each
end). A stratified bootstrap resamples the runs of each task with replacement, independently per task, and the
interval is the 2.5 and 97.5 % percentiles of the statistic over the resamples.

This is the paper's library's definition (``rliable``), written here in NumPy: ``rliable`` 1.2 does not import
beside this project's pins (its dependency ``arch`` 7.2 fails with pandas 3; docs/design.md).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

REPS = 5000
"""Bootstrap resamples of every interval."""
LEVEL = 0.95


def iqm(scores: Sequence[float] | np.ndarray) -> float:
    """The interquartile mean: the mean of the scores left after cutting ``floor(n / 4)`` from each end."""
    x = np.sort(np.asarray(scores, dtype=float).ravel())
    if x.size == 0:
        raise ValueError("iqm of no scores")
    cut = x.size // 4
    return float(x[cut : x.size - cut].mean())


def _iqm_rows(samples: np.ndarray) -> np.ndarray:
    """The IQM of each row of ``samples`` (reps, n)."""
    x = np.sort(samples, axis=1)
    cut = x.shape[1] // 4
    return x[:, cut : x.shape[1] - cut].mean(axis=1)


STATISTICS: dict[str, Callable[[np.ndarray], np.ndarray]] = {
    "iqm": _iqm_rows,
    "median": lambda s: np.median(s, axis=1),
    "mean": lambda s: s.mean(axis=1),
}
"""Row-wise statistics of bootstrap samples, by name."""


def _matrix(scores: Sequence[float] | np.ndarray) -> np.ndarray:
    m = np.asarray(scores, dtype=float)
    if m.ndim == 1:
        m = m[:, None]  # runs of one task
    if m.ndim != 2 or m.shape[0] == 0 or m.shape[1] == 0:
        raise ValueError(f"scores must be a non-empty (runs,) or (runs, tasks) array, got shape {m.shape}")
    if not np.isfinite(m).all():
        raise ValueError("scores must be finite")
    return m


def resample(scores: np.ndarray, reps: int, rng: np.random.Generator) -> np.ndarray:
    """(reps, runs * tasks): each row the matrix with each task's runs drawn with replacement (stratified)."""
    runs, tasks = scores.shape
    idx = rng.integers(0, runs, size=(reps, runs, tasks))
    return np.take_along_axis(np.broadcast_to(scores, (reps, runs, tasks)), idx, axis=1).reshape(reps, -1)


@dataclass(frozen=True)
class Aggregate:
    """One set of scores summed up: IQM and its 95 % CI, median, mean, how many scores and runs."""

    iqm: float
    low: float
    """The CI's lower end (2.5 % percentile of the bootstrap IQMs)."""
    high: float
    median: float
    mean: float
    runs: int
    scores: int

    def ci(self, digits: int = 0) -> str:
        """``"[low, high]"`` rounded to ``digits``."""
        return f"[{self.low:.{digits}f}, {self.high:.{digits}f}]"

    def overlaps(self, other: Aggregate) -> bool:
        """Whether the two confidence intervals overlap."""
        return self.low <= other.high and other.low <= self.high


def aggregate(scores: Sequence[float] | np.ndarray, *, seed: int = 0, reps: int = REPS) -> Aggregate:
    """IQM with its stratified-bootstrap CI, median and mean of ``scores`` (runs,) or (runs, tasks)."""
    m = _matrix(scores)
    boot = _iqm_rows(resample(m, reps, np.random.default_rng(seed)))
    lo, hi = np.percentile(boot, [100 * (1 - LEVEL) / 2, 100 * (1 + LEVEL) / 2])
    return Aggregate(iqm(m), float(lo), float(hi), float(np.median(m)), float(m.mean()), m.shape[0], m.size)


def interval(
    statistic: Callable[..., float | np.ndarray], *samples: np.ndarray, seed: int = 0, reps: int = REPS
) -> tuple[float, float, float]:
    """(value, CI low, CI high) of ``statistic(*samples)``, each sample a (runs, tasks) matrix resampled on its own
    (stratified). ``statistic`` takes the samples as (reps, runs * tasks) arrays and returns (reps,) values."""
    mats = [_matrix(s) for s in samples]
    rng = np.random.default_rng(seed)
    value = float(np.asarray(statistic(*[m.reshape(1, -1) for m in mats]))[0])
    boot = np.asarray(statistic(*[resample(m, reps, rng) for m in mats]))
    lo, hi = np.percentile(boot, [100 * (1 - LEVEL) / 2, 100 * (1 + LEVEL) / 2])
    return value, float(lo), float(hi)


def _improvement(x: np.ndarray, y: np.ndarray, tasks: int, lower_is_better: bool) -> np.ndarray:
    """P(X better than Y) of row-wise samples: per task the share of (x, y) pairs where x is better, ties 1/2,
    averaged over tasks (the Mann-Whitney U statistic over N * M, Agarwal et al.'s definition)."""
    reps = x.shape[0]
    xs, ys = x.reshape(reps, -1, tasks), y.reshape(reps, -1, tasks)
    a, b = xs[:, :, None, :], ys[:, None, :, :]
    better = (a < b) if lower_is_better else (a > b)
    wins = better.mean(axis=(1, 2)) + 0.5 * (a == b).mean(axis=(1, 2))
    return wins.mean(axis=1)


def probability_of_improvement(
    x: Sequence[float] | np.ndarray,
    y: Sequence[float] | np.ndarray,
    *,
    lower_is_better: bool = True,
    seed: int = 0,
    reps: int = REPS,
) -> tuple[float, float, float]:
    """P(X better than Y) and its 95 % CI: ``x`` and ``y`` are (runs,) or (runs, tasks) with the same tasks; a
    score is better when lower (steps) unless ``lower_is_better`` is False."""
    mx, my = _matrix(x), _matrix(y)
    if mx.shape[1] != my.shape[1]:
        raise ValueError(f"x and y must have the same tasks (columns), got {mx.shape[1]} and {my.shape[1]}")
    tasks = mx.shape[1]
    return interval(lambda a, b: _improvement(a, b, tasks, lower_is_better), mx, my, seed=seed, reps=reps)


def ratio_of_iqms(
    x: Sequence[float] | np.ndarray, y: Sequence[float] | np.ndarray, *, seed: int = 0, reps: int = REPS
) -> tuple[float, float, float]:
    """IQM(x) / IQM(y) and its 95 % CI (x and y resampled independently)."""
    return interval(lambda a, b: _iqm_rows(a) / _iqm_rows(b), x, y, seed=seed, reps=reps)


def spearman(x: Sequence[float], y: Sequence[float]) -> float:
    """Spearman rank correlation (ties get average ranks)."""

    def ranks(v: Sequence[float]) -> np.ndarray:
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
