"""The command lines of the experiment machinery: ``sweepfield`` and ``python -m baselines.compare``.

    sweepfield reproduce [--quick] [--workers N] [--ray ADDR] --out DIR
    sweepfield report DIR [--docs docs]
    sweepfield evaluate --policy my_module:make_policy --suite heldout-v1 --out results/mine.json
    sweepfield leaderboard RESULTS_DIR --docs docs
    python -m baselines.compare --agents lcrs,ppo,... --trials 3 --episodes 200 --out DIR

The report (REPRODUCTION.md and figures/) is built from DIR's result files
alone: every number in it comes from a run.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import platform
import shlex
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from baselines.experiments.compare import compare_specs, write_outputs
from baselines.experiments.jobs import Executor, check_budget_factor, execute
from baselines.experiments.plan import FULL, QUICK, STAGES
from baselines.experiments.registry import REGISTRY, entry
from baselines.experiments.report import build_report
from baselines.experiments.reproduce import reproduce
from lcrs_agent.cli import check_env_args, one_line_errors, out_folder, parse_kv
from lcrs_agent.config import LCRS_FIELDS, LCRSConfig
from sweep_env.files import FolderLock, write_bytes, write_text

COMPARE_DOC = """``python -m baselines.compare``: every agent under one protocol, a Table IV, learning curves, videos.

    python -m baselines.compare --agents lcrs,sarsa_s,sarsa_m,sarsa,heuristic,random_bounce,random,dqn,ppo \\
        --trials 3 --episodes 200 --out runs/compare

Trial i of every agent runs on layout seed i with agent seed i. DQN and PPO
train on the step budget the LCRS run of the same trial used (times --sb3-budget-factor, or --sb3-steps).
Writes summary.csv, summary.md, learning_curves.png, final_field_<agent>.png,
<agent>.mp4 and records.json (every episode of every run, the data behind the rest).
Each run's result is kept in DIR/runs/: an interrupted comparison, rerun,
does only the runs it had not finished.
"""


LAYOUT_KEYS = ("layout_seed", "layout_seeds", "num_layouts", "start_layout", "layout_split")
"""Keywords the protocol sets itself: trial i runs on layout seed i."""


def _version() -> str:
    import sweep_env

    return sweep_env.__version__


def _env_args(items: Sequence[str], reserved: tuple[str, ...]) -> dict:
    """``--env-arg`` pairs, checked against SweepField-v0's keywords; ``reserved`` ones are set by the command."""
    import sweep_env

    kwargs = parse_kv(items, "--env-arg", sweep_env.ENV_KEYWORDS)
    for key in reserved:
        if key in kwargs:
            raise SystemExit(f"error: --env-arg {key} is set by the protocol (trial i: layout seed i; theta per run)")
    return kwargs


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="sweepfield", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("reproduce", help="run the experiments (skips finished runs), then write the report")
    r.add_argument(
        "--quick",
        action="store_true",
        help="a first look: 2 trials, theta in {0, 50, 100 %%}, 60 episodes cut at 10 000 steps (about 2 min)",
    )
    r.add_argument("--workers", type=int, default=os.cpu_count() or 1, help="parallel processes (default: cores)")
    r.add_argument("--ray", default=None, metavar="ADDR", help="run on Ray: 'auto', an address, or 'local'")
    r.add_argument(
        "--stage",
        choices=(*STAGES, "all"),
        default="all",
        help="paper: LCRS, variants, heuristics, planners (experiments 1-3); deep: DQN and PPO, and the egocentric "
        "PPO on multiples of LCRS's budget; "
        "sensitivity: the open choices (experiment 4); multi: several robots (experiment 5); generalize: train on "
        "the train split, test on held-out layouts of every family (experiment 6); adaptive: adaptive "
        "theta (experiment 7); noise: the agents under noise, and the noise-robust LCRS (experiment 8); all: every "
        "stage in that order",
    )
    r.add_argument(
        "--env-arg", action="append", default=[], metavar="KEY=VALUE", help="a SweepField-v0 keyword for every run"
    )
    r.add_argument("--no-progress", action="store_true")
    r.add_argument("--out", required=True)
    rep = sub.add_parser("report", help="rebuild REPRODUCTION.md and figures from a reproduction's files")
    rep.add_argument("dir")
    rep.add_argument("--docs", default=None, help="write there instead of DIR (e.g. docs)")
    _evaluate_parser(sub)
    lb = sub.add_parser("leaderboard", help="build leaderboard.md and its figures from result files")
    lb.add_argument("results", metavar="RESULTS_DIR", help="a folder of result files (any depth)")
    lb.add_argument("--docs", default="docs", help="where leaderboard.md and figures/ go (default: docs)")
    args = p.parse_args(argv)
    if args.command == "evaluate":
        return _evaluate(args)
    if args.command == "leaderboard":
        from baselines.experiments.leaderboard import build

        with one_line_errors():
            docs = out_folder(args.docs, "--docs")
            build(args.results, docs)
        print(f"wrote {docs / 'leaderboard.md'} and {docs / 'figures'}/leaderboard_<suite>.png")
        return 0

    with one_line_errors():
        if args.command == "reproduce":
            if args.workers < 1:
                raise ValueError(f"--workers must be >= 1, got {args.workers}")
            plan = QUICK if args.quick else FULL
            extra = _env_args(args.env_arg, ("theta", *LAYOUT_KEYS))
            check_env_args(extra)
            out = out_folder(args.out)
            if extra:
                plan = dataclasses.replace(plan, env_kwargs={**plan.env_kwargs, **extra})
            stages = STAGES if args.stage == "all" else (args.stage,)
            with FolderLock(out):
                reproduce(out, plan, args.workers, args.ray, not args.no_progress, stages)
                build_report(out, out)
            print(f"wrote {out / 'REPRODUCTION.md'} and {out / 'figures'}/")
        else:
            run_dir = Path(args.dir)
            if not (run_dir / "plan.json").is_file():
                raise ValueError(
                    f"{run_dir} holds no reproduction (no plan.json); give the --out of sweepfield reproduce"
                )
            dest = out_folder(args.docs, "--docs") if args.docs else run_dir
            build_report(run_dir, dest)
            print(f"wrote {dest / 'REPRODUCTION.md'} and {dest / 'figures'}/")
    return 0


def _evaluate_parser(sub: Any) -> None:
    from sweep_env.benchmark import SUITES

    e = sub.add_parser(
        "evaluate",
        help="score a policy on a benchmark suite and write its result file (docs/benchmark.md)",
        description="Score a policy on a suite of sweep_env.benchmark: one call of evaluate(), the result written "
        "atomically as JSON.",
    )
    e.add_argument(
        "--policy",
        required=True,
        help="module:attr (a policy, or a function of no arguments that makes one), a registry agent's name "
        "(trained first on the suite's train split) or a saved Stable-Baselines3 model (.zip)",
    )
    e.add_argument("--suite", default="heldout-v1", help=f"one of {', '.join(SUITES)} (default heldout-v1)")
    e.add_argument("--out", required=True, help="the result file to write (.json)")
    e.add_argument("--families", default=None, help="comma-separated: some of the suite's families only")
    e.add_argument("--limit", type=int, default=None, help="the first k layouts of each family (a quick check)")
    e.add_argument("--budget", type=int, default=None, help="env steps a registry agent trains (default: suite's)")
    e.add_argument("--num-envs", type=int, default=1, help="episodes at a time for a policy with act_batch")
    e.add_argument("--seed", type=int, default=0)
    e.add_argument("--no-progress", action="store_true")


def _evaluate(args: argparse.Namespace) -> int:
    """``sweepfield evaluate``: one evaluate() call; prints the per-family summary."""
    from sweep_env.benchmark import evaluate

    with one_line_errors():
        out = Path(args.out)
        if out.is_dir() or out.suffix != ".json":
            raise ValueError(f"--out must be a .json file path, got {args.out!r}")
        families = None
        if args.families is not None:
            families = [f.strip() for f in args.families.split(",") if f.strip()]
            if not families:
                raise ValueError("--families is empty; give comma-separated family names")
        sys.path.insert(0, os.getcwd())  # module:attr from the current folder, as python -m would find it
        result = evaluate(
            args.policy,
            args.suite,
            families=families,
            limit=args.limit,
            budget=args.budget,
            num_envs=args.num_envs,
            seed=args.seed,
            progress=not args.no_progress,
        )
        result.save(out)
    print(f"{result.suite}, {result.agent['name']}: T80 / lower bound, IQM [95 % CI], per family")
    for fam, agg in result.summary["families"].items():
        print(
            f"  {fam:11s} {agg['iqm']:6.2f} [{agg['ci'][0]:.2f}, {agg['ci'][1]:.2f}]  completed {agg['completed']:.0%}"
            f"  ({agg['episodes']} episodes)"
        )
    print(f"wrote {out}" + (" (limited: not a leaderboard entry)" if result.limited else ""))
    return 0


def compare_main(argv: Sequence[str] | None = None) -> int:

    p = argparse.ArgumentParser(
        prog="python -m baselines.compare",
        description=COMPARE_DOC,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    p.add_argument(
        "--agents",
        default="lcrs,sarsa_s,sarsa_m,sarsa,heuristic,random_bounce,random,ba_star,spiral_stc,dqn,ppo",
        help=f"comma-separated, from: {', '.join(REGISTRY)}",
    )
    p.add_argument("--trials", type=int, default=3)
    p.add_argument("--episodes", type=int, default=200)
    p.add_argument("--eval-episodes", type=int, default=10, help="frozen episodes after learning (learners)")
    p.add_argument("--sb3-steps", type=int, default=None, help="SB3 budget per trial (default: LCRS's steps)")
    p.add_argument(
        "--sb3-budget-factor",
        type=float,
        default=1.0,
        help="SB3 budget: this many times the steps of the LCRS run of the same trial (default 1)",
    )
    p.add_argument(
        "--coverage-goal",
        type=float,
        default=None,
        help="the episode's goal (default 0.8); 0.9 or 0.99 with a step cap (--env-arg max_episode_steps=N) "
        "adds T90 / T99 to the summary",
    )
    p.add_argument(
        "--env-arg",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="any SweepField-v0 keyword (or max_episode_steps)",
    )
    p.add_argument(
        "--agent-arg", action="append", default=[], metavar="KEY=VALUE", help="an LCRSConfig field for the LCRS agents"
    )
    p.add_argument(
        "--protocol",
        choices=("paper", "generalize"),
        default="paper",
        help="paper: trials x episodes on fixed fields (default); generalize: each agent (--trials seeds for a "
        "learner) on a benchmark suite through sweep_env.benchmark.evaluate (experiment 6): --suite, --budget, "
        "--layouts",
    )
    p.add_argument("--suite", default="heldout-v1", help="generalize: the benchmark suite (default heldout-v1)")
    p.add_argument("--budget", type=int, default=None, help="generalize: env steps of training (default: suite's)")
    p.add_argument(
        "--layouts", type=int, default=None, help="generalize: the first k layouts of each track (default: all)"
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
    try:
        check_budget_factor("--sb3-budget-factor", args.sb3_budget_factor)
    except ValueError as err:
        raise SystemExit(f"error: {err}") from None
    if args.sb3_budget_factor != 1 and args.sb3_steps is not None:
        raise SystemExit("error: give --sb3-steps or --sb3-budget-factor, not both")
    agents = [a.strip() for a in args.agents.split(",") if a.strip()]
    if not agents:
        raise SystemExit(f"error: --agents is empty; give a comma-separated list from: {', '.join(REGISTRY)}")
    env_kwargs = _env_args(args.env_arg, LAYOUT_KEYS)
    agent_kwargs = parse_kv(args.agent_arg, "--agent-arg", LCRS_FIELDS)
    try:
        LCRSConfig(**agent_kwargs)
    except ValueError as err:
        raise SystemExit(f"error: --agent-arg: {err}") from None
    if args.coverage_goal is not None:
        if "coverage_goal" in env_kwargs:
            raise SystemExit(
                "error: coverage_goal is given twice: --coverage-goal and --env-arg coverage_goal; keep one"
            )
        env_kwargs["coverage_goal"] = args.coverage_goal
    check_env_args(env_kwargs)
    goal = env_kwargs.get("coverage_goal", 0.8)
    out = out_folder(args.out)
    t0 = time.perf_counter()
    if args.protocol == "generalize":
        return _compare_generalize(args, agents, env_kwargs, out)
    with one_line_errors(), FolderLock(out):
        specs = compare_specs(
            agents,
            args.trials,
            args.episodes,
            env_kwargs,
            eval_episodes=args.eval_episodes,
            sb3_steps=args.sb3_steps,
            budget_factor=args.sb3_budget_factor,
            media=not args.no_media,
            agent_kwargs=agent_kwargs,
        )
        results = execute(specs, out / "runs", Executor(args.workers), progress=not args.no_progress)
        records = [results[s.key] for s in sorted(specs, key=lambda s: (agents.index(s.agent), s.trial))]
        for s in specs:
            for name in (f"{s.media}.mp4", f"final_field_{s.media}.png") if s.media else ():
                src = out / "runs" / f"{s.key}.{name}"
                if src.exists():
                    write_bytes(out / name, src.read_bytes())
        wall = time.perf_counter() - t0
        header = (
            f"{args.trials} trials x {args.episodes} episodes (trial i: layout seed i, agent seed i); "
            f"env {env_kwargs or 'defaults'}; {args.workers} worker(s); wall time {wall:.0f} s; "
            f"{platform.machine()}, Python {platform.python_version()}.\n\n"
            f"Command: `python -m baselines.compare {shlex.join(argv if argv is not None else sys.argv[1:])}`"
        )
        write_outputs(records, out, header, args.episodes, goal)
    print((out / "summary.md").read_text())
    print(
        f"wrote {out}/summary.csv, summary.md, learning_curves.png, coverage_steps.png, records.json"
        + ("" if args.no_media else ", <agent>.mp4, final_field_<agent>.png")
    )
    return 0


def _compare_generalize(args: argparse.Namespace, agents: list[str], env_kwargs: dict, out: Path) -> int:
    """``--protocol generalize``: ``agents`` on a benchmark suite (experiment 6's runs); writes summary.md and
    each agent's result files under results/."""
    from baselines.experiments import leaderboard
    from baselines.experiments.generalize import family_markdown, family_scores, gather
    from baselines.experiments.plan import suite_specs

    ignored = [
        flag
        for flag, given in (
            ("--agent-arg", args.agent_arg),
            ("--env-arg", env_kwargs),
            ("--sb3-steps", args.sb3_steps is not None),
            ("--sb3-budget-factor", args.sb3_budget_factor != 1.0),
            ("--coverage-goal", args.coverage_goal is not None),
        )
        if given
    ]
    if ignored:
        raise SystemExit(
            f"error: --protocol generalize takes no {', '.join(ignored)} (the suite sets the envs; the budget is "
            "--budget)"
        )
    with one_line_errors(), FolderLock(out):
        runs = [
            (args.suite, a, seed, spec)
            for a in agents
            for seed in range(args.trials if entry(a).learns else 1)
            for spec in suite_specs(a, seed, args.suite, args.budget, args.layouts)
        ]
        results = execute([r[3] for r in runs], out / "runs", Executor(args.workers), progress=not args.no_progress)
        by_suite = gather(runs, results.get, (args.suite,))
        paths = leaderboard.export(by_suite, out / "results")
        text = "\n".join(
            [
                f"{args.suite} through sweep_env.benchmark.evaluate, {args.trials} seeds per learner.",
                "",
                f"Command: `python -m baselines.compare {shlex.join(sys.argv[1:])}`",
                "",
                *family_markdown(family_scores(by_suite.get(args.suite, {}))),
                "",
            ]
        )
        write_text(out / "summary.md", text)
    print(text)
    print(f"wrote {out}/summary.md and {len(paths)} result files under {out}/results/")
    return 0
