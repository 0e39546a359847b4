"""The leaderboard: docs/leaderboard.md and its figures, rebuilt from result files alone.

``sweepfield leaderboard RESULTS_DIR --docs docs`` reads every ``sweep_env.benchmark`` result file under
RESULTS_DIR (any depth), groups them by suite and agent name (one file per seed), and writes one table per
suite, rows sorted by the IQM of T80 / lower bound (fewer steps first). A result enters only if it is valid:
the whole suite (not ``limited``), this result version, and a budget stated (env steps trained per training
set; 0 for a policy that does not learn); the page lists the files it turned away and why.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sweep_env import stats
from sweep_env.benchmark import RESULT_VERSION, SUITES, Result, get_suite, load_result
from sweep_env.files import write_text


@dataclass
class Entry:
    """One row: an agent's results on a suite, over its seeds."""

    suite: str
    agent: str
    description: str
    results: list[Result]
    score: stats.Aggregate
    """T80 / lower bound over every episode of every seed (the bootstrap resamples those episodes)."""
    completed: float
    families: dict[str, float]
    """The IQM of T80 / lower bound per family."""

    @property
    def seeds(self) -> list[int]:
        return sorted(r.seed for r in self.results)

    @property
    def budget(self) -> str:
        budgets = sorted({r.budget for r in self.results})
        return ", ".join(f"{b:,}" for b in budgets)


def read_results(folder: str | os.PathLike[str]) -> tuple[list[Result], list[tuple[Path, str]]]:
    """Every result file under ``folder``: the valid ones, and (path, why) for those refused."""
    root = Path(folder)
    if not root.is_dir():
        raise ValueError(f"results folder {os.fspath(folder)!r} is not a directory")
    ok, refused = [], []
    for path in sorted(root.rglob("*.json")):
        try:
            res = load_result(path)
        except ValueError as err:
            refused.append((path, str(err).replace(os.fspath(path), "").strip(" :") or "not a result file"))
            continue
        why = _invalid(res)
        if why:
            refused.append((path, why))
        else:
            ok.append(res)
    return ok, refused


def _invalid(res: Result) -> str | None:
    if res.suite not in SUITES:
        return f"suite {res.suite!r} is not one this version knows"
    if res.limited:
        return "limited (families, tracks or limit cut the suite)"
    if res.result_version != RESULT_VERSION:
        return f"result version {res.result_version}, this version's is {RESULT_VERSION}"
    if not isinstance(res.budget, int) or isinstance(res.budget, bool) or res.budget < 0:
        return "no training budget stated (evaluate(..., budget=env steps trained per training set; 0 if none))"
    cases = sum(len(t.seeds) * t.episodes for t in get_suite(res.suite).tracks)
    if len(res.episodes) != cases:
        return f"{len(res.episodes)} episodes, the suite has {cases}"
    return None


def entries(results: Sequence[Result]) -> dict[str, list[Entry]]:
    """``suite -> rows``, each row one agent over its seeds, sorted by IQM (fewest steps first)."""
    groups: dict[tuple[str, str], list[Result]] = {}
    for r in results:
        groups.setdefault((r.suite, r.agent["name"]), []).append(r)
    out: dict[str, list[Entry]] = {}
    for (suite, agent), res in groups.items():
        seeds = [r.seed for r in res]
        if len(set(seeds)) != len(seeds):
            raise ValueError(f"{suite}: agent {agent!r} has two results with the same seed; keep one per seed")
        res = sorted(res, key=lambda r: r.seed)
        score = stats.aggregate(np.array([e["t80_lb"] for r in res for e in r.episodes]))
        rows = [e for r in res for e in r.episodes]
        fams = {
            f: stats.iqm([e["t80_lb"] for e in rows if e["family"] == f])
            for f in dict.fromkeys(e["family"] for e in rows)
        }
        out.setdefault(suite, []).append(
            Entry(
                suite,
                agent,
                res[0].agent.get("description", ""),
                res,
                score,
                float(np.mean([e["completed"] for e in rows])),
                fams,
            )
        )
    for rows in out.values():
        rows.sort(key=lambda e: e.score.iqm)
    return dict(sorted(out.items(), key=lambda kv: list(SUITES).index(kv[0])))


def build(folder: str | os.PathLike[str], docs: str | os.PathLike[str]) -> str:
    """Write ``docs/leaderboard.md`` and ``docs/figures/leaderboard_<suite>.png`` from the result files under
    ``folder``; return the markdown."""
    docs = Path(docs)
    results, refused = read_results(folder)
    table = entries(results)
    md = [
        "# Leaderboard",
        "",
        f"Rebuilt by `sweepfield leaderboard {os.fspath(folder)} --docs {os.fspath(docs)}` from the result files "
        "there alone. Score: T80 / the layout's zero-overlap lower bound (an episode cut at its track's limit counts "
        "with its steps at the cut): the interquartile mean over every episode of every seed, with its 95 % "
        "bootstrap CI (the episodes, layouts and seeds, resampled), as `sweep_env.benchmark.summarize` gives it "
        "per file. Fewer steps rank first. How to score "
        "your agent and submit it: [the benchmark](benchmark.md).",
        "",
    ]
    if not table:
        md += ["No valid result files yet.", ""]
    for suite, rows in table.items():
        s = get_suite(suite)
        families = list(dict.fromkeys(t.family for t in s.tracks))
        md += [
            f"## {suite}",
            "",
            f"{s.description[0].upper()}{s.description[1:]}; training budget {s.budget:,} env steps unless the row "
            "says otherwise.",
            "",
            f"![{suite}](figures/leaderboard_{suite}.png)",
            "",
            "| rank | agent | T80 / lower bound, IQM [95 % CI] | median | completed | "
            + " | ".join(families)
            + " | budget (env steps) | seeds |",
            "| ---: | --- | ---: | ---: | ---: | " + " | ".join("---:" for _ in families) + " | ---: | ---: |",
        ]
        for i, e in enumerate(rows, 1):
            md.append(
                f"| {i} | {e.agent} | {e.score.iqm:.2f} {e.score.ci(2)} | {e.score.median:.2f} | {e.completed:.0%} | "
                + " | ".join(f"{e.families[f]:.2f}" if f in e.families else "-" for f in families)
                + f" | {e.budget} | {len(e.seeds)} |"
            )
        md += ["", *[f"- **{e.agent}**: {e.description}" for e in rows if e.description], ""]
        _figure(suite, rows, docs / "figures" / f"leaderboard_{suite}.png")
    if refused:
        md += ["## Not entered", ""]
        md += [f"- `{p.relative_to(folder) if p.is_relative_to(folder) else p}`: {why}" for p, why in refused]
        md.append("")
    text = "\n".join(md)
    write_text(docs / "leaderboard.md", text)
    return text


def _figure(suite: str, rows: list[Entry], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from baselines.experiments.plots import save_figure

    fig, ax = plt.subplots(figsize=(6.5, 0.45 * len(rows) + 1.2))
    y = np.arange(len(rows))[::-1]
    iqm = np.array([e.score.iqm for e in rows])
    err = np.array([[e.score.iqm - e.score.low for e in rows], [e.score.high - e.score.iqm for e in rows]])
    ax.errorbar(iqm, y, xerr=err, fmt="o", color="tab:blue", capsize=3)
    ax.set_yticks(y, [e.agent for e in rows])
    ax.set_xlabel("T80 / lower bound (IQM, 95 % CI; lower is better)")
    ax.set_title(suite)
    ax.grid(axis="x", alpha=0.3)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    save_figure(fig, path)


def export(results: dict[str, dict[str, list[Result]]], folder: str | os.PathLike[str]) -> list[Path]:
    """Write each result (``suite -> agent -> [per seed]``) as ``folder/<suite>/<agent>-seed<k>.json``."""
    paths = []
    for suite, agents in results.items():
        for agent, res in agents.items():
            for r in res:
                path = Path(folder) / suite / f"{agent}-seed{r.seed}.json"
                r.save(path)
                paths.append(path)
    return paths
