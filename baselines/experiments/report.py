"""The reproduction report: REPRODUCTION.md and figures/ built from a reproduction's result files alone.

Every number in it comes from a run; the discussion is generated from the data.
Each experiment is one function that returns its markdown and adds its
findings (one data-backed sentence per claim of the paper) to the discussion.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from baselines.experiments import verdicts
from baselines.experiments.jobs import RunSpec, load_result
from baselines.experiments.metrics import episode_metrics, mean_coverage_curve
from baselines.experiments.plan import (
    DEEP,
    FIG5_MARKS,
    PAPER_FIG4_MIN,
    PAPER_HEURISTICS,
    PAPER_LCRS_0_199,
    PAPER_TABLE4,
    READINGS,
    VARIANTS,
    Plan,
    fig5_ratio,
    heuristic_spec,
    lcrs_spec,
    noise_settings,
    noise_spec,
    plan_runs,
    team_spec,
)
from baselines.experiments.plots import plot_coverage_curves, plot_step_curves, save_figure
from baselines.experiments.protocol import TrialRecord, window_mean
from baselines.experiments.registry import REGISTRY
from sweep_env import stats
from sweep_env.files import read_json, write_bytes, write_text
from sweep_env.stats import spearman

PAPER_ORDER = sorted(PAPER_TABLE4, key=PAPER_TABLE4.get)


@dataclass
class Context:
    """What every section of the report shares: the plan, the result files, the figures folder."""

    plan: Plan
    run_dir: Path
    figs: Path
    load: Callable[[str], TrialRecord | None]
    findings: list[str] = field(default_factory=list)
    missing: set[str] = field(default_factory=set)
    """Keys of the plan's runs that have no result yet."""
    by_theta: dict[float, list[TrialRecord]] = field(default_factory=dict)
    theta_rows: list[tuple[float, float, float, int]] = field(default_factory=list)
    t4: dict[str, tuple[float, float, int]] = field(default_factory=dict)
    cut: dict[str, list[int]] = field(default_factory=dict)
    timing: list[dict[str, Any]] = field(default_factory=list)
    """timing.json: one entry per stage call (wall time, workers, the machine's CartPole rate)."""
    verdict: dict[str, Any] = field(default_factory=dict)
    """Figures the summary quotes, as the sections found them."""
    headlines: dict[int, tuple[str, str]] = field(default_factory=dict)
    """Experiment number -> (its title, its headline figure in one sentence), for the summary."""
    decided: dict[str, Any] = field(default_factory=dict)
    """Each claim's :class:`~baselines.experiments.verdicts.Verdict`, as the sections decided it."""
    bench: dict[str, dict[str, list[Any]]] = field(default_factory=dict)
    """Experiment 6's benchmark results (``suite -> agent -> [Result per seed]``): the leaderboard's entries."""

    @property
    def window(self) -> tuple[int, int]:
        return self.plan.window

    def records(self, specs: list[RunSpec]) -> list[TrialRecord]:
        """The records of the runs that have finished; the others are counted as missing."""
        recs = [self.load(s.key) for s in specs]
        self.missing.update(s.key for s, r in zip(specs, recs, strict=True) if r is None)
        return [r for r in recs if r is not None]

    def trials(self, specs: list[RunSpec], window: tuple[int, int] | None = None) -> Trials | None:
        """The finished runs' :class:`Trials` over ``window`` (the plan's by default); None if none finished."""
        recs = self.records(specs)
        return Trials.of(recs, *(window or self.window)) if recs else None


@dataclass(frozen=True)
class Trials:
    """One cell of a table: per-trial scores (each run's mean steps over a window of episodes), their aggregate
    (IQM with its 95 % CI, median, mean; :mod:`sweep_env.stats`) and what the time limit cut."""

    scores: tuple[float, ...]
    agg: stats.Aggregate
    episodes: int
    cut: int
    """Episodes of the window cut by the time limit (they count with its steps)."""
    trials_cut: int
    """Trials with at least one cut episode in the window."""

    @classmethod
    def of(cls, recs: list[TrialRecord], lo: int, hi: int) -> Trials:
        scores = tuple(window_mean(r, lo, hi) for r in recs)
        cuts = [sum(not e["terminated"] for e in r.episodes[lo:hi]) for r in recs]
        episodes = sum(len(r.episodes[lo:hi]) for r in recs)
        return cls(scores, stats.aggregate(scores), episodes, sum(cuts), sum(c > 0 for c in cuts))

    @property
    def n(self) -> int:
        return len(self.scores)

    def cells(self) -> str:
        """The table cells of :data:`STAT_HEAD`."""
        a = self.agg
        return (
            f"{a.iqm:.0f} {a.ci()} | {a.median:.0f} | {a.mean:.0f} | {self.cut} of {self.episodes} "
            f"| {self.trials_cut} of {self.n}"
        )


STAT_HEAD = "IQM [95 % CI] | median | mean | episodes cut | trials with a cut"
"""The columns every table of trials carries (:meth:`Trials.cells`)."""
STAT_ALIGN = " ---: | ---: | ---: | ---: | ---: |"


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def header(ctx: Context) -> list[str]:
    return [
        "# Reproduction report",
        "",
        "Regenerated by `sweepfield report` from the result files of one reproduction; every number below comes "
        "from those files. The paper's numbers (docs/paper-notes.md, \"the paper's figures\") are quoted beside "
        "ours. Absolute step counts depend on field, robot and step sizes the paper does not give "
        "(docs/paper-notes.md), so ratios and orderings are what should agree.",
        "",
    ]


def summary(ctx: Context) -> list[str]:
    """The verdict block and one line per experiment, as the sections found them."""
    md = ["## Summary", "", "### Does the paper's claim hold?", "", *verdict_lines(ctx), ""]
    if ctx.headlines:
        md += ["### The experiments", ""]
        md += [f"- **Experiment {n}** ({title}): {text}" for n, (title, text) in sorted(ctx.headlines.items())]
        md.append("")
    return md


def _trial_count(cells: Iterable[Trials]) -> str:
    """The trials behind a table's cells: "10", or "8-10" where cells have different counts."""
    ns = sorted({c.n for c in cells})
    return "0" if not ns else str(ns[0]) if len(ns) == 1 else f"{ns[0]}-{ns[-1]}"


def method(ctx: Context) -> list[str]:
    plan = ctx.plan
    lo, hi = ctx.window
    return [
        "## Method",
        "",
        f"Plan `{plan.name}`: {plan.trials} trials planned (trial i: layout seed i, agent seed i; each table says how "
        f"many have results), {plan.episodes} "
        f"episodes, theta in {{{', '.join(f'{t:.0%}' for t in plan.thetas)}}}, env {plan.env_kwargs}; "
        f"DQN/PPO: {plan.deep_trials} trials, budget "
        + (f"{plan.deep_steps} steps" if plan.deep_steps else "the steps of the LCRS run of the same trial")
        + ".",
        "",
        f"Statistics: a trial's score is its mean steps over episodes {lo}-{hi - 1} (a cut episode counts with the "
        "time limit's steps). Tables give the interquartile mean (IQM) over trials with its 95 % stratified-"
        "bootstrap confidence interval, the median, the mean, the episodes cut and the trials with a cut episode; "
        "comparisons between agents use the probability of improvement (Agarwal et al. 2021; "
        "`sweep_env.stats`). Each claim is decided by a rule stated once "
        "(`baselines.experiments.verdicts`, docs/paper-notes.md).",
        "",
        f"Command: `sweepfield reproduce {'--quick ' if plan.name == 'quick' else ''}--out {ctx.run_dir}` then "
        f"`sweepfield report {ctx.run_dir}`.",
        "",
    ]


def appendix(ctx: Context) -> list[str]:
    """The stage timings and the machine."""
    timing = [t for t in ctx.timing if t["plan"] == ctx.plan.name]
    if not timing:
        return []
    md = [
        "## Appendix: stage timings",
        "",
        "| stage | runs | runs done in that call | wall time | workers | CartPole-v1 steps/s | when |",
        "| --- | ---: | ---: | ---: | ---: | ---: | --- |",
    ]
    md += [
        f"| {t['stage']} | {t['runs']} | {t['new_runs']} | {t['wall_seconds']:.0f} s | {t['workers']} "
        f"| {t.get('cartpole_steps_per_s', '-')} | {t['when']} |"
        for t in timing
    ]
    last = timing[-1]
    md += [
        "",
        f"Machine: {last['platform']}, {last['cpus']} CPUs; Python {last['python']}, numpy {last['numpy']}, "
        f"gymnasium {last['gymnasium']}, torch {last['torch']}, stable-baselines3 {last['stable_baselines3']}, "
        f"ray {last['ray']}. The CartPole-v1 rate (uniform-random actions, measured before each stage) is "
        "the yardstick for the wall times: machines differ about 2x from session to session.",
        "",
    ]
    return md


def experiment1(ctx: Context) -> list[str]:
    """Fig. 4 (steps against theta, with the variants of ``plan.variant_agents``) and Fig. 5 (theta = 100 %
    against 50 % along the way), each decided by its rule (:mod:`baselines.experiments.verdicts`)."""
    plt = _pyplot()
    plan, (lo, hi) = ctx.plan, ctx.window
    curves: dict[str, dict[float, Trials]] = {}
    for agent, thetas in (("lcrs", plan.thetas), *((v, plan.variant_thetas) for v in plan.variant_agents)):
        for theta in thetas:
            specs = [lcrs_spec(plan, theta, t, agent) for t in range(plan.trials)]
            cell = ctx.trials(specs)
            if cell is not None:
                curves.setdefault(agent, {})[theta] = cell
                if agent == "lcrs":
                    ctx.by_theta[theta] = ctx.records(specs)
    md = ["## Experiment 1: theta", ""]
    lcrs = curves.get("lcrs", {})
    ctx.theta_rows = [(t, c.agg.iqm, c.agg.mean, c.n) for t, c in lcrs.items()]
    if len(lcrs) >= 2:
        fig, ax = plt.subplots(figsize=(6.5, 4))
        for agent, cells in curves.items():
            th = [100 * t for t in cells]
            (line,) = ax.plot(th, [c.agg.iqm for c in cells.values()], marker="o", label=f"{agent}: IQM")
            ax.fill_between(
                th,
                [c.agg.low for c in cells.values()],
                [c.agg.high for c in cells.values()],
                color=line.get_color(),
                alpha=0.15,
            )
            ax.plot(
                th, [c.agg.mean for c in cells.values()], ls="--", color=line.get_color(), lw=1, label=f"{agent}: mean"
            )
        ax.set_xlabel("theta [%]")
        ax.set_ylabel(f"steps, episodes {lo}-{hi - 1}")
        ax.set_title("Fig. 4: steps against theta (band: 95 % CI of the IQM over trials)")
        ax.legend(fontsize=8)
        fig.tight_layout()
        save_figure(fig, ctx.figs / "fig4_theta.png")
        v = verdicts.fig4({t: c.scores for t, c in lcrs.items()})
        ctx.decided["fig4"] = v
        ctx.findings.append(v.line() + ".")
        md += [
            "![Fig. 4](figures/fig4_theta.png)",
            "",
            f"LCRS, {_trial_count(lcrs.values())} trials; per trial the mean steps over episodes {lo}-{hi - 1} "
            "(a cut episode counts with the time limit's steps); IQM over trials with its 95 % stratified-"
            "bootstrap CI, the median and the mean (docs/paper-notes.md, the verdict rules).",
            "",
            f"| theta | {STAT_HEAD} |",
            "| ---: |" + STAT_ALIGN,
            *[f"| {t:.0%} | {c.cells()} |" for t, c in lcrs.items()],
            "",
            f"Paper: steps fall as theta grows, minimum {PAPER_FIG4_MIN} at theta = 100 %. Rule: "
            f"{verdicts.RULES['Fig. 4']} Ours: **{v.outcome}**: {v.evidence}.",
            "",
        ]
        for agent, cells in curves.items():
            if agent == "lcrs" or len(cells) < 2:
                continue
            va = verdicts.fig4({t: c.scores for t, c in cells.items()})
            ctx.decided[f"fig4 {agent}"] = va
            md += [
                f"`{agent}` ({REGISTRY[agent].description}), the same protocol:",
                "",
                f"| theta | {STAT_HEAD} |",
                "| ---: |" + STAT_ALIGN,
                *[f"| {t:.0%} | {c.cells()} |" for t, c in cells.items()],
                "",
                f"By the same rule, `{agent}`'s curve is **{va.outcome}**: {va.evidence}.",
                "",
            ]
            ctx.findings.append(f"With `{agent}` (docs/lcrs.md, the trap) Fig. 4 is {va.outcome}: {va.evidence}.")
    if 1.0 in ctx.by_theta and 0.5 in ctx.by_theta:
        ratios = fig5_ratio(ctx.by_theta[1.0], ctx.by_theta[0.5], lo, hi)
        fig, ax = plt.subplots(figsize=(6.5, 4))
        xs = [100 * m for m in ratios]
        ax.plot(xs, [r[0] for r in ratios.values()], marker="o", label="ratio of IQMs")
        ax.fill_between(xs, [r[1] for r in ratios.values()], [r[2] for r in ratios.values()], alpha=0.15)
        ax.axhline(1.0, color="k", lw=0.8, ls="--")
        ax.set_xlabel("sweeping rate S_t [%]")
        ax.set_ylabel("steps(theta=100%) / steps(theta=50%)")
        ax.set_title("Fig. 5: ratio of the steps to reach each S_t (band: 95 % CI)")
        fig.tight_layout()
        save_figure(fig, ctx.figs / "fig5_ratio.png")
        v5 = verdicts.fig5(ratios, min(len(ctx.by_theta[1.0]), len(ctx.by_theta[0.5])))
        ctx.decided["fig5"] = v5
        ctx.findings.append(v5.line() + ".")
        md += [
            "![Fig. 5](figures/fig5_ratio.png)",
            "",
            "Per trial, the mean over episodes "
            f"{lo}-{hi - 1} of the first step at which S_t reached each mark; the ratio of the IQMs over trials, "
            "theta = 100 % over 50 %, with its 95 % CI (each theta's trials resampled).",
            "",
            "| S_t | " + " | ".join(f"{m:.0%}" for m in ratios) + " |",
            "| --- |" + " ---: |" * len(ratios),
            "| ratio | " + " | ".join(f"{r[0]:.3f}" for r in ratios.values()) + " |",
            "| 95 % CI | " + " | ".join(f"{r[1]:.2f}-{r[2]:.2f}" for r in ratios.values()) + " |",
            "",
            f"Paper: the ratio is about 1 for S_t up to 40 % and falls in the second half. Rule: "
            f"{verdicts.RULES['Fig. 5']} Ours: **{v5.outcome}**: {v5.evidence}.",
            "",
        ]
    parts = []
    if "fig4" in ctx.decided:
        c = [lcrs[t] for t in (min(lcrs), max(lcrs))]
        parts.append(
            f"Fig. 4 {ctx.decided['fig4'].outcome}, IQM {c[0].agg.iqm:.0f} steps at theta = {min(lcrs):.0%} and "
            f"{c[1].agg.iqm:.0f} at {max(lcrs):.0%}"
        )
    parts += [f"`{k.split()[1]}`'s curve {v.outcome}" for k, v in ctx.decided.items() if k.startswith("fig4 ")]
    if "fig5" in ctx.decided:
        parts.append(f"Fig. 5 {ctx.decided['fig5'].outcome}")
    if parts:
        ctx.headlines[1] = ("theta", "; ".join(parts) + ".")
    return md


def experiment2(ctx: Context) -> list[str]:
    """Table IV: the four variants at theta = 100 %, their order decided by its rule."""
    plan, (lo, hi) = ctx.plan, ctx.window
    md = ["## Experiment 2: Table IV (theta = 100 %)", ""]
    cells = {v: ctx.trials([lcrs_spec(plan, 1.0, t, v) for t in range(plan.trials)]) for v in VARIANTS}
    cells = {v: c for v, c in cells.items() if c is not None}
    ctx.t4 = {v: (c.agg.iqm, c.agg.mean, c.n) for v, c in cells.items()}
    if not cells:
        return md
    base = cells["lcrs"].agg.iqm if "lcrs" in cells else float("nan")
    md += [
        f"Per trial the mean steps over episodes {lo}-{hi - 1}; IQM over {_trial_count(cells.values())} trials, "
        "its 95 % CI, the "
        "median and the mean.",
        "",
        f"| algorithm | {STAT_HEAD} | paper | ours / paper (IQM) | / LCRS (IQM) | / LCRS (paper) |",
        "| --- |" + STAT_ALIGN + " ---: | ---: | ---: | ---: |",
    ]
    for v, c in cells.items():
        md.append(
            f"| {v} | {c.cells()} | {PAPER_TABLE4[v]} | {c.agg.iqm / PAPER_TABLE4[v]:.3f} | {c.agg.iqm / base:.3f} | "
            f"{PAPER_TABLE4[v] / PAPER_TABLE4['lcrs']:.3f} |"
        )
    v4 = verdicts.table4({v: c.scores for v, c in cells.items()}, PAPER_ORDER)
    ctx.decided["table4"] = v4
    ctx.findings.append(v4.line() + ".")
    md += ["", f"Rule: {verdicts.RULES['Table IV']} Ours: **{v4.outcome}**: {v4.evidence}.", ""]
    order = " < ".join(f"{v} {c.agg.iqm:.0f}" for v, c in sorted(cells.items(), key=lambda vc: vc[1].agg.iqm))
    ctx.headlines[2] = ("Table IV", f"the order {v4.outcome}: {order} (IQMs).")
    if "lcrs" in cells and "sarsa" in cells:
        vr = verdicts.paper_ratio(
            "sarsa / LCRS", cells["sarsa"].scores, cells["lcrs"].scores, PAPER_TABLE4["sarsa"] / PAPER_TABLE4["lcrs"]
        )
        ctx.decided["sarsa / LCRS"] = vr
        md += [
            f"The paper's ratio sarsa / LCRS, by the ratio rule ({verdicts.RULES['ratio']}): **{vr.outcome}**: "
            f"{vr.evidence}.",
            "",
        ]
    return md


METRIC_COLUMNS = (
    ("t80", "T80 (steps)", 0),
    ("path_px", "path px", 0),
    ("rotations", "rotations", 0),
    ("blocked", "blocked", 0),
    ("overlap", "overlap", 3),
)


def experiment3(ctx: Context) -> list[str]:
    """Fig. 9: LCRS against the heuristics, the planners and deep RL, with the field's coverage metrics."""
    plan = ctx.plan
    md = ["## Experiment 3: LCRS against Heuristics, planners, DQN and PPO", ""]
    runs = plan_runs(plan)
    curves: dict[str, list[TrialRecord]] = {"lcrs": ctx.by_theta.get(1.0, [])}
    for label, spec in runs["paper"] + runs["deep"]:
        name = label.split()[1]
        if label.startswith("exp3") and name != "lcrs":
            curves.setdefault(name, []).extend(ctx.records([spec]))
    curves = {k: v for k, v in curves.items() if v}
    lower = [r.lower_bound_steps for recs in curves.values() for r in recs if r.lower_bound_steps]
    cells = {name: Trials.of(recs, 0, plan.episodes) for name, recs in curves.items()}
    plot_step_curves(
        curves,
        ctx.figs / "fig9_steps.png",
        "Fig. 9: steps per episode (mean over trials; band: min..max)",
        "episode (DQN/PPO: episodes completed while training)",
    )
    md += [
        "![Fig. 9](figures/fig9_steps.png)",
        "",
        "Per trial the mean steps over all its episodes (the paper's Fig. 9 window, 0-199; DQN/PPO: the episodes "
        "completed while training), then the IQM over trials with its 95 % CI, the median and the mean.",
        "",
        f"| agent | trials | {STAT_HEAD} |",
        "| --- | ---: |" + STAT_ALIGN,
    ]
    md += [f"| {n} | {c.n} | {c.cells()} |" for n, c in cells.items()]
    bound = float(np.mean(lower)) if lower else float("nan")
    if lower:
        md += ["", f"Zero-overlap lower bound, mean over trials: {bound:.0f} steps."]
    # The field's coverage metrics (docs/metrics.md), over the second half of each run's episodes.
    md += [
        "",
        "Coverage metrics (docs/metrics.md): means over the second half of each run's episodes (episodes "
        f"{plan.episodes // 2}-{plan.episodes - 1}; DQN/PPO: of those completed while training), then over trials.",
        "",
        "| agent | " + " | ".join(c[1] for c in METRIC_COLUMNS) + " | T80 / lower bound |",
        "| --- |" + " ---: |" * (len(METRIC_COLUMNS) + 1),
    ]
    for name, recs in curves.items():
        m = episode_metrics(recs, plan.episodes // 2)
        row = " | ".join("-" if m[k] is None else f"{m[k]:.{d}f}" for k, _, d in METRIC_COLUMNS)
        md.append(f"| {name} | {row} | {m['t80'] / bound:.2f} |")
        ctx.verdict.setdefault("lower", {})[name] = m["t80"] / bound
    coverage = {name: mean_coverage_curve(recs) for name, recs in curves.items()}
    coverage = {k: v for k, v in coverage.items() if v is not None}
    if coverage:
        plot_coverage_curves(coverage, bound, ctx.figs / "coverage_steps.png")
        md += [
            "",
            "![coverage against steps](figures/coverage_steps.png)",
            "",
            "Coverage against steps: each run's last learning episodes (20; fixed policies: any 20), mean over "
            "trials, band min..max over trials; the dashed line is a robot that never overlaps, the dotted one "
            "the lower bound.",
        ]
    if "lcrs" in cells and "heuristic" in cells:
        cap = plan.env_kwargs.get("max_episode_steps")
        lcrs, heur = cells["lcrs"], cells["heuristic"]
        done = 1 - heur.cut / heur.episodes
        vr = verdicts.paper_ratio("LCRS / Heuristics", lcrs.scores, heur.scores, PAPER_LCRS_0_199 / PAPER_HEURISTICS)
        ctx.decided["LCRS / Heuristics"] = vr
        md += [
            "",
            f"Paper: Heuristics {PAPER_HEURISTICS}, LCRS {PAPER_LCRS_0_199} over episodes 0-199, ratio "
            f"{PAPER_LCRS_0_199 / PAPER_HEURISTICS:.2f}. Ours (IQMs): LCRS {lcrs.agg.iqm:.0f}, the paper's rule "
            f"(`heuristic`) {heur.agg.iqm:.0f} with {done:.0%} of its episodes completed (the rest cut at {cap} "
            f"steps): by the ratio rule **{vr.outcome}**, {vr.evidence}."
            + (
                f" RandomBounce {cells['random_bounce'].agg.iqm:.0f}, ratio LCRS / RandomBounce "
                f"{lcrs.agg.iqm / cells['random_bounce'].agg.iqm:.3f}."
                if "random_bounce" in cells
                else ""
            ),
        ]
        ctx.headlines[3] = (
            "LCRS against the heuristics, planners and deep RL",
            f"over episodes 0-{plan.episodes - 1}, IQM "
            + ", ".join(f"{n} {c.agg.iqm:.0f}" for n, c in sorted(cells.items(), key=lambda nc: nc[1].agg.iqm))
            + f"; LCRS / Heuristics {vr.outcome}.",
        )
        ctx.findings.append(
            vr.line()
            + (
                f"; not a like-for-like comparison: the paper's rule as we implement it completes {done:.0%} of "
                "its episodes, so the ratio measures the time limit, not a heuristic's speed"
                if done < 0.5
                else ""
            )
            + "."
        )
    for d in DEEP:
        if d in cells and "lcrs" in cells:
            ctx.findings.append(
                f"{d.upper()} on LCRS's step budget: IQM {cells[d].agg.iqm:.0f} steps per episode over its training "
                f"episodes against LCRS's {cells['lcrs'].agg.iqm:.0f} "
                f"(ratio {cells[d].agg.iqm / cells['lcrs'].agg.iqm:.3f}); the paper has no deep-RL baseline."
            )
    md.append("")
    return md


def candidate_rule(base: str, other: str) -> str | None:
    """The verdict rule that judges ``other`` as a candidate default against ``base`` (both egocentric PPOVector
    agents): the rule of :data:`verdicts.JUDGES` for the one ``PPOVectorConfig`` field that tells them apart
    (``AgentEntry.config`` over the defaults; ``cnn`` as the network it means). None when no field, more than
    one, or one no rule judges differs."""
    from baselines.ppo_vector import PPOVectorConfig

    a, b = REGISTRY[base], REGISTRY[other]
    if not all(e.kind == "vector" and e.target == "egocentric" for e in (a, b)):
        return None
    sa, sb = (PPOVectorConfig(obs_mode="egocentric", **e.config).resolved() for e in (a, b))
    differ = [k for k in sa if sa[k] != sb[k]]
    return verdicts.JUDGES.get(differ[0]) if len(differ) == 1 else None


def deep_budget(ctx: Context) -> list[str]:
    """Deep learners on more steps than LCRS had (``plan.deep_long_agents``), beside LCRS and SB3's PPO."""
    plan = ctx.plan
    deep = plan_runs(plan)["deep"]
    runs = [(label, spec) for label, spec in deep if label.startswith("budget ")]
    if not runs:
        return []
    n = plan.deep_long_trials
    basis = f"{plan.deep_steps} steps" if plan.deep_steps else "the steps of the LCRS run (theta = 100 %) of its trial"
    md = [
        "## Deep RL on more experience than LCRS had",
        "",
        f"{', '.join(plan.deep_long_agents)} train{'s' if len(plan.deep_long_agents) == 1 else ''} on "
        f"{' and '.join(f'{f:g}' for f in plan.deep_long_factors)} times {basis}, {n} trial{'s' if n != 1 else ''}"
        ", beside LCRS's episodes and SB3's `ppo` (on 1 x) of the same trials. Per row: the trials found, sums of "
        "env steps, wall time and episodes over them, mean steps to the goal over all training episodes and over "
        "each trial's last 100 (from its 16 envs), and the IQM over trials of each trial's last-100 mean with its "
        "95 % CI (trials without an episode left out).",
        "",
        "| agent | budget | trials | env steps | wall time | episodes | mean steps, all | mean steps, last 100 "
        "| IQM over trials [95 % CI] | completed, last 100 |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]

    def last100(recs: list[TrialRecord]) -> list[dict[str, Any]]:
        return [e for r in recs for e in r.episodes[-100:]]

    def scores(recs: list[TrialRecord]) -> list[float]:
        """Each trial's mean steps over its last 100 training episodes (a trial that finished none has no score)."""
        return [float(np.mean([e["steps"] for e in r.episodes[-100:]])) for r in recs if r.episodes]

    def mean(key: str, es: list[dict[str, Any]], fmt: str) -> str:
        return format(float(np.mean([e[key] for e in es])), fmt) if es else "-"

    def row(name: str, budget: str, recs: list[TrialRecord]) -> str:
        eps, all_eps, mine = last100(recs), [e for r in recs for e in r.episodes], scores(recs)
        agg = stats.aggregate(mine) if mine else None
        iqm = f"{agg.iqm:.0f} {agg.ci()}" if agg else "-"
        return (
            f"| {name} | {budget} | {len(recs)} | {sum(r.budget_steps for r in recs):,} "
            f"| {sum(r.seconds for r in recs):.0f} s | {len(all_eps)} | {mean('steps', all_eps, '.0f')} "
            f"| {mean('steps', eps, '.0f')} | {iqm} | {mean('terminated', eps, '.0%')} |"
        )

    lcrs = ctx.records([lcrs_spec(plan, 1.0, t) for t in range(n)])
    if lcrs:
        md.append(row("lcrs", "1 x (its own)", lcrs))
    ppo = ctx.records([spec for label, spec in deep if label == "exp3 ppo" and spec.trial < n])
    if ppo:
        md.append(row("ppo (SB3)", "1 x", ppo))
    found: dict[str, list[TrialRecord]] = {}
    for label, spec in runs:  # one label per agent and factor, one spec per trial
        found.setdefault(label, []).extend(ctx.records([spec]))
    for label, recs in found.items():
        if recs:
            md.append(row(label.split()[1], f"{label.split()[2][1:]} x", recs))
    md.append("")
    top = f"x{max(plan.deep_long_factors):g}"
    ref = float(np.mean([e["steps"] for e in last100(lcrs)])) if last100(lcrs) else float("nan")
    for label, recs in found.items():
        if last100(recs) and last100(lcrs) and label.endswith(top):
            last = float(np.mean([e["steps"] for e in last100(recs)]))
            ctx.findings.append(
                f"{label.split()[1]} on {top[1:]} x LCRS's step budget: {last:.0f} steps per episode over its last "
                f"100 training episodes against LCRS's {ref:.0f} over its last 100 (ratio {last / ref:.2f}, "
                f"{len(recs)} trial{'s' if len(recs) != 1 else ''})."
            )
    # The rules "cnn", "epochs" and "narrow": each later egocentric PPOVector against the nearest earlier deep_long
    # agent it is a candidate against (the default before it), at the top factor, once both have a score on every
    # trial.
    agents = plan.deep_long_agents
    for i, other in enumerate(agents):
        pair = next(((b, r) for b in reversed(agents[:i]) if (r := candidate_rule(b, other))), None)
        if pair is None:
            continue
        base_name, rule = pair
        base = scores(found.get(f"budget {base_name} {top}", []))
        mine = scores(found.get(f"budget {other} {top}", []))
        if len(mine) < n or len(base) < n:
            wait = f"{len(mine)} and {len(base)} of {n} trials scored"
            md += [f"The rule '{rule}' ({other} against {base_name}) waits for its trials: {wait}.", ""]
            continue
        v = verdicts.learns_as_well(rule, other, base_name, mine, base)
        md += [f"The rule, for {verdicts.RULES[rule]} On {top[1:]} x: **{v.outcome}**: {v.evidence}.", ""]
        ctx.findings.append(v.line() + ".")
    return md


def fig6(ctx: Context) -> list[str]:
    path = ctx.run_dir / "runs" / f"{lcrs_spec(ctx.plan, 1.0, 0).key}.final_field_fig6.png"
    if not path.exists():
        return []
    write_bytes(ctx.figs / "fig6_field.png", path.read_bytes())
    return [
        "## Fig. 6: the working field at task completion",
        "",
        "LCRS, theta = 100 %, trial 0, one frozen episode after training: swept (blue), unswept working "
        "field (white), unreachable (beige), obstacles (grey).",
        "",
        "![Fig. 6](figures/fig6_field.png)",
        "",
    ]


def _sensitivity_row(ctx: Context, name: str, trials: range) -> dict[str, Any] | None:
    """One reading of Experiment 4 over ``trials`` (IQMs over trials); None while its runs are missing."""
    plan = ctx.plan
    reading = READINGS[name]
    curve = [(th, ctx.trials([lcrs_spec(plan, th, t, "lcrs", reading) for t in trials])) for th in plan.sens_thetas]
    curve = [(th, c.agg.iqm) for th, c in curve if c]
    variants = {v: ctx.trials([lcrs_spec(plan, 1.0, t, v, reading) for t in trials]) for v in VARIANTS}
    variants = {v: c for v, c in variants.items() if c}
    lcrs_all = ctx.records([lcrs_spec(plan, 1.0, t, "lcrs", reading) for t in trials])
    bounce = ctx.records([heuristic_spec(plan, "random_bounce", t, reading) for t in trials])
    if len(curve) < 3 or len(variants) < 4 or not lcrs_all or not bounce:
        return None
    specs = [lcrs_spec(plan, th, t, "lcrs", reading) for th in plan.sens_thetas for t in trials]
    specs += [lcrs_spec(plan, 1.0, t, v, reading) for v in VARIANTS if v != "lcrs" for t in trials]
    specs += [heuristic_spec(plan, "random_bounce", t, reading) for t in trials]
    return {
        "reading": reading,
        "rho": spearman([c[0] for c in curve], [c[1] for c in curve]),
        "hi_lo": curve[-1][1] / curve[0][1],
        "order": sorted(variants, key=lambda v: variants[v].agg.iqm),
        "sarsa_lcrs": variants["sarsa"].agg.iqm / variants["lcrs"].agg.iqm,
        "lcrs_bounce": Trials.of(lcrs_all, 0, plan.episodes).agg.iqm / Trials.of(bounce, 0, plan.episodes).agg.iqm,
        "lcrs": variants["lcrs"].agg,
        "seconds": sum(r.seconds for r in ctx.records(specs)),
    }


def _claims(row: dict[str, Any]) -> dict[str, bool]:
    """Which of the paper's claims a reading reproduces (the rule is stated under the table)."""
    return {
        "steps fall as theta grows": row["rho"] <= -0.7 and row["hi_lo"] < 1.0,
        "Table IV's order": row["order"] == PAPER_ORDER,
        "LCRS best of the four": row["order"][0] == "lcrs",
        "sarsa worst of the four": row["order"][-1] == "sarsa",
        "LCRS faster than a heuristic": row["lcrs_bounce"] < 1.0,
    }


def experiment4(ctx: Context) -> list[str]:
    """Sensitivity: how much the paper's conclusions hang on the choices it leaves open."""
    plan = ctx.plan
    if not plan.readings:
        return []
    found = [_sensitivity_row(ctx, name, range(plan.sens_trials)) for name in plan.readings]
    rows = [r for r in found if r is not None]
    md = [
        "## Experiment 4: how much the conclusions hang on the paper's open choices",
        "",
        f"Each reading changes one choice the paper leaves open (docs/paper-notes.md) and reruns LCRS at theta in "
        f"{{{', '.join(f'{t:.0%}' for t in plan.sens_thetas)}}} and the four variants at theta = 100 % "
        f"({plan.sens_trials} trials, {plan.episodes} episodes, the same protocol; trial i: layout seed i). "
        "Every figure is an IQM over trials of each trial's mean steps: Spearman is between theta and LCRS's IQM "
        f"over episodes {ctx.window[0]}-{ctx.window[1] - 1}; LCRS / RandomBounce compares IQMs over all episodes, as "
        "Fig. 9 does.",
        "",
        "| reading | Spearman(theta, IQM) | IQM 100 % / 0 % | Table IV order (IQM) | sarsa / LCRS "
        "| LCRS / RandomBounce | LCRS IQM at 100 % [95 % CI] | run time |",
        "| --- | ---: | ---: | --- | ---: | ---: | ---: | ---: |",
        f"| **paper** | falls (< 0) | < 1 | {' < '.join(PAPER_ORDER)} | "
        f"{PAPER_TABLE4['sarsa'] / PAPER_TABLE4['lcrs']:.2f} | {PAPER_LCRS_0_199 / PAPER_HEURISTICS:.2f} "
        f"(Heuristics) | {PAPER_TABLE4['lcrs']} | |",
    ]
    sentences = []
    for r in rows:
        md.append(
            f"| {r['reading'].name} | {r['rho']:+.3f} | {r['hi_lo']:.3f} | {' < '.join(r['order'])} | "
            f"{r['sarsa_lcrs']:.3f} | {r['lcrs_bounce']:.3f} | {r['lcrs'].iqm:.0f} {r['lcrs'].ci()} | "
            f"{r['seconds']:.0f} s |"
        )
        claims = _claims(r)
        yes = [c for c, ok in claims.items() if ok]
        no = [c for c, ok in claims.items() if not ok]
        sentences.append(
            f"- **{r['reading'].name}** ({r['reading'].choice}): reproduces "
            + (", ".join(yes) if yes else "none of the paper's claims")
            + ("; not " + ", ".join(no) if no else "")
            + "."
        )
    if rows:
        claims = [_claims(r) for r in rows]
        ctx.headlines[4] = (
            "the paper's open choices",
            "; ".join(f"{sum(c[k] for c in claims)} of {len(rows)} readings reproduce {k}" for k in claims[0]) + ".",
        )
        md += [
            "",
            "A claim counts as reproduced when: Spearman <= -0.7 and 100 % / 0 % < 1 (steps fall as theta grows); "
            "the four variants in the paper's order; LCRS the lowest, sarsa the highest of the four; "
            f"LCRS / RandomBounce < 1, each on IQMs. With {plan.sens_trials} trials the spread over layouts is "
            "large (the CI column): an order between two variants a few per cent apart is not a finding. Run time: "
            "the summed "
            "time of the reading's runs in one process each (runs shared with other readings or stages count in "
            "each).",
            "",
            *sentences,
            *_sensitivity_time(ctx, rows),
        ]
    md.append("")
    return md


def _sensitivity_time(ctx: Context, rows: list[dict[str, Any]]) -> list[str]:
    """The sensitivity stage's wall time against its 30 min aim on a 2-core machine, with the costliest reading.

    Over the aim, it also says what the first 3 trials alone (what would fit) conclude differently."""
    calls = [t for t in ctx.timing if t.get("stage") == "sensitivity" and t.get("new_runs")]
    if not calls or not rows:
        return []
    wall = sum(t["wall_seconds"] for t in calls)
    last = calls[-1]
    top = max(rows, key=lambda r: r["seconds"])
    share = top["seconds"] / sum(r["seconds"] for r in rows)
    text = (
        f"The stage took {wall:.0f} s ({wall / 60:.1f} min) on {last['workers']} workers, at a CartPole-v1 rate "
        f"of {last.get('cartpole_steps_per_s', 0):.0f} steps/s; the costliest reading is {top['reading'].name} "
        f"({share:.0%} of the run time above)."
    )
    few = 3
    if wall > 1800 and ctx.plan.sens_trials > few:
        text += " That is more than the 30 min it is meant to take on a 2-core machine. "
        changed = []
        for r in rows:
            sub = _sensitivity_row(ctx, r["reading"].name, range(few))
            if sub is None:
                continue
            full, part = _claims(r), _claims(sub)
            for claim in full:
                if full[claim] != part[claim]:
                    how = "would be lost" if full[claim] else "would appear"
                    changed.append(
                        f"{r['reading'].name}: {claim} {how} (Spearman {sub['rho']:+.2f})"
                        if claim.startswith("steps fall")
                        else f"{r['reading'].name}: {claim} {how}"
                    )
        if changed:
            text += (
                f"With trials 0-{few - 1} only (about {few}/{ctx.plan.sens_trials} of the time), these conclusions "
                f"would change: {'; '.join(changed)}. So all {ctx.plan.sens_trials} trials are kept."
            )
        else:
            text += (
                f"Trials 0-{few - 1} alone reach the same conclusions on every reading; {ctx.plan.sens_trials} "
                "trials are kept for the spread."
            )
    return ["", text]


def experiment5(ctx: Context) -> list[str]:
    """Several robots: team steps to the goal, the speed-up over one robot, and the overlap between robots."""
    plan = ctx.plan
    if len(plan.multi_robots) < 2 or not plan.multi_agents:
        return []
    plt = _pyplot()
    lo, hi = ctx.window
    rows, curves = [], {}
    for agent in plan.multi_agents:
        base = None
        for k in plan.multi_robots:
            specs = [team_spec(plan, agent, k, t) for t in range(plan.multi_trials)]
            cell = ctx.trials(specs)
            if cell is None:
                continue
            overlap = [e.get("robot_overlap", 0.0) for r in ctx.records(specs) for e in r.episodes[lo:hi]]
            if k == 1:
                base = cell.agg.iqm
            speed = base / cell.agg.iqm if base else float("nan")
            rows.append((agent, k, cell, speed, float(np.mean(overlap))))
            curves.setdefault(agent, []).append((k, speed))
    if not rows:
        return []
    fig, ax = plt.subplots(figsize=(6.5, 4))
    ks = list(plan.multi_robots)
    ax.plot(ks, ks, color="k", ls="--", lw=1, label="k: an even split")
    for agent, pts in curves.items():
        ax.plot([p[0] for p in pts], [p[1] for p in pts], marker="o", label=agent)
    ax.set_xlabel("robots k")
    ax.set_ylabel("speed-up: team steps with 1 robot / with k")
    ax.set_title("Experiment 5: sweeping with several robots")
    ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, ctx.figs / "multi_speedup.png")
    md = [
        "## Experiment 5: several robots",
        "",
        f"Teams of k robots on one field (`sweep_env.parallel_env`, docs/multi.md), theta = 100 %, "
        f"{plan.multi_trials} trials (trial i: layout seed i), {plan.episodes} episodes; team steps to the goal, "
        f"mean over episodes {lo}-{hi - 1}, then the IQM over trials. The speed-up is the IQM of one robot over "
        "that of k (k if the robots split the work evenly); the overlap between robots is the share of swept "
        "cells that more than one robot swept. `lcrs`: one agent per robot; `lcrs_shared`: every robot updates "
        "one set of macros and values. With one robot both are LCRS of experiments 1-2.",
        "",
        "![speed-up](figures/multi_speedup.png)",
        "",
        f"| agent | robots | {STAT_HEAD} | speed-up | speed-up / k | overlap between robots |",
        "| --- | ---: |" + STAT_ALIGN + " ---: | ---: | ---: |",
        *[f"| {a} | {k} | {c.cells()} | {sp:.3f} | {sp / k:.3f} | {ov:.1%} |" for a, k, c, sp, ov in rows],
        "",
    ]
    above = [r for r in rows if r[1] > 1 and r[3] / r[1] > 1.05]
    if above:
        a, k, *_ = max(above, key=lambda r: r[3] / r[1])
        one = next(r for r in rows if r[0] == a and r[1] == 1)[2]
        md += [
            f"A speed-up above k (up to {max(r[3] / r[1] for r in above):.2f} k, {a} with {k} robots) means the team "
            "beats k robots' share of one robot's work. Two things likely contribute (neither is measured "
            "apart here): a team starts spread around the centre, each robot facing outwards, so it reaches "
            "early the far pockets one robot reaches last; and one robot's figure holds its slowest episodes "
            f"({a}: {one.cut} of {one.episodes} of them cut at the time limit with one robot).",
            "",
        ]
    best = {a: max((r for r in rows if r[0] == a), key=lambda r: r[1]) for a in curves}
    ctx.verdict["multi"] = best
    ctx.headlines[5] = (
        "several robots",
        "; ".join(f"{r[1]} {a} robots: speed-up {r[3]:.2f} (even split {r[1]})" for a, r in best.items()) + ".",
    )
    ctx.findings.append(
        "Several robots (the paper's future work): with "
        + "; ".join(
            f"{a}, {r[1]} robots take {r[2].agg.iqm:.0f} team steps (IQM), a speed-up of {r[3]:.2f} (an even split: "
            f"{r[1]}), {r[4]:.0%} of the swept cells swept by more than one"
            for a, r in best.items()
        )
        + "."
    )
    return md


def bench_results(ctx: Context, stage: str) -> dict[str, dict[str, list[Any]]]:
    """``suite -> agent -> [Result per seed]`` of a benchmark stage ('generalize': experiment 6 and the
    leaderboard, 'levels': experiment 9), from its finished runs."""
    from baselines.experiments.generalize import gather
    from baselines.experiments.plan import generalize_runs, levels_runs

    plan = ctx.plan
    if stage == "generalize":
        runs, suites = generalize_runs(plan), plan.gen_suites
    else:
        runs, suites = [("levels-v1", a, seed, spec) for a, seed, spec in levels_runs(plan)], ("levels-v1",)
    return gather(runs, ctx.load, suites, on_missing=ctx.missing.update)


def _budget_words(plan: Plan, suite: str) -> str:
    from sweep_env.benchmark import get_suite

    return f"{plan.gen_budget or get_suite(suite).budget:,}"


def experiment6(ctx: Context) -> list[str]:
    """Generalization: every agent on the held-out layouts of each family, trained on rects (heldout-v1: the
    cross-family block) or on the family's own train split (indist-v1: the in-family block)."""
    from baselines.experiments.generalize import family_markdown, family_scores

    plan = ctx.plan
    results = bench_results(ctx, "generalize")
    ctx.bench = results
    if not results:
        return []
    blocks = {"heldout-v1": "cross-family (trained on `rects`)", "indist-v1": "in-family (trained on the family)"}
    scores = {suite: family_scores(by_agent) for suite, by_agent in results.items()}
    limit = f" (here only the first {plan.gen_limit} of each family)" if plan.gen_limit else ""
    slow = [a for a in plan.gen_learners if plan.gen_slow_of(a)]
    rates = {"sb3": "SB3's PPO trains at about 900 steps/s", "vector": "the egocentric PPO at 2-4k"}
    why = [w for kind, w in rates.items() if any(REGISTRY[a].kind == kind for a in slow)]
    slow_words = (
        f" ({', '.join(slow)}: {plan.gen_sb3_seeds} seeds on {', '.join(plan.gen_sb3_suites)} only, since "
        f"{' and '.join(why)})"
        if slow
        else ""
    )
    md = [
        "## Experiment 6: generalization to held-out layouts and other map families",
        "",
        "The benchmark's suites (docs/benchmark.md) through `sweep_env.benchmark.evaluate`, the call that scores "
        "anyone's agent: `heldout-v1` trains each learner on the train split of `rects` (the cross-family block), "
        "`indist-v1` on each family's own train split (the in-family block), for "
        f"{_budget_words(plan, 'heldout-v1')} env steps; then one episode on each test layout of every "
        f"family{limit}, cut at 20 000 steps (a cut episode counts with those steps). Learners: "
        f"{', '.join(plan.gen_learners)}, {plan.gen_seeds} seed(s){slow_words}; fixed policies and planners: "
        f"{', '.join(plan.gen_fixed)} ({plan.gen_seeds} seed(s), a planner one), whose in-family episodes are "
        "their cross-family ones (they do not train). Scores are per layout: T80 / that layout's zero-overlap "
        "lower bound, and T80 / BA*'s T80 on the same layout, so that a family's difficulty is not read as a gap. "
        "Each is the IQM over the episodes (layouts and seeds) with its 95 % bootstrap CI.",
        "",
    ]
    for suite, rows in scores.items():
        md += [
            f"### {suite}: {blocks.get(suite, suite)}",
            "",
            *family_markdown(rows),
        ]
        md.append("")
    both = [s for s in ("heldout-v1", "indist-v1") if s in scores]
    if len(both) == 2:
        cross = {(r.agent, r.family): r for r in scores["heldout-v1"]}
        learners = [a for a in plan.gen_learners if any(r.agent == a for r in scores["indist-v1"])]
        lines = []
        for a in learners:
            parts = []
            for r in scores["indist-v1"]:
                c = cross.get((a, r.family))
                if r.agent != a or c is None or r.family == "rects":
                    continue
                ratio = stats.ratio_of_iqms(
                    [e["t80_lb"] for res in results["indist-v1"][a] for e in res.episodes if e["family"] == r.family],
                    [e["t80_lb"] for res in results["heldout-v1"][a] for e in res.episodes if e["family"] == r.family],
                )
                parts.append(f"{r.family} {ratio[0]:.3f} [{ratio[1]:.3f}, {ratio[2]:.3f}]")
            if parts:
                lines.append(f"`{a}`: " + ", ".join(parts))
        if lines:
            md += [
                "In-family over cross-family (ratio of the IQMs of T80 / lower bound, 95 % CI; below 1: training on "
                "the family itself helps):",
                "",
                *[f"- {x}" for x in lines],
                "",
            ]
    held = scores.get("heldout-v1", [])
    if held:
        best = {}
        for r in held:
            if r.family == "rects":
                best[r.agent] = r
        learners = [best[a] for a in plan.gen_learners if a in best]
        planners = [best[a] for a in plan.gen_fixed if a in best and REGISTRY[a].kind == "planner"]
        if learners and planners:
            bl = min(learners, key=lambda r: r.lb.iqm)
            bp = min(planners, key=lambda r: r.lb.iqm)
            ctx.headlines[6] = (
                "generalization",
                f"on held-out `rects` layouts (heldout-v1) the best learner, {bl.agent}, takes {bl.lb.iqm:.2f} "
                f"{bl.lb.ci(2)} x the lower bound (IQM), the best planner, {bp.agent}, {bp.lb.iqm:.2f} "
                f"{bp.lb.ci(2)} x.",
            )
            ctx.findings.append(f"**Generalization (experiment 6):** {ctx.headlines[6][1]}")
    return md


def experiment9(ctx: Context) -> list[str]:
    """Training-set size (levels-v1): train-set and test-set T80 / lower bound against N, and where the gap
    closes."""
    from baselines.experiments.generalize import level_points
    from sweep_env.benchmark import LEVELS

    plan = ctx.plan
    results = bench_results(ctx, "levels").get("levels-v1", {})
    if not results:
        return []
    points = level_points(results)
    if not points:
        return []
    pairs = list(dict.fromkeys((p.agent, p.family) for p in points))
    plt = _pyplot()
    fig, axes = plt.subplots(1, len(pairs), figsize=(3.6 * len(pairs), 3.4), squeeze=False)
    xs = {n: (n if n is not None else 10_000) for n in LEVELS}
    for ax, (a, f) in zip(axes[0], pairs, strict=True):
        mine = [p for p in points if p.agent == a and p.family == f]
        x = [xs[p.n] for p in mine]
        for split, color in (("train", "tab:blue"), ("test", "tab:red")):
            aggs = [getattr(p, split) for p in mine]
            ax.plot(x, [g.iqm for g in aggs], "o-", color=color, label=f"{split} layouts")
            ax.fill_between(x, [g.low for g in aggs], [g.high for g in aggs], color=color, alpha=0.2)
        ax.set_xscale("log")
        ax.set_xticks(list(xs.values()), [str(n) if n is not None else "all" for n in LEVELS])
        ax.set_xlabel("training layouts N")
        ax.set_title(f"{a}, {f}", fontsize=9)
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("T80 / lower bound (IQM, 95 % CI)")
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, ctx.figs / "exp9_levels.png")
    budget = f"{plan.levels_budget or 500_000:,}"
    md = [
        "## Experiment 9: how many training layouts close the generalization gap?",
        "",
        "Procgen's protocol for coverage (`levels-v1`, docs/benchmark.md): each learner trains on the first N "
        f"layouts of a family's train split (N = 1, 10, 100, 1000, all) for {budget} env steps, {plan.levels_seeds} "
        "seed(s), then runs one episode on up to 20 of its N training layouts and on 20 test layouts (cut at "
        "20 000 steps). The rule, for " + verdicts.RULES["gap"],
        "",
        "![levels](figures/exp9_levels.png)",
        "",
        "| agent | family | N | train layouts, IQM [95 % CI] | test layouts, IQM [95 % CI] | test / train [95 % CI] "
        "| seeds |",
        "| --- | --- | ---: | ---: | ---: | ---: | ---: |",
    ]
    for p in points:
        n = "all" if p.n is None else str(p.n)
        md.append(
            f"| {p.agent} | {p.family} | {n} | {p.train.iqm:.2f} {p.train.ci(2)} | {p.test.iqm:.2f} {p.test.ci(2)} "
            f"| {p.gap[0]:.3f} [{p.gap[1]:.3f}, {p.gap[2]:.3f}] | {p.seeds} |"
        )
    md.append("")
    lines = []
    for a, f in pairs:
        mine = {p.n: p.gap for p in points if p.agent == a and p.family == f}
        lines.append(verdicts.gap_closes(f"{a} on {f}", mine).line())
    md += [f"- {x}." for x in lines] + [""]
    ctx.headlines[9] = ("training-set size", " ".join(x + "." for x in lines))
    return md


def beats(x: Sequence[float], y: Sequence[float]) -> tuple[bool, str]:
    """Whether agent X beats Y on per-trial steps: P(X needs fewer steps than Y) with its 95 % CI above 0.5 (the
    rule of experiments 7 and 8), and that probability as text."""
    p, lo, hi = stats.probability_of_improvement(x, y)
    return lo > 0.5, f"P = {p:.2f} [{lo:.2f}, {hi:.2f}]"


def experiment7(ctx: Context) -> list[str]:
    """Experiment 7: adaptive theta (the paper's future work 1) against theta = 100 % and the best fixed theta."""
    plan, (lo, hi) = ctx.plan, ctx.window
    designs = {a: ctx.records([lcrs_spec(plan, 1.0, t, a) for t in range(plan.trials)]) for a in plan.adaptive_agents}
    designs = {a: recs for a, recs in designs.items() if recs}
    if not designs or not ctx.theta_rows or 1.0 not in ctx.by_theta:
        return []
    best = min(ctx.theta_rows, key=lambda r: r[1])
    best_name = "theta = 100 %" if best[0] == 1.0 else f"best fixed theta ({best[0]:.0%})"
    rows = {"theta = 100 %": ctx.by_theta[1.0], best_name: ctx.by_theta[best[0]], **designs}
    cells = {n: Trials.of(recs, lo, hi) for n, recs in rows.items()}
    ref = cells["theta = 100 %"].agg.iqm
    md = [
        "## Experiment 7: adaptive theta (the paper's future work 1)",
        "",
        "The designs of docs/paper-notes.md (adaptive theta), each with the paper's protocol at theta = 100 % "
        f"(its upper value), against experiment 1's fixed theta (the best: the lowest IQM); per trial the mean steps "
        f"over episodes {lo}-{hi - 1} (a cut episode counts with the time limit's steps), IQM over trials.",
        "",
        f"| agent | {STAT_HEAD} | IQM / theta = 100 % |",
        "| --- |" + STAT_ALIGN + " ---: |",
        *[f"| {n} | {c.cells()} | {c.agg.iqm / ref:.3f} |" for n, c in cells.items()],
        "",
    ]
    if 0.5 in ctx.by_theta:
        plt = _pyplot()
        fig, ax = plt.subplots(figsize=(6.5, 4))
        ratios = {
            n: fig5_ratio(recs, ctx.by_theta[0.5], lo, hi)
            for n, recs in {"theta = 100 %": rows["theta = 100 %"], **designs}.items()
        }
        for n, ratio in ratios.items():
            ax.plot([100 * m for m in ratio], [r[0] for r in ratio.values()], marker="o", label=n)
        ax.axhline(1.0, color="k", lw=0.8, ls="--")
        ax.set_xlabel("sweeping rate S_t [%]")
        ax.set_ylabel("steps / steps(theta=50%), IQMs")
        ax.set_title("Fig. 5's ratio per design")
        ax.legend()
        fig.tight_layout()
        save_figure(fig, ctx.figs / "exp7_ratio.png")
        marks = [m for m in FIG5_MARKS if round(100 * m) % 10 == 0]
        md += [
            "![Experiment 7](figures/exp7_ratio.png)",
            "",
            "Fig. 5's ratio per design (the IQM over trials of the steps to reach each S_t, over theta = 50 %'s):",
            "",
            "| agent | " + " | ".join(f"{m:.0%}" for m in marks) + " |",
            "| --- |" + " ---: |" * len(marks),
            *[
                f"| {n} | " + " | ".join(f"{r[m][0]:.3f}" if m in r else "-" for m in marks) + " |"
                for n, r in ratios.items()
            ],
            "",
        ]
    lines, won = [], []
    for a in designs:
        ok, p = beats(cells[a].scores, cells[best_name].scores)
        lines.append(f"{a}: {p}")
        if ok:
            won.append(a)
    verdict = (
        f"{' and '.join(won)} beat{'s' if len(won) == 1 else ''} the best fixed theta ({best[0]:.0%})"
        if won
        else f"no design beats the best fixed theta ({best[0]:.0%})"
    )
    md += [
        f"Verdict: {verdict}. Rule: a design beats it when P(the design needs fewer steps than the best fixed "
        f"theta), over trials, has its 95 % CI above 0.5: {'; '.join(lines)}.",
        "",
    ]
    ctx.findings.append(f"**Adaptive theta (experiment 7):** {verdict} ({'; '.join(lines)}).")
    ctx.headlines[7] = ("adaptive theta", f"{verdict}.")
    return md


def experiment8(ctx: Context) -> list[str]:
    """Experiment 8: the agents under a noisy swept flag, motion noise and sensor noise; lcrs_robust against lcrs."""
    plan, (lo, hi) = ctx.plan, ctx.window
    settings = noise_settings(plan)
    cells: dict[str, dict[str, Trials]] = {}
    for a in plan.noise_agents:
        for name, setting in settings.items():
            c = ctx.trials([noise_spec(plan, a, setting, t) for t in range(plan.noise_trials)])
            if c is not None:
                cells.setdefault(a, {})[name] = c
    if not cells:
        return []
    names = list(settings)
    ctx.verdict["noise"] = cells
    md = [
        "## Experiment 8: noise (the paper's future work 3)",
        "",
        f"Each agent at theta = 100 % under each noise setting, {plan.noise_trials} trials (trial i: layout seed "
        f"i); per trial the mean steps to the goal over episodes {lo}-{hi - 1} (ppo_vector: the training episodes "
        "of that index, from its 16 envs, on the LCRS run's step budget); each cell the IQM over trials [95 % CI] "
        "and the episodes cut of those the window holds. Noise is counter-based (result version 4, "
        "docs/paper-notes.md). The planners take the robot's true pose from info (the env offers no dead-reckoned "
        "one), so motion noise moves them off their lattice but never misleads them about where they are.",
        "",
        "| agent | " + " | ".join(names) + " |",
        "| --- |" + " ---: |" * len(names),
    ]
    for a, by in cells.items():
        row = [f"{by[n].agg.iqm:.0f} {by[n].agg.ci()}, {by[n].cut} cut" if n in by else "-" for n in names]
        md.append(f"| {a} | " + " | ".join(row) + " |")
    md.append("")
    flips = [(p, f"flip {p:.2f}") for p in plan.noise_flips]
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.5, 4))
    for a, by in cells.items():
        pts = [(p, by[n].agg) for p, n in flips if n in by]
        if pts:
            (line,) = ax.plot([100 * p for p, _ in pts], [g.iqm for _, g in pts], marker="o", label=a)
            ax.fill_between(
                [100 * p for p, _ in pts],
                [g.low for _, g in pts],
                [g.high for _, g in pts],
                color=line.get_color(),
                alpha=0.12,
            )
    ax.set_xlabel("swept_flip_prob [%]")
    ax.set_ylabel(f"steps, episodes {lo}-{hi - 1} (IQM)")
    ax.set_yscale("log")
    ax.set_title("Experiment 8: steps against the flag's flip probability (band: 95 % CI)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, ctx.figs / "exp8_flip.png")
    md += ["![Experiment 8](figures/exp8_flip.png)", ""]
    if "lcrs" in cells and "lcrs_robust" in cells:
        helps, lines = [], []
        for p, n in flips:
            a, b = cells["lcrs"].get(n), cells["lcrs_robust"].get(n)
            if p == 0 or a is None or b is None:
                continue
            ok, text = beats(b.scores, a.scores)
            lines.append(f"p = {p:.2f}: {text}")
            if ok:
                helps.append(p)
        verdict = (
            f"lcrs_robust beats lcrs at flip probability {', '.join(f'{p:.2f}' for p in helps)}, and not at the "
            "others measured"
            if helps
            else "lcrs_robust does not beat lcrs at any flip probability measured"
        )
        md += [
            f"Verdict: {verdict}. Rule: P(lcrs_robust needs fewer steps than lcrs), over trials, with its 95 % CI "
            f"above 0.5: {'; '.join(lines)}.",
            "",
        ]
        ctx.findings.append(f"**A noise-robust LCRS (experiment 8):** {verdict}.")
    parts = []
    if "lcrs_robust" in cells and "lcrs" in cells:
        parts.append(verdict)
    for a in ("ba_star", "random_bounce"):
        if a in cells and cells[a].get("flip 0.00") and cells[a].get("motion 1"):
            c0, c1 = cells[a]["flip 0.00"], cells[a]["motion 1"]
            parts.append(
                f"{a} IQM {c1.agg.iqm:.0f} steps at motion noise level 1 ({c1.cut} of {c1.episodes} episodes cut) "
                f"against {c0.agg.iqm:.0f} without noise"
            )
    if parts:
        ctx.headlines[8] = ("noise", "; ".join(parts) + ".")
    return md


def cut_table(ctx: Context) -> list[str]:
    """Episodes cut by the time limit, over every run of the plan (shared runs counted once)."""
    cut: dict[str, list[int]] = {}
    seen: set[str] = set()
    runs = plan_runs(ctx.plan)
    for label, spec in runs["paper"] + runs["deep"] + runs["adaptive"]:
        rec = ctx.load(spec.key)
        if rec is None or spec.key in seen:
            continue
        seen.add(spec.key)
        name = f"lcrs {label.split()[1]}" if label.startswith("exp1") and spec.agent == "lcrs" else spec.agent
        if label.startswith("budget "):
            name = f"{spec.agent} x{spec.budget_factor:g}"
        acc = cut.setdefault(name, [0, 0, 0])
        acc[0] += len(rec.episodes)
        acc[1] += sum(not e["terminated"] for e in rec.episodes)
        acc[2] += 1
    ctx.cut = cut
    return [
        "## Episodes cut by the time limit",
        "",
        f"Each episode is cut at {ctx.plan.env_kwargs.get('max_episode_steps', 'the default')} steps; a cut "
        "episode counts with that many steps in every mean above.",
        "",
        "| runs | count | episodes | cut | share |",
        "| --- | ---: | ---: | ---: | ---: |",
        *[f"| {k} | {r} | {n} | {c} | {c / n:.2%} |" for k, (n, c, r) in cut.items() if n],
        "",
    ]


def discussion(ctx: Context) -> list[str]:
    theta_rows, t4, cut = ctx.theta_rows, ctx.t4, ctx.cut
    if theta_rows and theta_rows[0][0] == 0.0 and "sarsa_m" in t4:
        same = theta_rows[0][1:3] == t4["sarsa_m"][0:2]
        ctx.findings.append(
            f"Consistency check: at theta = 0 alpha is always 1, so LCRS distinguishes the same 27 sensor states "
            f"as sarsa_m; with the same seeds the two give {'identical' if same else 'different'} results "
            f"(IQM {theta_rows[0][1]:.0f} and {t4['sarsa_m'][0]:.0f}, mean {theta_rows[0][2]:.0f} and "
            f"{t4['sarsa_m'][1]:.0f})."
        )
    if len(theta_rows) >= 8:  # where cut episodes pull the mean away from the IQM

        def share(t: float) -> float:
            n, c, _ = cut.get(f"lcrs theta={t:.2f}", [1, 0, 0])
            return c / n

        pulled = sorted(theta_rows, key=lambda r: r[1] - r[2])[:4]
        if any(share(r[0]) > 0 for r in pulled):
            ctx.findings.append(
                "Where the mean lies farthest above the IQM ("
                + ", ".join(
                    f"{r[0]:.0%}: mean {r[2]:.0f}, IQM {r[1]:.0f}, {share(r[0]):.2%} of episodes cut" for r in pulled
                )
                + "), a few trapped trials (docs/lcrs.md) hold the cut episodes; the IQM leaves them out."
            )
    md = []
    if ctx.findings:
        md += [
            "## Discussion: where we agree with the paper and where we do not",
            "",
            *[f"- {f}" for f in ctx.findings],
            "",
        ]
    if ctx.missing:
        md += [
            f"**{len(ctx.missing)} runs of the plan have no result yet**; the figures and tables above use the rest.",
            "",
        ]
    return md


VERDICT_CLAIMS = ("fig4", "fig5", "table4", "sarsa / LCRS", "LCRS / Heuristics")


def verdict_lines(ctx: Context) -> list[str]:
    """The reproduction's verdict, one line per claim with its statistic (the README's and the site's first
    screen), and where the learners and planners stand against the lower bound."""
    out = [f"- {ctx.decided[k].line()}." for k in VERDICT_CLAIMS if k in ctx.decided]
    lower = ctx.verdict.get("lower", {})
    learners = [a for a in lower if a in VARIANTS or a in DEEP]
    planners = [a for a in lower if a in ("ba_star", "spiral_stc")]
    if learners and planners:
        bl, bp = min(learners, key=lower.get), min(planners, key=lower.get)
        out.append(
            f"- Against the zero-overlap lower bound (experiment 3, means over episodes "
            f"{ctx.plan.episodes // 2}-{ctx.plan.episodes - 1}): best learner {bl} at {lower[bl]:.2f} x, best "
            f"planner {bp} at {lower[bp]:.2f} x."
        )
    return out


def build_report(run_dir: Path, dest: Path) -> str:
    """Write dest/REPRODUCTION.md and dest/figures/*.png from run_dir's files; return the markdown."""
    plan = Plan.load(run_dir / "plan.json")
    timing_path = run_dir / "timing.json"
    timing = (
        read_json(timing_path, "timing file", "delete it: the report then shows no wall times")
        if timing_path.exists()
        else []
    )
    figs = dest / "figures"
    figs.mkdir(parents=True, exist_ok=True)
    load = functools.cache(partial(load_result, run_dir / "runs"))  # sections share runs: read each file once
    ctx = Context(plan, run_dir, figs, load, timing=timing)
    sections = (experiment1, experiment2, experiment3, deep_budget, fig6, experiment4, experiment5, experiment6)
    sections += (experiment7, experiment8, experiment9, cut_table, discussion)
    body = [line for section in sections for line in section(ctx)]
    md = header(ctx) + summary(ctx) + method(ctx) + body + appendix(ctx)
    text = "\n".join(md)
    write_text(dest / "REPRODUCTION.md", text)
    write_text(dest / "verdict.md", "\n".join(verdict_lines(ctx)) + "\n")
    if ctx.bench:  # the package's agents on the leaderboard: their result files, then the page from those alone
        from baselines.experiments import leaderboard

        folder = dest / "results" / "leaderboard"
        leaderboard.export(ctx.bench, folder)
        leaderboard.build(folder, dest)
    return text
