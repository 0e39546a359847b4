"""The benchmark as a protocol (sweep_env.benchmark): suites, one evaluate() for any agent, the result file, the
leaderboard, and experiments 6 and 9 built on them."""

from __future__ import annotations

import dataclasses
import json
import random

import gymnasium as gym
import numpy as np
import pytest

import sweep_env
from baselines.experiments import leaderboard, registry, verdicts
from baselines.experiments.cli import main as cli
from baselines.experiments.generalize import (
    SuiteRun,
    family_scores,
    level_points,
    run_suite,
    suite_result,
    suite_runs,
)
from baselines.experiments.protocol import TrialRecord, run_trial
from sweep_env import benchmark, stats
from sweep_env.benchmark import SUITES, Result, action_seed, evaluate, get_suite, load_result
from sweep_env.config import LAYOUT_FAMILIES
from sweep_env.families import REVISIONS

ROW_KEYS = {"family", "layout_seed", "t80", "completed", "lower_bound", "t80_lb", "coverage_1x", "coverage_4x"}
QUICK = {"families": ["rects"], "limit": 1}


class Recorder:
    """A stochastic policy with the runner's whole Policy protocol; it records every call."""

    def __init__(self) -> None:
        self.rng = random.Random(0)
        self.calls: list[str] = []

    def seed_actions(self, seed: int) -> None:
        self.calls.append("seed")
        self.rng = random.Random(seed)

    def begin_episode(self, obs: int) -> None:
        self.calls.append("begin")

    def act(self, obs: int) -> int:
        return self.rng.choice((0, 0, 0, 1, 2))

    def observe(self, reward: float, next_obs: int, terminated: bool, truncated: bool) -> None:
        if terminated or truncated:
            self.calls.append("end")


def test_the_suites_are_frozen_and_versioned():
    assert {"paper-v1", "heldout-v1", "indist-v1", "levels-v1"} <= set(SUITES)
    held, indist = SUITES["heldout-v1"], SUITES["indist-v1"]
    assert [t.family for t in held.tracks] == list(LAYOUT_FAMILIES)
    assert all(t.seeds == sweep_env.TEST_LAYOUT_SEEDS and t.split == "test" for t in held.tracks)
    assert {t.train_family for t in held.tracks} == {"rects"}
    assert all(t.train_family == t.family for t in indist.tracks)
    assert [t.train_seeds for t in SUITES["paper-v1"].tracks] == [(s,) for s in range(10)]
    sizes = {t.train_layouts for t in SUITES["levels-v1"].tracks}
    assert sizes == {1, 10, 100, 1000, None}
    with pytest.raises(dataclasses.FrozenInstanceError):
        held.budget = 5  # type: ignore[misc]
    # A suite pins the layouts it was released with: a family revision without a new suite version fails here.
    for s in SUITES.values():
        assert dict(s.layout_revisions) == {f: REVISIONS[f] for f, _ in s.layout_revisions}
        s.check_layouts()
    with pytest.raises(ValueError, match="suite must be one of paper-v1, heldout-v1"):
        get_suite("heldout-v9")


def test_a_bumped_family_revision_is_refused(monkeypatch):
    monkeypatch.setitem(REVISIONS, "rooms", REVISIONS["rooms"] + 1)
    with pytest.raises(ValueError, match="released with rooms layouts of revision 3; this version draws revision 4"):
        evaluate(lambda obs: 0, "heldout-v1", **QUICK, progress=False)


def test_a_hand_written_policy_and_a_registry_agent_go_through_the_same_call():
    fixed = evaluate(lambda obs: 0, "heldout-v1", **QUICK, progress=False)
    learned = evaluate("lcrs", "heldout-v1", **QUICK, budget=3000, progress=False)
    for res in (fixed, learned):
        (row,) = res.episodes
        assert set(row) >= ROW_KEYS and row["family"] == "rects"
        assert row["layout_seed"] == sweep_env.TEST_LAYOUT_SEEDS[0] and row["split"] == "test"
        assert row["t80_lb"] == pytest.approx(row["steps"] / row["lower_bound"], rel=1e-6)
        assert row["coverage_1x"] <= row["coverage_2x"] <= row["coverage_4x"] <= row["coverage"]
        assert res.limited and res.summary["families"]["rects"]["episodes"] == 1
    # Forward for ever: stuck at the first wall, cut at the track's 20 000 steps, never done.
    assert fixed.episodes[0]["steps"] == 20_000 and fixed.episodes[0]["t80"] is None and fixed.budget is None
    assert learned.agent["name"] == "lcrs" and learned.budget >= 3000
    assert learned.agent["description"] == registry.REGISTRY["lcrs"].description


def test_the_policy_protocol_is_called_at_its_times_and_results_do_not_depend_on_order():
    p = Recorder()
    both = evaluate(p, "heldout-v1", families=["rects", "rooms"], limit=2, progress=False)
    assert p.calls == ["seed", "begin", "end"] * 4  # every episode: its seed, then begin_episode, then the end
    rooms = evaluate(Recorder(), "heldout-v1", families=["rooms"], limit=2, progress=False)
    assert [e for e in both.episodes if e["family"] == "rooms"] == rooms.episodes  # rooms ran second, then alone
    first = evaluate(Recorder(), "heldout-v1", families=["rooms"], limit=1, progress=False)
    assert first.episodes == rooms.episodes[:1]
    seeds = {action_seed(0, "test", f, s, 0) for f in LAYOUT_FAMILIES for s in sweep_env.TEST_LAYOUT_SEEDS}
    assert len(seeds) == len(LAYOUT_FAMILIES) * 100 and max(seeds) < 2**32


def test_a_batched_policy_runs_on_the_vector_env_with_the_same_episodes():
    class Batched:
        def act_batch(self, obs):  # forward unless the front reads close (a deterministic bounce)
            front = np.asarray(obs) // 18
            return np.where(front == 2, 2, 0)

    one = evaluate(Batched(), "heldout-v1", families=["rooms"], limit=3, progress=False)
    many = evaluate(Batched(), "heldout-v1", families=["rooms"], limit=3, num_envs=3, progress=False)
    assert many.num_envs == 3 and one.episodes == many.episodes


def test_bad_input_is_named():
    for kwargs, match in (
        ({"families": ["mazes"]}, "families: 'mazes' is not in suite heldout-v1"),
        ({"families": "rects"}, "families must be a list of names"),
        ({"limit": 0}, "limit must be"),
        ({"num_envs": 0}, "num_envs must be"),
        ({"seed": -1}, "seed must be"),
        ({"budget": 0}, "budget must be"),
        ({"tracks": ["rects/N=1/test"]}, "tracks: 'rects/N=1/test' is not in suite heldout-v1"),
    ):
        with pytest.raises(ValueError, match=match):
            evaluate(lambda obs: 0, "heldout-v1", progress=False, **kwargs)
    for policy, match in (
        ("no_such_module:thing", "cannot import it"),
        ("no_such_agent", "is not 'module:attr', a registry agent or a saved model"),
    ):
        with pytest.raises(ValueError, match=match):
            evaluate(policy, "heldout-v1", **QUICK, progress=False)
    with pytest.raises(TypeError, match="policy must be a callable"):
        evaluate(object(), "heldout-v1", **QUICK, progress=False)


def test_the_train_env_holds_the_train_split_only():
    envs = benchmark.train_env("indist-v1", "rooms", num_envs=2)
    cfg = envs.get_attr("config")[0]
    assert (cfg.layout_family, cfg.layout_split) == ("rooms", "train")
    with pytest.raises(ValueError, match="layout_split='train'"):
        envs.reset(seed=0, options={"layout_seed": sweep_env.TEST_LAYOUT_SEEDS[0]})
    envs.close()
    with pytest.raises(ValueError, match="family 'mazes' has no track in suite heldout-v1"):
        benchmark.train_env("heldout-v1", "mazes")


def test_a_result_file_reads_back_equal_and_foreign_files_are_refused(tmp_path):
    res = evaluate(lambda obs: 0, "heldout-v1", **QUICK, progress=False)
    path = tmp_path / "sub" / "r.json"
    res.save(path)
    assert load_result(path) == res
    data = json.loads(path.read_text())
    assert data["format"] == "sweepfield-result" and data["schema"] == benchmark.SCHEMA
    assert {"suite", "package_version", "result_version", "agent", "budget", "seed", "machine"} <= set(data)
    for change, match in (
        ({"schema": 99}, "has result schema 99; this version reads 1"),
        ({"format": "other"}, "is not a sweepfield result file"),
        ({"extra_field": 1}, "is not a result of schema 1"),
    ):
        path.write_text(json.dumps({**data, **change}))
        with pytest.raises(ValueError, match=match):
            load_result(path)
    path.write_text("{ not json")
    with pytest.raises(ValueError, match="r.json"):
        load_result(path)


def test_the_cli_scores_a_module_policy_and_rejects_bad_input(tmp_path, monkeypatch, capsys):
    module = tmp_path / "my_agent.py"
    module.write_text("def make_policy():\n    return lambda obs: 0 if obs // 18 != 2 else 1\n")
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "results" / "mine.json"
    args = ["evaluate", "--policy", "my_agent:make_policy", "--families", "rects,rooms", "--limit", "1"]
    assert cli([*args, "--out", str(out), "--no-progress"]) == 0
    res = load_result(out)
    assert [e["family"] for e in res.episodes] == ["rects", "rooms"] and res.limited
    assert "wrote" in capsys.readouterr().out
    for bad, match in (
        (["--suite", "nope-v1"], "error: suite must be one of"),
        (["--limit", "0"], "error: limit must be"),
        (["--families", "mazes"], "error: families: 'mazes' is not in suite"),
        (["--policy", "nosuch:x"], "error: policy 'nosuch:x': cannot import it"),
        (["--out", str(tmp_path)], "error: --out must be a .json file path"),
    ):
        argv = ["evaluate", "--policy", "my_agent:make_policy", "--out", str(out), "--no-progress", *bad]
        with pytest.raises(SystemExit, match=match):
            cli(argv)
    with pytest.raises(SystemExit, match="error: results folder .* is not a directory"):
        cli(["leaderboard", str(tmp_path / "none"), "--docs", str(tmp_path / "d")])


# ------------------------------------------------------------------------------------- the leaderboard
def _fake(agent: str, seed: int, scale: float, **changes) -> Result:
    """A whole paper-v1 result with hand-made scores: T80 / lower bound = scale x (1 + layout / 100)."""
    rows = []
    for t in SUITES["paper-v1"].tracks:
        for ep in range(t.episodes):
            lb = 500
            steps = int(lb * scale * (1 + t.seeds[0] / 100 + ep / 1000))
            rows.append(
                {"track": t.name, "family": t.family, "split": t.split, "layout_seed": t.seeds[0], "episode": ep}
                | {"t80": steps, "completed": True, "steps": steps, "lower_bound": lb, "t80_lb": steps / lb}
            )
    fields = dict(suite="paper-v1", agent={"name": agent, "description": f"{agent} desc"}, budget=1000, seed=seed)
    return Result(**{**fields, "episodes": rows, **changes})


def test_the_leaderboard_is_rebuilt_from_result_files_alone(tmp_path):
    folder = tmp_path / "results"
    for seed in (0, 1, 2):
        _fake("slow", seed, 3.0 + seed / 10).save(folder / f"slow-{seed}.json")
    _fake("fast", 0, 2.0).save(folder / "fast.json")
    _fake("cut", 0, 1.0, limited=True).save(folder / "cut.json")
    _fake("old", 0, 1.0, result_version=3).save(folder / "old.json")
    _fake("short", 0, 1.0, episodes=_fake("x", 0, 1).episodes[:5]).save(folder / "short.json")
    _fake("unstated", 0, 1.0, budget=None).save(folder / "unstated.json")
    (folder / "notes.json").write_text("[]")
    text = leaderboard.build(folder, tmp_path / "docs")
    assert (tmp_path / "docs" / "leaderboard.md").read_text() == text
    assert (tmp_path / "docs" / "figures" / "leaderboard_paper-v1.png").stat().st_size > 1000
    rows = [line for line in text.splitlines() if line.startswith("| 1 ") or line.startswith("| 2 ")]
    fast = stats.iqm([e["t80_lb"] for e in _fake("fast", 0, 2.0).episodes])
    slow = stats.iqm([e["t80_lb"] for seed in (0, 1, 2) for e in _fake("slow", seed, 3.0 + seed / 10).episodes])
    assert 2.0 < fast < 2.2 < 3.0 < slow
    assert rows[0].startswith(f"| 1 | fast | {fast:.2f} [") and rows[1].startswith(f"| 2 | slow | {slow:.2f} [")
    assert rows[1].endswith("| 1,000 | 3 |") and len(rows) == 2
    for name, why in (
        ("cut.json", "limited"),
        ("old.json", "result version 3"),
        ("short.json", "5 episodes, the suite has 100"),
        ("notes.json", "not a sweepfield result file"),
        ("unstated.json", "no training budget stated"),
    ):
        assert f"- `{name}`: " in text and why in text.split(f"`{name}`: ")[1].splitlines()[0]
    _fake("fast", 0, 2.5).save(folder / "fast-again.json")
    with pytest.raises(ValueError, match="'fast' has two results with the same seed"):
        leaderboard.build(folder, tmp_path / "docs")


# ------------------------------------------------------------------------------------- experiments 6 and 9
def _rec(agent: str, rows: list[dict]) -> TrialRecord:
    return TrialRecord(agent, 0, None, 0, [], rows, budget_steps=7)


def test_runs_join_into_a_suites_result_and_a_fixed_policy_serves_both_suites():
    (held,) = suite_runs("heldout-v1", limit=1)  # one training set: one run
    assert len(held.tracks) == len(LAYOUT_FAMILIES)
    indist = suite_runs("indist-v1", limit=1)
    assert [r.tracks for r in indist] == [(f,) for f in LAYOUT_FAMILIES]  # five training sets: five runs
    with pytest.raises(ValueError, match="train on different sets: one run each"):
        SuiteRun("indist-v1", ("rects", "rooms"))
    rows = {f: [dict(track=f, family=f, split="test", layout_seed=s, episode=0, steps=10, t80_lb=2.0, completed=True)
                for s in sweep_env.TEST_LAYOUT_SEEDS] for f in LAYOUT_FAMILIES}  # fmt: skip
    every = [r for f in LAYOUT_FAMILIES for r in rows[f]]
    whole = suite_result("indist-v1", "a", "", 0, [_rec("a", rows[f]) for f in LAYOUT_FAMILIES], learns=True)
    assert not whole.limited and len(whole.episodes) == 500 and whole.budget == 7
    part = suite_result("indist-v1", "a", "", 0, [_rec("a", rows["rooms"])], learns=True)
    assert part.limited and len(part.episodes) == 100
    # heldout-v1's rows are indist-v1's cases: a fixed policy's serve, a learner's (trained on rects) do not.
    assert not suite_result("indist-v1", "b", "", 0, [_rec("b", every)], learns=False).limited
    assert suite_result("indist-v1", "b", "", 0, [_rec("b", every)], learns=False).budget == 0


def test_a_suites_result_says_where_its_runs_were_made_not_where_it_was_joined():
    import platform

    rooms = next(r for r in suite_runs("indist-v1", limit=1) if r.tracks == ("rooms",))
    rec = run_suite("random_bounce", 0, rooms.to_dict())
    assert rec.made["platform"] == platform.platform() and rec.made["package_version"] == sweep_env.__version__
    rec.made = {**rec.made, "platform": "elsewhere", "package_version": "0.0.1"}  # a run from another machine
    res = suite_result("indist-v1", "random_bounce", "", 0, [rec], learns=False)
    assert res.machine["platform"] == "elsewhere" and res.package_version == "0.0.1"
    assert "package_version" not in res.machine
    old = TrialRecord(**{k: v for k, v in rec.to_dict().items() if k != "made"})  # a file from before 0.5.1
    res = suite_result("indist-v1", "random_bounce", "", 0, [old], learns=False)
    assert res.machine == {} and res.package_version == ""  # unknown, not the joining machine's


def test_a_fixed_policy_scores_the_same_in_heldout_and_indist():
    a = evaluate("random_bounce", "heldout-v1", families=["rooms"], limit=1, progress=False)
    b = evaluate("random_bounce", "indist-v1", families=["rooms"], limit=1, progress=False)
    assert a.episodes == b.episodes


def test_family_scores_read_each_layout_against_its_lower_bound_and_ba_star():
    def result(agent, steps):
        rows = [dict(track="rooms", family="rooms", split="test", layout_seed=s, episode=0, steps=n,
                     t80_lb=n / 100, completed=True) for s, n in enumerate(steps)]  # fmt: skip
        return Result("heldout-v1", {"name": agent}, None, 0, rows)

    scores = family_scores({"ba_star": [result("ba_star", [100, 200, 400, 800])], "x": [result("x", [300] * 4)]})
    ba, x = scores
    assert ba.vs_ba_star is None and ba.lb.iqm == pytest.approx(3.0)  # IQM of 1, 2, 4, 8: the middle two
    assert x.vs_ba_star.iqm == pytest.approx((1.5 + 0.75) / 2) and x.lb.iqm == pytest.approx(3.0)


def test_experiment_9_points_and_where_the_gap_closes():
    def rows(n, split, level):  # 20 layouts from level to 1.19 x level
        name = f"rooms/N={'all' if n is None else n}/{split}"
        return [dict(track=name, family="rooms", t80_lb=level * (1 + k / 100)) for k in range(20)]

    gaps = {1: 2.0, 10: 1.5, 100: 1.0, 1000: 1.0, None: 1.0}
    res = [Result("levels-v1", {"name": "x"}, 1, s, [r for n, g in gaps.items() for r in
                  rows(n, "train", 2.0) + rows(n, "test", 2.0 * g)]) for s in range(3)]  # fmt: skip
    points = level_points({"x": res})
    assert [p.n for p in points] == [1, 10, 100, 1000, None]
    assert [round(p.gap[0], 1) for p in points] == [2.0, 1.5, 1.0, 1.0, 1.0]
    assert [p.closed for p in points] == [False, False, True, True, True]
    v = verdicts.gap_closes("x on rooms", {p.n: p.gap for p in points})
    assert v.outcome == "the gap closes at N = 100" and "N=all: 1.0" in v.evidence
    open_ = verdicts.gap_closes("y", {1: (1.0, 0.9, 1.1), None: (1.3, 1.2, 1.4)})
    assert open_.outcome == "the gap stays open"


# ------------------------------------------------------------------------------------- an outside agent
class Forward:
    """A throwaway agent: forward unless the front reads close, then rotate right."""

    def __init__(self, seed: int) -> None:
        self.seed = seed

    def begin_episode(self, obs):
        pass

    def act(self, obs):
        return 2 if int(obs) // 18 == 2 else 0

    def observe(self, *args):
        pass


def test_a_registered_throwaway_agent_runs_in_every_protocol(monkeypatch):
    mine = registry.AgentEntry("throwaway", "fixed", Forward, "forward, rotate right when blocked")
    monkeypatch.setitem(registry.REGISTRY, "throwaway", mine)
    rec = run_trial("throwaway", 0, 2, {"max_episode_steps": 2000})
    assert len(rec.episodes) == 2 and rec.layout_seed == 0
    res = evaluate("throwaway", "heldout-v1", **QUICK, progress=False)
    assert res.agent == {"name": "throwaway", "description": mine.description} and res.budget == 0
    assert len(res.episodes) == 1


def test_a_saved_sb3_model_is_scored_by_its_path(tmp_path):
    from stable_baselines3 import PPO

    model = PPO("MlpPolicy", gym.make("SweepField-v0"), n_steps=64, batch_size=32, n_epochs=1, seed=0, device="cpu")
    model.learn(64)
    model.save(tmp_path / "mine.zip")
    res = evaluate(str(tmp_path / "mine.zip"), "heldout-v1", **QUICK, progress=False)
    assert res.agent["name"] == "mine" and res.budget == 64 and len(res.episodes) == 1
    again = evaluate(str(tmp_path / "mine.zip"), "heldout-v1", **QUICK, progress=False)
    assert again.episodes == res.episodes  # its actions reseeded per episode
