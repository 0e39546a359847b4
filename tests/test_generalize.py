"""Experiment 6's protocol: which layouts it trains and evaluates on, what it records, and its table."""

from __future__ import annotations

import pytest

import sweep_env
from baselines.experiments.generalize import Generalization, generalize_table, run_generalize
from baselines.experiments.protocol import TrialRecord
from sweep_env.config import LAYOUT_FAMILIES

TINY = {"field_size": 120, "n_obstacles": 2, "obstacle_size": (15, 25), "max_episode_steps": 3000}


def test_evaluation_layouts_are_the_train_split_and_the_test_seeds_of_every_family():
    gen = Generalization(budget=1000, layouts=3)
    cases = gen.cases()
    train = [c for c in cases if c[0] == "train"]
    test = [c for c in cases if c[0] == "test"]
    assert train == [("train", "rects", s) for s in (0, 1, 2)]
    assert len(test) == 3 * len(LAYOUT_FAMILIES)
    assert {c[2] for c in test} == set(sweep_env.TEST_LAYOUT_SEEDS[:3])
    assert all(s < 2**31 for *_, s in train) and all(s >= 2**31 for *_, s in test)


def test_a_learner_trains_on_its_budget_and_records_each_evaluation_layout():
    settings = Generalization(budget=5000, layouts=1, max_steps=3000).to_dict()
    rec = run_generalize("lcrs", 0, TINY, settings)
    assert rec.budget_steps >= 5000 and rec.budget_steps - rec.episodes[-1]["steps"] < 5000
    assert [(e["split"], e["family"]) for e in rec.eval_episodes] == [("train", "rects")] + [
        ("test", f) for f in LAYOUT_FAMILIES
    ]
    assert all(e["steps"] <= 3000 and e["lower_bound_steps"] > 0 for e in rec.eval_episodes)
    assert run_generalize("lcrs", 0, TINY, settings).eval_episodes == rec.eval_episodes  # same seed, same run


def test_bad_settings_are_clear_errors():
    with pytest.raises(ValueError, match=r"layouts must be an integer \[1, 100\]"):
        Generalization(layouts=101)
    with pytest.raises(ValueError, match="families: 'mazes' is not a layout family"):
        Generalization(families=("mazes",))
    with pytest.raises(ValueError, match="chooses the layouts"):
        run_generalize("lcrs", 0, {**TINY, "layout_seed": 3}, Generalization(budget=10).to_dict())


def test_a_runs_key_names_the_revisions_of_the_families_it_is_evaluated_on():
    from sweep_env.families import REVISIONS

    gen = Generalization(budget=10)
    assert gen.to_dict()["layout_revisions"] == {f: r for f, r in REVISIONS.items() if r > 1}
    assert "layout_revisions" not in Generalization(budget=10, families=("rects",)).to_dict()
    assert Generalization.from_dict(gen.to_dict()) == gen
    old = {**gen.to_dict(), "layout_revisions": {"rooms": 1}}  # planned for layouts this version no longer draws
    with pytest.raises(ValueError, match="planned for other layouts"):
        Generalization.from_dict(old)


def test_table_by_hand():
    def ep(split, family, steps, done, lower=100):
        return {"split": split, "family": family, "steps": steps, "terminated": done, "lower_bound_steps": lower}

    a = TrialRecord("x", 0, None, 0, [], [ep("train", "rects", 1000, True), ep("test", "rooms", 3000, False, 300)])
    b = TrialRecord("x", 1, None, 1, [], [ep("train", "rects", 2000, True), ep("test", "rooms", 1000, True, 100)])
    (row,) = generalize_table([a, b])
    assert (row.agent, row.family, row.t80_train, row.t80_test, row.seeds) == ("x", "rooms", 1500, 2000, 2)
    assert row.ratio == pytest.approx(2000 / 1500) and row.completed == 0.5 and row.t80_lower == 10.0


def test_a_planner_runs_untrained_on_every_case():
    rec = run_generalize("ba_star", 0, TINY, Generalization(budget=1, layouts=1, max_steps=3000).to_dict())
    assert rec.budget_steps == 0 and rec.episodes == []
    assert len(rec.eval_episodes) == 1 + len(LAYOUT_FAMILIES) and all(e["steps"] <= 3000 for e in rec.eval_episodes)
    assert all(e["terminated"] for e in rec.eval_episodes if e["family"] == "rects")
