"""Figures shared by the comparison and the reproduction report: written atomically as PNG."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from baselines.experiments.protocol import TrialRecord
from sweep_env.files import replacing


def save_figure(fig: Any, path: Path, dpi: int = 120) -> None:
    """Write a matplotlib figure as PNG atomically, and close it."""
    import matplotlib.pyplot as plt

    with replacing(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format="png")
    plt.close(fig)


def plot_step_curves(groups: dict[str, list[TrialRecord]], path: Path, title: str, xlabel: str) -> None:
    """Steps per episode, one line per group (mean over its runs, band min..max), and the lower bound."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fig, ax = plt.subplots(figsize=(9, 5))
    for name, recs in groups.items():
        n = min((len(r.episodes) for r in recs), default=0)
        if n == 0:
            continue
        arr = np.array([[e["steps"] for e in r.episodes[:n]] for r in recs], dtype=float)
        (line,) = ax.plot(np.arange(n), arr.mean(axis=0), lw=1.3, label=name, marker="o" if n < 5 else None)
        if len(recs) > 1:
            ax.fill_between(np.arange(n), arr.min(axis=0), arr.max(axis=0), color=line.get_color(), alpha=0.15)
    lower = [r.lower_bound_steps for recs in groups.values() for r in recs if r.lower_bound_steps]
    if lower:
        ax.axhline(float(np.mean(lower)), color="k", ls="--", lw=1, label="zero-overlap lower bound")
    ax.set_yscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel("steps to task completion")
    ax.set_title(title)
    ax.legend(fontsize=8, ncol=2)
    fig.tight_layout()
    save_figure(fig, path)


def plot_coverage_curves(curves: dict[str, tuple], lower_bound: float, path: Path, goal: float = 0.8) -> None:
    """Coverage against steps, one line per agent (mean over trials, band min..max), the lower bound marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fig, ax = plt.subplots(figsize=(9, 5))
    xmax = 0
    for name, (steps, mean, lo, hi) in curves.items():
        reach = int(np.searchsorted(mean, goal * 0.999)) + 1  # the steps the mean needs for the goal
        (line,) = ax.plot(steps, mean, lw=1.3, label=name)
        ax.fill_between(steps, lo, hi, color=line.get_color(), alpha=0.12)
        xmax = max(xmax, steps[min(reach, len(steps) - 1)])
    if np.isfinite(lower_bound):
        ax.plot([0, lower_bound], [0, goal], color="k", ls="--", lw=1, label="zero overlap")
        ax.axvline(lower_bound, color="k", ls=":", lw=1, label="zero-overlap lower bound")
    ax.set_xlim(0, max(xmax, 1) * 1.1)
    ax.set_ylim(0, 1)
    ax.set_xlabel("steps")
    ax.set_ylabel("coverage S_t")
    ax.set_title("Coverage against steps (mean over trials; band: min..max)")
    ax.legend(fontsize=8, ncol=2, loc="lower right")
    fig.tight_layout()
    save_figure(fig, path)
