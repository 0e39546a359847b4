"""``python -m baselines.compare``: every agent under one protocol, a Table IV, learning curves, videos.

    python -m baselines.compare --agents lcrs,sarsa_s,sarsa_m,sarsa,heuristic,random_bounce,random,dqn,ppo \\
        --trials 3 --episodes 200 --out runs/compare

Trial i of every agent runs on layout seed i with agent seed i. DQN and PPO
train on the step budget the LCRS run of the same trial used (or --sb3-steps).
Writes summary.csv, summary.md, learning_curves.png, final_field_<agent>.png,
<agent>.mp4 and records.json (every episode of every run, the data behind the rest).
Each run's result is kept in DIR/runs/: an interrupted comparison, rerun,
does only the runs it had not finished.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import os
import platform
import shlex
import shutil
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from baselines.jobs import Executor, RunSpec, execute
from baselines.protocol import AgentSummary, TrialRecord, summarize
from baselines.registry import REGISTRY, entry
from lcrs_agent.checkpoint import write_json, write_text
from lcrs_agent.cli import parse_kv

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


def save_figure(fig: Any, path: Path, dpi: int = 120) -> None:
    """Write a matplotlib figure as PNG atomically, and close it."""
    import matplotlib.pyplot as plt

    tmp = path.with_name(".tmp-" + path.name)
    fig.savefig(tmp, dpi=dpi, format="png")
    plt.close(fig)
    os.replace(tmp, path)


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


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m baselines.compare", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument(
        "--agents",
        default="lcrs,sarsa_s,sarsa_m,sarsa,heuristic,random_bounce,random,dqn,ppo",
        help=f"comma-separated, from: {', '.join(REGISTRY)}",
    )
    p.add_argument("--trials", type=int, default=3)
    p.add_argument("--episodes", type=int, default=200)
    p.add_argument("--eval-episodes", type=int, default=10, help="frozen episodes after learning (learners)")
    p.add_argument("--sb3-steps", type=int, default=None, help="SB3 budget per trial (default: LCRS's steps)")
    p.add_argument(
        "--env-arg",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="any SweepField-v0 keyword (or max_episode_steps)",
    )
    p.add_argument("--workers", type=int, default=os.cpu_count() or 1, help="parallel processes (default: cores)")
    p.add_argument("--no-media", action="store_true", help="skip the videos and final-field pictures")
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--out", required=True)
    args = p.parse_args(argv)
    for name in ("trials", "episodes", "workers"):
        if getattr(args, name) < 1:
            raise SystemExit(f"error: --{name} must be >= 1")
    if args.eval_episodes < 0 or (args.sb3_steps is not None and args.sb3_steps < 1):
        raise SystemExit("error: --eval-episodes must be >= 0 and --sb3-steps >= 1")
    agents = [a.strip() for a in args.agents.split(",") if a.strip()]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    env_kwargs = parse_kv(args.env_arg, "--env-arg")
    t0 = time.perf_counter()
    try:
        specs = compare_specs(
            agents,
            args.trials,
            args.episodes,
            env_kwargs,
            eval_episodes=args.eval_episodes,
            sb3_steps=args.sb3_steps,
            media=not args.no_media,
        )
        results = execute(specs, out / "runs", Executor(args.workers), progress=not args.no_progress)
    except ValueError as err:
        raise SystemExit(f"error: {err}") from None
    records = [results[s.key] for s in sorted(specs, key=lambda s: (agents.index(s.agent), s.trial))]
    for s in specs:
        for name in (f"{s.media}.mp4", f"final_field_{s.media}.png") if s.media else ():
            src = out / "runs" / f"{s.key}.{name}"
            if src.exists():
                shutil.copyfile(src, out / name)
    wall = time.perf_counter() - t0
    header = (
        f"{args.trials} trials x {args.episodes} episodes (trial i: layout seed i, agent seed i); "
        f"env {env_kwargs or 'defaults'}; {args.workers} worker(s); wall time {wall:.0f} s; "
        f"{platform.machine()}, Python {platform.python_version()}.\n\n"
        f"Command: `python -m baselines.compare {shlex.join(argv if argv is not None else sys.argv[1:])}`"
    )
    write_outputs(records, out, header)
    print((out / "summary.md").read_text())
    print(
        f"wrote {out}/summary.csv, summary.md, learning_curves.png, records.json"
        + ("" if args.no_media else ", <agent>.mp4, final_field_<agent>.png")
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
