"""The comparison: every agent under one protocol, a Table IV, learning curves, videos.

Trial i of every agent runs on layout seed i with agent seed i. DQN and PPO
train on the step budget the LCRS run of the same trial used (or a fixed one).
:func:`write_outputs` writes summary.csv, summary.md, learning_curves.png and
records.json (every episode of every run, the data behind the rest). The
command line is ``python -m baselines.compare`` (:mod:`baselines.experiments.cli`).
"""

from __future__ import annotations

import csv
import io
from pathlib import Path
from typing import Any

import numpy as np

from baselines.experiments.jobs import RunSpec, check_budget_factor
from baselines.experiments.metrics import AgentSummary, mean_coverage_curve, summarize
from baselines.experiments.plots import plot_coverage_curves, plot_step_curves
from baselines.experiments.protocol import TrialRecord
from baselines.experiments.registry import REGISTRY, entry
from sweep_env.files import read_json, write_json, write_text

SUMMARY_COLUMNS = (
    "agent",
    "trials",
    "window",
    "t80",
    "std_over_trials",
    "mean_steps_all",
    "completed",
    "eval_mean_steps",
    "path_px",
    "rotations",
    "blocked",
    "overlap",
    "final_coverage",
    "ratio_to_heuristic",
    "ratio_to_lower_bound",
    "lower_bound_steps",
)
LONG_COLUMNS = {0.9: ("t90", "t90_reached"), 0.99: ("t99", "t99_reached")}
"""Added to the summary when the coverage goal is at least 90 % (99 %): the episodes ran that far."""


def compare_specs(
    agents: list[str],
    trials: int,
    episodes: int,
    env_kwargs: dict[str, Any],
    *,
    eval_episodes: int = 0,
    sb3_steps: int | None = None,
    budget_factor: float = 1.0,
    media: bool = True,
    agent_kwargs: dict[str, Any] | None = None,
) -> list[RunSpec]:
    """The runs of a comparison; SB3 agents take ``budget_factor`` times the steps of the LCRS run of the same
    trial (or ``sb3_steps``).

    ``agent_kwargs`` (LCRSConfig fields) go to the LCRS agents only.
    """
    for a in agents:
        entry(a)
    sb3 = [a for a in agents if REGISTRY[a].learns_on_budget]
    check_budget_factor("budget_factor", budget_factor)
    if budget_factor != 1.0 and sb3_steps is not None:
        raise ValueError("give either sb3_steps or budget_factor, not both")
    if sb3 and sb3_steps is None and "lcrs" not in agents:
        raise ValueError(f"{', '.join(sb3)} train on the LCRS run's step budget: include lcrs or pass --sb3-steps")
    specs: list[RunSpec] = []
    lcrs_keys: dict[int, str] = {}
    for a in agents:
        for t in range(trials):
            budget_from = None if a not in sb3 or sb3_steps is not None else lcrs_keys[t]
            spec = RunSpec(
                a,
                t,
                episodes,
                dict(env_kwargs),
                agent_kwargs=dict(agent_kwargs or {}) if REGISTRY[a].kind == "lcrs" else {},
                eval_episodes=eval_episodes,
                budget_from=budget_from,
                sb3_steps=sb3_steps if a in sb3 else None,
                budget_factor=budget_factor if budget_from else 1.0,
                media=a if media and t == 0 else None,
            )
            if a == "lcrs":
                lcrs_keys[t] = spec.key
            specs.append(spec)
    if sb3 and sb3_steps is None:  # make sure the budget runs come first in the list
        specs.sort(key=lambda s: s.agent in sb3)
    return specs


def _fmt(v: float | None, digits: int = 0) -> str:
    return "" if v is None else f"{v:.{digits}f}"


def long_goals(goal: float) -> list[float]:
    """The long-horizon marks (90 %, 99 %) an episode with this coverage goal runs to."""
    return [g for g in LONG_COLUMNS if goal >= g]


def summary_table(summaries: list[AgentSummary], goal: float = 0.8) -> tuple[list[str], list[list[str]]]:
    """The summary as CSV columns and rows: Table IV, the coverage metrics, T90 / T99 where run."""
    columns = list(SUMMARY_COLUMNS)
    for g in long_goals(goal):
        columns[-3:-3] = LONG_COLUMNS[g]
    rows = []
    for s in summaries:
        row = {
            "agent": s.agent,
            "trials": str(s.trials),
            "window": f"last {s.last}",
            "t80": _fmt(s.last_mean),
            "std_over_trials": _fmt(s.last_std),
            "mean_steps_all": _fmt(s.all_mean),
            "completed": _fmt(s.completed, 3),
            "eval_mean_steps": _fmt(s.eval_mean),
            "path_px": _fmt(s.path_px),
            "rotations": _fmt(s.rotations),
            "blocked": _fmt(s.blocked),
            "overlap": _fmt(s.overlap, 3),
            "final_coverage": _fmt(s.final_coverage, 3),
            "t90": _fmt(s.t90),
            "t90_reached": _fmt(s.t90_reached, 3),
            "t99": _fmt(s.t99),
            "t99_reached": _fmt(s.t99_reached, 3),
            "ratio_to_heuristic": _fmt(s.ratio_heuristic, 2),
            "ratio_to_lower_bound": _fmt(s.ratio_lower_bound, 2),
            "lower_bound_steps": _fmt(s.lower_bound),
        }
        rows.append([row[c] for c in columns])
    return columns, rows


def summary_markdown(summaries: list[AgentSummary], header: str, episodes: int, goal: float = 0.8) -> str:
    """The summary as a markdown table; ``episodes`` is the learning episodes per run, to name the window."""
    last = summaries[0].last if summaries else 100
    window = f"episodes {episodes - last}-{episodes - 1}" if last < episodes else f"all {episodes} episodes"
    longs = long_goals(goal)
    sb3 = (
        f"; SB3: its last {last} training episodes"
        if any(REGISTRY[s.agent].learns_on_budget for s in summaries)
        else ""
    )
    lines = [
        header,
        "",
        f"T80 is the mean steps to the goal ({goal:.0%} coverage) over each run's last {min(last, episodes)} "
        f"learning episodes ({window}{sb3}), then over trials; path, rotations, "
        "blocked moves and overlap (docs/metrics.md) are means over the same episodes. A cut episode counts "
        "with the steps of the time limit.",
        "",
        "| agent | T80 | std over trials | mean steps, all episodes | completed | frozen eval | path px | rotations "
        "| blocked | overlap |"
        + "".join(f" T{round(100 * g)} (reached) |" for g in longs)
        + " / heuristic | / lower bound |",
        "| --- |" + " ---: |" * (11 + len(longs)),
    ]
    for s in summaries:
        cells = [
            s.agent,
            _fmt(s.last_mean),
            _fmt(s.last_std),
            _fmt(s.all_mean),
            f"{s.completed:.1%}",
            _fmt(s.eval_mean) or "-",
            _fmt(s.path_px) or "-",
            _fmt(s.rotations) or "-",
            _fmt(s.blocked) or "-",
            _fmt(s.overlap, 3) or "-",
        ]
        for g in longs:
            t, reached = (s.t90, s.t90_reached) if g == 0.9 else (s.t99, s.t99_reached)
            cells.append(f"{_fmt(t) or '-'} ({reached:.0%})")
        cells += [_fmt(s.ratio_heuristic, 2) or "-", _fmt(s.ratio_lower_bound, 2)]
        lines.append("| " + " | ".join(cells) + " |")
    lower = summaries[0].lower_bound if summaries else float("nan")
    lines += ["", f"Zero-overlap lower bound (mean over trials): {lower:.0f} steps."]
    return "\n".join(lines) + "\n"


def write_outputs(
    records: list[TrialRecord], out: Path, header: str, episodes: int, goal: float = 0.8
) -> list[AgentSummary]:
    """summary.csv, summary.md, records.json, learning_curves.png and coverage_steps.png of a comparison."""
    summaries = summarize(records)
    columns, rows = summary_table(summaries, goal)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    w.writerows(rows)
    write_text(out / "summary.csv", buf.getvalue())
    write_text(out / "summary.md", summary_markdown(summaries, header, episodes, goal))
    write_json(out / "records.json", {"records": [r.to_dict() for r in records]})
    groups: dict[str, list[TrialRecord]] = {}
    for r in records:
        groups.setdefault(r.agent, []).append(r)
    plot_step_curves(
        groups,
        out / "learning_curves.png",
        "Steps per episode: mean over trials, band = min..max",
        "episode (SB3: episodes completed during training)",
    )
    curves = {name: c for name, recs in groups.items() if (c := mean_coverage_curve(recs)) is not None}
    if curves:
        lower = float(np.mean([s.lower_bound for s in summaries]))
        plot_coverage_curves(curves, lower, out / "coverage_steps.png", goal)
    return summaries


def load_records(path: Path) -> list[TrialRecord]:
    remedy = "write it again with python -m baselines.compare"
    data = read_json(path, "records file", remedy)
    try:
        return [TrialRecord(**r) for r in data["records"]]
    except (TypeError, KeyError) as err:
        raise ValueError(f"{path} is not a records file of this version ({err!r}); {remedy}") from None
