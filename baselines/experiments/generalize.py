"""Experiments 6 and 9 as runs of the benchmark's suites (:mod:`sweep_env.benchmark`): one evaluation loop for
the reproduction, the leaderboard and anyone's agent.

* Experiment 6, the cross-family block: ``heldout-v1`` (train on the train split of rects, one episode on each of
  the 100 test layouts of every family); the in-family block: ``indist-v1`` (train on each family's train split,
  test on the same family's test layouts).
* Experiment 9, training-set size: ``levels-v1`` (train on the first N layouts of a family's train split, one
  episode on 20 test layouts and on up to 20 of the N training layouts).

A run (``RunSpec.suite``, a :class:`SuiteRun`) is one agent with one seed on the tracks of a suite that share a
training set, so a run trains once. Its record's ``eval_episodes`` are :func:`~sweep_env.benchmark.evaluate`'s
rows; :func:`suite_result` joins the runs of one agent and seed into the suite's
:class:`~sweep_env.benchmark.Result`.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from baselines.experiments.protocol import TrialRecord
from sweep_env import stats
from sweep_env.benchmark import Result, Suite, get_suite, summarize
from sweep_env.config import check_int


@dataclass(frozen=True)
class SuiteRun:
    """The settings of one benchmark run (kept in a RunSpec as a dict): which tracks of which suite."""

    suite: str
    tracks: tuple[str, ...]
    """Tracks that share one training set (:attr:`~sweep_env.benchmark.Track.train_key`)."""
    budget: int | None = None
    """Env steps a learner trains for; None: the suite's budget."""
    limit: int | None = None
    """The first ``limit`` layouts of each track (a quick look; such a result is not a leaderboard entry)."""
    num_envs: int = 16
    """Episodes at a time for a batched policy (``act_batch``); others run one at a time."""

    def __post_init__(self) -> None:
        s = get_suite(self.suite)
        chosen = s.select(tracks=list(self.tracks), limit=self.limit)  # names checked here
        if len({t.train_key for t in chosen}) != 1:
            raise ValueError(f"tracks {list(self.tracks)} of {self.suite} train on different sets: one run each")
        if self.budget is not None:
            check_int("budget", self.budget, 1)
        check_int("num_envs", self.num_envs, 1, 4096)

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["tracks"] = list(self.tracks)
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> SuiteRun:
        return cls(**{**d, "tracks": tuple(d["tracks"])})


def suite_runs(
    suite: str | Suite,
    *,
    families: Sequence[str] | None = None,
    tracks: Sequence[str] | None = None,
    budget: int | None = None,
    limit: int | None = None,
) -> list[SuiteRun]:
    """The runs that cover a suite's tracks (those of ``families`` or named in ``tracks``): one per training set."""
    s = get_suite(suite)
    groups: dict[tuple, list[str]] = {}
    for t in s.select(families, None, tracks):
        groups.setdefault(t.train_key, []).append(t.name)
    return [SuiteRun(s.id, tuple(names), budget, limit) for names in groups.values()]


def run_suite(agent: str, seed: int, settings: dict[str, Any]) -> TrialRecord:
    """One benchmark run: ``agent`` (a registry name) with ``seed`` through :func:`sweep_env.benchmark.evaluate`."""
    from sweep_env.benchmark import evaluate

    run = SuiteRun.from_dict(settings)
    t0 = time.perf_counter()
    result = evaluate(
        agent,
        run.suite,
        tracks=list(run.tracks),
        limit=run.limit,
        budget=run.budget,
        num_envs=run.num_envs,
        seed=seed,
        progress=False,
    )
    return TrialRecord(
        agent=agent,
        trial=seed,
        layout_seed=None,
        seed=seed,
        episodes=[],
        eval_episodes=result.episodes,
        budget_steps=result.budget or 0,
        seconds=time.perf_counter() - t0,
        made={**result.machine, "package_version": result.package_version},
    )


def suite_result(
    suite: str | Suite,
    agent: str,
    description: str,
    seed: int,
    records: Sequence[TrialRecord],
    learns: bool,
    num_envs: int = 16,
) -> Result:
    """The suite's result of one agent and seed, joined from the runs that cover it.

    A fixed policy's or planner's rows may come from another suite whose evaluation episodes are the same cases
    (family, split, layout seed, episode): it does not train, so its episodes there are its episodes here
    (indist-v1's from heldout-v1's runs). A learner's rows must come from this suite's own runs.
    """
    s = get_suite(suite)
    found = {(*_case(row), row["track"]): row for r in records for row in r.eval_episodes}
    by_case = {_case(row): row for r in records for row in r.eval_episodes}
    rows, missing = [], 0
    for t in s.tracks:
        for ls in t.seeds:
            for ep in range(t.episodes):
                row = found.get((t.family, t.split, ls, ep, t.name))
                if row is None and not learns:
                    row = by_case.get((t.family, t.split, ls, ep))
                if row is None:
                    missing += 1
                    continue
                rows.append({**row, "track": t.name})
    budgets = [r.budget_steps for r in records if r.budget_steps]
    made = dict(next((r.made for r in records if r.made), {}))  # where the runs were made, if they say
    return Result(
        suite=s.id,
        agent={"name": agent, "description": description},
        budget=(max(budgets) if budgets else None) if learns else 0,
        seed=seed,
        episodes=rows,
        summary={"tracks": summarize(rows, "track"), "families": summarize(rows, "family")} if rows else {},
        limited=missing > 0,
        num_envs=num_envs,
        package_version=made.pop("package_version", ""),
        machine=made,
    )


# ---------------------------------------------------------------------------------------------- analysis
@dataclass
class FamilyScore:
    """One agent in one family of one suite: T80 / lower bound and T80 / BA*'s T80 on the same layouts."""

    agent: str
    suite: str
    family: str
    lb: stats.Aggregate
    """T80 / the layout's zero-overlap lower bound (a cut episode at its cut), over episodes x seeds."""
    vs_ba_star: stats.Aggregate | None
    """T80 / BA*'s T80 on the same layout (None for BA* itself or without its runs)."""
    completed: float
    seeds: int


def family_scores(results: dict[str, list[Result]], reference: str = "ba_star") -> list[FamilyScore]:
    """Per agent (``results``: its results, one per seed) and family: the aggregates of :class:`FamilyScore`.

    The aggregates pool every episode of every seed, and the bootstrap resamples those episodes (layouts and
    seeds), as :func:`sweep_env.benchmark.summarize` does."""
    ref = {_case(e): e["steps"] for res in results.get(reference, []) for e in res.episodes}
    out = []
    for agent, res in results.items():
        if not res:
            continue
        for family in dict.fromkeys(e["family"] for e in res[0].episodes):
            rows = [e for r in res for e in r.episodes if e["family"] == family]
            vs = None
            if agent != reference and rows and all(_case(e) in ref for e in rows):
                vs = stats.aggregate([e["steps"] / ref[_case(e)] for e in rows])
            out.append(
                FamilyScore(
                    agent,
                    res[0].suite,
                    family,
                    stats.aggregate([e["t80_lb"] for e in rows]),
                    vs,
                    float(np.mean([e["completed"] for e in rows])),
                    len(res),
                )
            )
    return out


def family_markdown(rows: Sequence[FamilyScore]) -> list[str]:
    """Experiment 6's table of one suite (the report's, and ``python -m baselines.compare --protocol
    generalize``'s summary)."""
    md = [
        "| agent | family | T80 / lower bound, IQM [95 % CI] | T80 / BA*'s T80, IQM [95 % CI] | completed | seeds |",
        "| --- | --- | ---: | ---: | ---: | ---: |",
    ]
    for r in sorted(rows, key=lambda r: (r.family, r.lb.iqm)):
        vs = f"{r.vs_ba_star.iqm:.2f} {r.vs_ba_star.ci(2)}" if r.vs_ba_star else "-"
        md.append(f"| {r.agent} | {r.family} | {r.lb.iqm:.2f} {r.lb.ci(2)} | {vs} | {r.completed:.0%} | {r.seeds} |")
    return md


def _case(row: dict[str, Any]) -> tuple:
    """An episode's case: the same in every suite that runs it (a planner's heldout-v1 and indist-v1 episodes)."""
    return row["family"], row["split"], row["layout_seed"], row["episode"]


@dataclass
class LevelPoint:
    """Experiment 9: one agent, family and training-set size N."""

    agent: str
    family: str
    n: int | None
    """Training layouts; None: the whole train split."""
    train: stats.Aggregate
    """T80 / lower bound on (up to 20 of) the N training layouts."""
    test: stats.Aggregate
    """T80 / lower bound on 20 test layouts."""
    gap: tuple[float, float, float]
    """IQM(test) / IQM(train) with its 95 % CI."""
    seeds: int

    @property
    def closed(self) -> bool:
        """The gap is closed when the CI of test / train holds 1 or lies below it (verdicts.RULES["gap"])."""
        return self.gap[1] <= 1.0


def level_points(results: dict[str, list[Result]]) -> list[LevelPoint]:
    """Experiment 9's points from levels-v1 results (per agent, one per seed)."""
    from sweep_env.benchmark import LEVELS

    out = []
    for agent, res in results.items():
        for family in dict.fromkeys(e["family"] for r in res for e in r.episodes):
            for n in LEVELS:
                size = "all" if n is None else str(n)
                mats = []
                for split in ("train", "test"):
                    name = f"{family}/N={size}/{split}"
                    rows = [[e["t80_lb"] for e in r.episodes if e["track"] == name] for r in res]
                    if not all(rows):
                        break
                    width = min(len(x) for x in rows)
                    mats.append(np.array([x[:width] for x in rows]))
                if len(mats) < 2:
                    continue
                train, test = mats
                gap = stats.ratio_of_iqms(test.ravel(), train.ravel())
                out.append(LevelPoint(agent, family, n, stats.aggregate(train), stats.aggregate(test), gap, len(res)))
    return out


def gather(
    runs: Sequence[tuple[str, str, int, Any]],
    load: Any,
    suites: Sequence[str],
    on_missing: Any = None,
) -> dict[str, dict[str, list[Result]]]:
    """``suite -> agent -> [Result per seed]`` from benchmark runs ``(suite, agent, seed, RunSpec)`` whose records
    ``load(key)`` gives (None while a run has not finished; ``on_missing(keys)`` hears of those). A fixed policy's
    results in every suite of ``suites`` come from its runs of any of them (:func:`suite_result`)."""
    from baselines.experiments.registry import entry

    by: dict[tuple[str, int], list[tuple[str, Any]]] = {}
    for suite, agent, seed, spec in runs:
        by.setdefault((agent, seed), []).append((suite, spec))
    out: dict[str, dict[str, list[Result]]] = {}
    for (agent, seed), specs in by.items():
        e = entry(agent)
        targets = dict.fromkeys(s for s, _ in specs) if e.learns else suites
        for suite in targets:
            mine = [spec for s, spec in specs if s == suite or not e.learns]
            recs = [load(spec.key) for spec in mine]
            if any(r is None for r in recs):
                if on_missing is not None:
                    on_missing([spec.key for spec, r in zip(mine, recs, strict=True) if r is None])
                continue
            res = suite_result(suite, agent, e.description, seed, recs, e.learns)
            out.setdefault(suite, {}).setdefault(agent, []).append(res)
    return out
