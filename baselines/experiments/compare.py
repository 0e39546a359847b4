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
import json
from pathlib import Path
from typing import Any

from baselines.experiments.jobs import RunSpec
from baselines.experiments.plots import plot_step_curves
from baselines.experiments.protocol import AgentSummary, TrialRecord, summarize
from baselines.experiments.registry import REGISTRY, entry
from lcrs_agent.checkpoint import write_json, write_text

SUMMARY_COLUMNS = (
    "agent",
    "trials",
    "mean_steps_last100",
    "std_over_trials",
    "mean_steps_all",
    "completed",
    "eval_mean_steps",
    "ratio_to_heuristic",
    "ratio_to_lower_bound",
    "lower_bound_steps",
)


def compare_specs(
    agents: list[str],
    trials: int,
    episodes: int,
    env_kwargs: dict[str, Any],
    *,
    eval_episodes: int = 0,
    sb3_steps: int | None = None,
    media: bool = True,
) -> list[RunSpec]:
    """The runs of a comparison; SB3 agents take the budget of the LCRS run of the same trial."""
    for a in agents:
        entry(a)
    sb3 = [a for a in agents if REGISTRY[a].kind == "sb3"]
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
                eval_episodes,
                budget_from=budget_from,
                sb3_steps=sb3_steps if a in sb3 else None,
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


def summary_rows(summaries: list[AgentSummary]) -> list[list[str]]:
    return [
        [
            s.agent,
            str(s.trials),
            _fmt(s.last_mean),
            _fmt(s.last_std),
            _fmt(s.all_mean),
            _fmt(s.completed, 3),
            _fmt(s.eval_mean),
            _fmt(s.ratio_heuristic, 2),
            _fmt(s.ratio_lower_bound, 2),
            _fmt(s.lower_bound),
        ]
        for s in summaries
    ]


def summary_markdown(summaries: list[AgentSummary], header: str) -> str:
    lines = [
        header,
        "",
        "| agent | mean steps, last 100 episodes | std over trials | mean steps, all episodes | completed "
        "| frozen eval | / heuristic | / lower bound |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for r in summary_rows(summaries):
        lines.append(
            f"| {r[0]} | {r[2]} | {r[3]} | {r[4]} | {float(r[5]):.1%} | {r[6] or '-'} | {r[7] or '-'} | {r[8]} |"
        )
    lower = summaries[0].lower_bound if summaries else float("nan")
    lines += ["", f"Zero-overlap lower bound (mean over trials): {lower:.0f} steps."]
    return "\n".join(lines) + "\n"


def write_outputs(records: list[TrialRecord], out: Path, header: str) -> list[AgentSummary]:
    summaries = summarize(records)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(SUMMARY_COLUMNS)
    w.writerows(summary_rows(summaries))
    write_text(out / "summary.csv", buf.getvalue())
    write_text(out / "summary.md", summary_markdown(summaries, header))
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
    return summaries


def load_records(path: Path) -> list[TrialRecord]:
    data = json.loads(Path(path).read_text())
    return [TrialRecord(**r) for r in data["records"]]
