"""Experiment 6: does what an agent learned on the train split of ``rects`` work on layouts it never saw?

One run is one agent with one seed. A learner trains on the train split of ``rects`` (each episode a new
layout, drawn by the env) for a fixed budget of env steps, the same for every learner; a fixed policy or a
planner does not train. The frozen agent then runs one episode on each evaluation layout:

* ``train``: ``layouts`` layouts of the train split of ``rects`` (seeds 0, 1, ...): the training
  distribution (with 2**31 layouts to draw from, a learner has seen few of them, if any);
* ``test``: the first ``layouts`` of :data:`sweep_env.TEST_LAYOUT_SEEDS`, in each family.

Each evaluation episode's record carries its split, family and layout seed. The analysis is
:func:`generalize_table`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np

import sweep_env
from baselines.experiments.protocol import CURVE_EVERY, TrialRecord, _episodes, agent_env, deep_learner
from baselines.experiments.registry import entry
from lcrs_agent.runner import episode_seed, run_episode
from sweep_env.config import LAYOUT_FAMILIES, check_int
from sweep_env.families import REVISIONS

EVAL_SEED_OFFSET = 2_000_000


@dataclass(frozen=True)
class Generalization:
    """The settings of Experiment 6 runs (kept in a RunSpec as a dict)."""

    budget: int = 1_000_000
    """Env steps every learner trains for."""
    layouts: int = 100
    """Evaluation layouts per split and family."""
    families: tuple[str, ...] = LAYOUT_FAMILIES
    max_steps: int = 20_000
    """An evaluation episode is cut here (it then counts as not completed, with these steps)."""

    def __post_init__(self) -> None:
        check_int("budget", self.budget, 1)
        check_int("layouts", self.layouts, 1, len(sweep_env.TEST_LAYOUT_SEEDS))
        check_int("max_steps", self.max_steps, 1)
        for f in self.families:
            if f not in LAYOUT_FAMILIES:
                raise ValueError(f"families: {f!r} is not a layout family; choose from {', '.join(LAYOUT_FAMILIES)}")

    def to_dict(self) -> dict[str, Any]:
        out = {
            "budget": self.budget,
            "layouts": self.layouts,
            "families": list(self.families),
            "max_steps": self.max_steps,
        }
        revised = {f: REVISIONS[f] for f in self.families if REVISIONS[f] > 1}
        if revised:  # in the run's key: a family whose layouts changed is evaluated anew (no field of its own)
            out["layout_revisions"] = revised
        return out

    @classmethod
    def from_dict(cls, settings: dict[str, Any]) -> Generalization:
        """The settings a RunSpec keeps (:meth:`to_dict`); a ValueError if they were made for other layouts."""
        settings = dict(settings)
        revised = settings.pop("layout_revisions", {})
        gen = cls(**{**settings, "families": tuple(settings.get("families", LAYOUT_FAMILIES))})
        if revised != gen.to_dict().get("layout_revisions", {}):
            raise ValueError(
                f"layout_revisions {revised} are not this version's {gen.to_dict().get('layout_revisions', {})}: "
                "the run was planned for other layouts"
            )
        return gen

    def cases(self) -> list[tuple[str, str, int]]:
        """(split, family, layout seed) of every evaluation episode."""
        train = [("train", "rects", s) for s in range(self.layouts)]
        test = [("test", f, s) for f in self.families for s in sweep_env.TEST_LAYOUT_SEEDS[: self.layouts]]
        return train + test


def check_free_layouts(env_kwargs: dict[str, Any]) -> None:
    """The protocol chooses the layouts: keywords that pin one are a ValueError."""
    if "layout_seed" in env_kwargs or "layout_family" in env_kwargs or env_kwargs.get("layout") is not None:
        raise ValueError(
            "the generalization protocol chooses the layouts: pass no layout_seed, layout_family or layout"
        )


def run_generalize(agent: str, seed: int, env_kwargs: dict[str, Any], settings: dict[str, Any]) -> TrialRecord:
    """One run of Experiment 6: train ``agent`` (seed ``seed``) on the train split of rects, then evaluate."""
    gen = Generalization.from_dict(settings)
    spec = entry(agent)
    check_free_layouts(env_kwargs)
    kwargs = {**env_kwargs, **spec.env, "layout_split": "train"}
    t0 = time.perf_counter()
    results: list[Any] = []
    budget = 0
    if spec.kind == "lcrs":
        from lcrs_agent import make_variant, train

        env, policy = make_variant(spec.target, seed=seed, **kwargs)
        spent = [0]

        def until_budget(rec: Any, _agent: Any) -> bool:
            spent[0] += rec.steps
            return spent[0] < gen.budget

        results = train(env, policy, 10**9, seed=seed, callback=until_budget)
        policy.learning = False
        budget = spent[0]
    elif spec.learns_on_budget:
        policy, kwargs = deep_learner(spec, kwargs, seed, {})
        results = policy.learn(gen.budget)
        budget = policy.num_timesteps
    elif spec.kind == "planner":
        from sweep_env.config import config_from, config_keywords

        policy = spec.target.for_config(config_from(config_keywords(kwargs)), seed=seed)
    else:
        policy = spec.target(seed)
    eval_seed = seed + EVAL_SEED_OFFSET
    if hasattr(policy, "seed_actions"):  # the learners: frozen actions from their own, reseeded RNG
        policy.seed_actions(eval_seed)
    evals = []
    base = {k: v for k, v in kwargs.items() if k != "layout_split"}
    base["max_episode_steps"] = gen.max_steps
    for i, (split, family, layout_seed) in enumerate(gen.cases()):
        env = agent_env(spec, {**base, "layout_seed": layout_seed, "layout_family": family})
        res = run_episode(env, policy, seed=episode_seed(eval_seed, i), curve_every=CURVE_EVERY)
        env.close()
        rec = _episodes([res], 1)[0]
        rec.update(split=split, family=family, layout_seed=layout_seed, lower_bound_steps=res.lower_bound_steps)
        evals.append(rec)
    return TrialRecord(
        agent=agent,
        trial=seed,
        layout_seed=None,
        seed=seed,
        episodes=_episodes(results, len(results)),
        eval_episodes=evals,
        budget_steps=budget,
        seconds=time.perf_counter() - t0,
    )


@dataclass
class Transfer:
    """One agent in one family of the test split, against the training distribution (means over seeds)."""

    agent: str
    family: str
    t80_train: float
    t80_test: float
    completed: float
    """Share of the test episodes that reached the goal."""
    t80_lower: float
    """Mean over test episodes of T80 / the layout's zero-overlap lower bound."""
    seeds: int

    @property
    def ratio(self) -> float:
        return self.t80_test / self.t80_train


def generalize_table(records: list[TrialRecord]) -> list[Transfer]:
    """Per agent and family: T80 (cut episodes at their cut) on the train split and on the test split."""
    out = []
    by_agent: dict[str, list[TrialRecord]] = {}
    for r in records:
        by_agent.setdefault(r.agent, []).append(r)
    for agent, recs in by_agent.items():
        train = [e["steps"] for r in recs for e in r.eval_episodes if e["split"] == "train"]
        families = dict.fromkeys(e["family"] for r in recs for e in r.eval_episodes if e["split"] == "test")
        for fam in families:
            test = [e for r in recs for e in r.eval_episodes if e["split"] == "test" and e["family"] == fam]
            out.append(
                Transfer(
                    agent,
                    fam,
                    float(np.mean(train)),
                    float(np.mean([e["steps"] for e in test])),
                    float(np.mean([e["terminated"] for e in test])),
                    float(np.mean([e["steps"] / e["lower_bound_steps"] for e in test if e["lower_bound_steps"]])),
                    len(recs),
                )
            )
    return out


def transfer_markdown(rows: list[Transfer]) -> list[str]:
    """The Experiment 6 table, as the report and ``baselines.compare --protocol generalize`` print it."""
    return [
        "| agent | family | T80, train split | T80, test split | test / train | completed (test) | T80 / lower bound "
        "| seeds |",
        "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: |",
        *[
            f"| {r.agent} | {r.family} | {r.t80_train:.0f} | {r.t80_test:.0f} | {r.ratio:.2f} | {r.completed:.0%} "
            f"| {r.t80_lower:.2f} | {r.seeds} |"
            for r in rows
        ],
    ]
