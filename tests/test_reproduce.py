"""The resumable runner (local processes and Ray) and the reproduction report."""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from baselines.experiments import jobs
from baselines.experiments.compare import compare_specs
from baselines.experiments.jobs import Executor, RunSpec, execute
from baselines.experiments.plan import FIG5_MARKS, QUICK, Plan, fig5_ratio, plan_runs, steps_to_marks
from baselines.experiments.protocol import TrialRecord, window_mean
from baselines.experiments.report import STAT_HEAD, build_report
from baselines.experiments.reproduce import reproduce
from sweep_env.stats import spearman

TINY_ENV = {"field_size": 120, "n_obstacles": 2, "obstacle_size": (15, 25), "max_episode_steps": 3000}
TINY = Plan(
    name="tiny",
    trials=2,
    episodes=4,
    thetas=(0.0, 0.5, 1.0),
    variant_thetas=(0.0, 1.0),
    deep_trials=1,
    deep_steps=1500,
    deep_long_agents=("ppo_vector",),
    deep_long_factors=(20.0,),
    deep_long_trials=1,
    env_kwargs=TINY_ENV,
    readings=("default", "front_field=footprint"),
    sens_trials=1,
    sens_thetas=(0.0, 0.5, 1.0),
    multi_agents=("lcrs", "random_bounce"),
    multi_robots=(1, 2),
    multi_trials=1,
    noise_agents=("lcrs", "lcrs_robust", "random_bounce"),
    noise_trials=1,
    noise_flips=(0.0, 0.2),
    noise_motion=(1.0,),
    noise_sensor=(),
    gen_learners=("lcrs",),
    gen_fixed=("ba_star",),
    gen_seeds=1,
    gen_suites=("heldout-v1",),
    gen_budget=2000,
    gen_limit=1,
    levels_agents=("lcrs",),
    levels_families=("rects",),
    levels_seeds=1,
    levels_budget=2000,
)


def trace(steps_at: list[dict[float, int]], total: list[int]) -> TrialRecord:
    eps = [
        {
            "steps": n,
            "ret": 0.0,
            "terminated": True,
            "coverage": 0.8,
            "coverage_steps": {f"{m:.2f}": s for m, s in marks.items()},
        }
        for marks, n in zip(steps_at, total, strict=True)
    ]
    return TrialRecord("lcrs", 0, 0, 0, eps)


def test_steps_to_each_sweeping_rate_on_a_hand_made_trace():
    rec = trace(
        [{0.05: 10, 0.10: 30, 0.80: 400}, {0.05: 20, 0.10: 50, 0.80: 600}, {0.05: 99, 0.80: 999}], [400, 600, 999]
    )
    got = steps_to_marks(rec, 0, 2)
    assert got[0.05] == 15 and got[0.10] == 40 and got[0.80] == 500
    assert got[0.15] != got[0.15]  # never reached in the window: nan
    assert window_mean(rec, 0, 2) == 500 and window_mean(rec, 1, 3) == 799.5
    high = [trace([{m: 2 * int(100 * m) for m in FIG5_MARKS}], [160])]
    low = [
        trace([{m: int(100 * m) for m in FIG5_MARKS}], [80]),
        trace([{m: 3 * int(100 * m) for m in FIG5_MARKS}], [240]),
    ]
    ratio = fig5_ratio(high, low, 0, 1)  # 2x against the IQM of 1x and 3x (two scores: their mean)
    assert len(ratio) == len(FIG5_MARKS) and all(r[0] == pytest.approx(1.0) for r in ratio.values())


def test_plan_checks_the_deep_budget_fields_and_old_quick_folders_keep_their_plan(tmp_path):
    with pytest.raises(ValueError, match=r"deep_long_factors must be in \(0, 1000\], got 0"):
        Plan(deep_long_factors=(0,))
    with pytest.raises(ValueError, match="deep_long_agents: 'lcrs' is not a deep learner"):
        Plan(deep_long_agents=("lcrs",))
    # A quick folder started before the deep_long fields existed gets the quick plan's (none), not the full one's.
    old = {k: v for k, v in QUICK.to_dict().items() if not k.startswith("deep_long")}
    (tmp_path / "plan.json").write_text(json.dumps(old))
    assert Plan.load(tmp_path / "plan.json") == QUICK and QUICK.deep_long_agents == ()
    # A folder from before the benchmark's suites: experiment 6's old fields are dropped, the new ones default.
    old = {**Plan().to_dict(), "gen_layouts": 20, "gen_max_steps": 20_000}
    (tmp_path / "plan.json").write_text(json.dumps(old))
    assert Plan.load(tmp_path / "plan.json") == Plan()
    # Before gen_slow, a learner other than SB3's had gen_seeds on gen_suites: such a folder keeps that.
    del old["gen_slow"]
    (tmp_path / "plan.json").write_text(json.dumps(old))
    assert Plan.load(tmp_path / "plan.json") == dataclasses.replace(Plan(), gen_slow=())
    with pytest.raises(ValueError, match="gen_suites: suite must be one of"):
        Plan(gen_suites=("heldout-v7",))
    with pytest.raises(ValueError, match="families: 'corridors' is not in suite levels-v1"):
        Plan(levels_families=("corridors",))
    (tmp_path / "plan.json").write_text(json.dumps({**old, "gen_fixed": ["ba_star_full"]}))
    with pytest.raises(ValueError, match="is not a plan this version can run: gen_fixed: unknown agent 'ba_star_full'"):
        Plan.load(tmp_path / "plan.json")


def test_experiment_6_gives_each_kind_its_seeds_and_suites():
    from baselines.experiments.plan import generalize_runs, levels_runs

    plan = Plan(
        gen_learners=("lcrs", "ppo", "ppo_vector_egocentric"),
        gen_fixed=("ba_star", "random_bounce"),
        gen_seeds=3,
        gen_sb3_seeds=2,
    )
    runs: dict[tuple[str, str], list[int]] = {}
    for suite, agent, seed, spec in generalize_runs(plan):
        runs.setdefault((agent, suite), []).append(seed)
        assert spec.trial == seed and spec.suite["suite"] == suite
    assert runs == {
        ("lcrs", "heldout-v1"): [0, 1, 2],
        ("lcrs", "indist-v1"): [0] * 5 + [1] * 5 + [2] * 5,  # one run per family's training set
        ("ppo", "heldout-v1"): [0, 1],  # SB3's: its own seeds, on gen_sb3_suites
        ("ppo_vector_egocentric", "heldout-v1"): [0, 1],  # in gen_slow: SB3's terms
        ("ba_star", "heldout-v1"): [0],  # a planner: one seed; its indist-v1 episodes are these
        ("random_bounce", "heldout-v1"): [0, 1, 2],
    }
    assert len(levels_runs(plan)) == 2 * 3 * 2 * 5  # 2 agents x 3 seeds x 2 families x 5 training-set sizes
    with pytest.raises(ValueError, match="gen_sb3_seeds must be >= 1, got 0"):
        Plan(gen_sb3_seeds=0)
    with pytest.raises(ValueError, match="gen_slow: unknown agent 'ppo_egocentric_vector'"):
        Plan(gen_slow=("ppo_egocentric_vector",))


def test_spearman():
    assert spearman([0, 1, 2, 3], [10, 8, 5, 1]) == pytest.approx(-1.0)
    assert spearman([0, 1, 2, 3], [1, 2, 2, 3]) == pytest.approx(0.9486833)


def test_keys_follow_settings():
    a = RunSpec("lcrs", 0, 200, {"theta": 0.5})
    assert a.key == RunSpec("lcrs", 0, 200, {"theta": 0.5}).key
    assert a.key != RunSpec("lcrs", 0, 200, {"theta": 0.55}).key
    assert a.key != RunSpec("lcrs", 1, 200, {"theta": 0.5}).key
    assert a.key != RunSpec("lcrs", 0, 201, {"theta": 0.5}).key
    # Experiment 2's LCRS run is experiment 1's theta = 100 % run: computed once.
    runs = plan_runs(TINY)["paper"]
    keys = [s.key for _, s in runs]
    assert len(keys) - len(set(keys)) == TINY.trials


def test_an_agent_revision_renews_only_that_agents_keys(monkeypatch):
    from baselines.experiments import registry

    specs = [RunSpec(agent, 0, 200, {"theta": 1.0}) for agent in ("ba_star", "lcrs")]
    before = [s.key for s in specs]
    assert specs[0].canonical()["agent_revision"] == registry.REGISTRY["ba_star"].revision >= 1
    assert "agent_revision" not in specs[1].canonical()  # revision 0 leaves a key as it was
    bumped = dataclasses.replace(registry.REGISTRY["ba_star"], revision=registry.REGISTRY["ba_star"].revision + 1)
    monkeypatch.setitem(registry.REGISTRY, "ba_star", bumped)
    after = [s.key for s in specs]
    assert after[0] != before[0] and after[1] == before[1]


def test_an_agent_entrys_learner_config_reaches_the_learner_and_its_keys():
    from baselines.experiments import registry
    from baselines.experiments.agents import make

    plain = RunSpec("ppo_vector_egocentric_plain", 0, 200, {"theta": 1.0})
    assert plain.canonical()["agent_config"] == {"cnn": "plain"}
    default = RunSpec("ppo_vector_egocentric", 0, 200, {"theta": 1.0}).canonical()
    assert "agent_config" not in default and default["agent_revision"] == 1  # the new default CNN: new keys
    for name, cnn, encoder in (
        ("ppo_vector_egocentric_plain", "plain", "Sequential"),
        ("ppo_vector_egocentric", "scales", "ScaleEncoder"),
    ):
        agent = make(name, 0)
        agent.learn(TINY_ENV, budget=16 * 128)
        assert agent.policy.config.encoder == cnn and agent.policy.config.obs_mode == "egocentric"
        assert type(agent.policy.net.cnn).__name__ == encoder
    with pytest.raises(ValueError, match="config applies to 'vector' agents, not kind 'lcrs'"):
        registry.AgentEntry("mine", "lcrs", "lcrs", "an LCRS with a config", config={"cnn": "scales"})


def test_runner_local_processes_rerun_and_report(tmp_path, monkeypatch):
    out = tmp_path / "rep"
    reproduce(out, TINY, workers=2, ray=None, progress=False)
    specs = {s.key for stage in plan_runs(TINY).values() for _, s in stage}
    assert {p.stem for p in (out / "runs").glob("*.json")} == specs
    for p in (out / "runs").glob("*.json"):
        data = json.loads(p.read_text())
        assert data["key"] == p.stem and len(data["record"]["episodes"] + data["record"]["eval_episodes"]) >= 1

    def no_work(*a, **k):
        raise AssertionError("a finished run was run again")

    monkeypatch.setattr(jobs, "_job", no_work)
    reproduce(out, TINY, workers=1, ray=None, progress=False)
    timing = json.loads((out / "timing.json").read_text())
    # paper: 6 LCRS, 6 more variants (LCRS at 100 % is shared), 2 x (2 heuristics + 2 planners), lcrs_copycombine
    # at 2 thetas x 2 trials; deep: dqn and
    # ppo on 1500 steps, ppo_vector on 20 x that;
    # sensitivity: the default reading's runs are experiments 1-3's, the other reading's 3 + 3 + RandomBounce are new;
    # multi: teams of one are experiments 1-3's runs, teams of two new; generalize: LCRS and BA* on heldout-v1;
    # adaptive: 2 designs x 2 trials; noise: 3 agents x 3 settings x 1 trial, of which lcrs and random_bounce
    # without noise are experiment 1-3's; levels: LCRS on rects at 5 training-set sizes.
    assert [t["new_runs"] for t in timing] == [24, 3, 7, 2, 2, 4, 7, 5] + [0] * 8

    text = build_report(out, tmp_path / "docs")
    for fig in (
        "fig4_theta.png",
        "fig5_ratio.png",
        "fig6_field.png",
        "fig9_steps.png",
        "exp7_ratio.png",
        "exp8_flip.png",
        "exp9_levels.png",
    ):
        assert (tmp_path / "docs" / "figures" / fig).stat().st_size > 1000
    assert "| lcrs |" in text and "| 4490 |" in text and "Spearman" in text
    assert "| ba_star |" in text and "| spiral_stc |" in text and "coverage_steps.png" in text
    assert "| default |" in text and "| front_field=footprint |" in text and "**front_field=footprint**" in text
    assert "| lcrs | 2 |" in text and "| random_bounce | 2 |" in text and "multi_speedup.png" in text
    assert "## Experiment 7: adaptive theta" in text and "| lcrs_theta_local |" in text and "Verdict: " in text
    assert "## Experiment 6: generalization" in text and "| lcrs | floorplans |" in text
    assert "| ba_star | rects | " in text and "## Experiment 9: how many training layouts" in text
    assert "- **Experiment 9** (training-set size): **lcrs on rects** (where does" in text
    # The package's agents' result files (limited by gen_limit: the leaderboard lists them as not entered).
    board = (tmp_path / "docs" / "leaderboard.md").read_text()
    assert "## Not entered" in board and "heldout-v1/lcrs-seed0.json`: limited" in board
    assert "## Experiment 8: noise" in text and "| lcrs_robust |" in text and "flip 0.20" in text
    assert "## Deep RL on more experience than LCRS had" in text and "| ppo_vector | 20 x |" in text
    assert (tmp_path / "docs" / "REPRODUCTION.md").read_text() == text
    assert "have no result yet" not in text
    # The report opens with its verdict and a line per experiment, then the method; the timings come last.
    order = ["## Summary", "### Does the paper's claim hold?", "### The experiments", "## Method", "## Experiment 1"]
    order += ["## Appendix: stage timings"]
    assert [text.index(h) for h in order] == sorted(text.index(h) for h in order)
    assert "- **Fig. 4** (steps fall as theta grows): " in text and "IQM over 2 trials [95 % CI]" in text
    assert f"| theta | {STAT_HEAD} |" in text and "- **Experiment 8** (noise): " in text
    verdict = (tmp_path / "docs" / "verdict.md").read_text()
    assert verdict.splitlines()[0].startswith("- **Fig. 4**") and verdict.strip() in text


def test_deep_stage_takes_the_budget_of_the_lcrs_run(tmp_path):
    plan = Plan(
        name="tiny2",
        trials=1,
        episodes=2,
        thetas=(1.0,),
        deep_trials=1,
        deep_steps=None,
        deep_long_agents=("ppo_vector",),
        deep_long_factors=(2.0,),
        deep_long_trials=1,
        env_kwargs=TINY_ENV,
        readings=(),
    )
    with pytest.raises(ValueError, match="has no result: run it first"):
        reproduce(tmp_path, plan, workers=1, ray=None, progress=False, stages=("deep",))
    reproduce(tmp_path, plan, workers=1, ray=None, progress=False, stages=("paper", "deep"))
    runs = plan_runs(plan)
    lcrs = next(s for _, s in runs["paper"] if s.agent == "lcrs")
    budget = jobs.load_result(tmp_path / "runs", lcrs.key).budget_steps
    assert [s.budget_factor for _, s in runs["deep"]] == [1.0, 1.0, 2.0]  # dqn, ppo; ppo_vector on twice as many
    for _, s in runs["deep"]:
        assert s.budget_from == lcrs.key
        want = round(s.budget_factor * budget)  # to whole rollouts: SB3's 1024 steps, ppo_vector's 16 x 128
        assert want <= jobs.load_result(tmp_path / "runs", s.key).budget_steps < want + 2048


def test_sb3_budget_factor_scales_the_lcrs_budget(tmp_path):
    specs = compare_specs(["lcrs", "ppo"], 1, 2, TINY_ENV, budget_factor=2.5, media=False)
    res = execute(specs, tmp_path, Executor(1))
    lcrs, ppo = (res[s.key] for s in specs)
    assert round(2.5 * lcrs.budget_steps) <= ppo.budget_steps < round(2.5 * lcrs.budget_steps) + 1024
    # The factor is part of the key only when it is not 1, so runs from before it existed keep their keys.
    plain = compare_specs(["lcrs", "ppo"], 1, 2, TINY_ENV, media=False)
    assert "budget_factor" not in plain[1].canonical() and plain[1].key != specs[1].key
    assert plain[0].key == specs[0].key
    with pytest.raises(ValueError, match=r"budget_factor must be in \(0, 1000\], got 0"):
        compare_specs(["lcrs", "ppo"], 1, 2, TINY_ENV, budget_factor=0)
    with pytest.raises(ValueError, match="either sb3_steps or budget_factor"):
        compare_specs(["lcrs", "ppo"], 1, 2, TINY_ENV, sb3_steps=100, budget_factor=2)


def test_runner_on_local_ray(tmp_path):
    ray = pytest.importorskip("ray")
    specs = [RunSpec("random", t, 2, TINY_ENV) for t in range(2)] + [RunSpec("lcrs", 0, 2, TINY_ENV)]
    try:
        res = execute(specs, tmp_path, Executor(2, "local"))
    finally:
        ray.shutdown()
    assert set(res) == {s.key for s in specs}
    assert all((tmp_path / f"{s.key}.json").exists() for s in specs)
    assert res[specs[0].key].episodes == execute(specs[:1], tmp_path / "again")[specs[0].key].episodes


KILL_SCRIPT = """
import sys
from baselines.experiments.jobs import RunSpec, execute
env = {"field_size": 120, "n_obstacles": 2, "obstacle_size": (15, 25), "max_episode_steps": 3000}
specs = [RunSpec("random", t, 40, env) for t in range(200)]
print("start", flush=True)
execute(specs, sys.argv[1])
"""


def children(pid: int) -> list[int]:
    """Live child processes of ``pid`` (Linux /proc)."""
    kids = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid and fields[0] != "Z":
            kids.append(int(stat.parent.name))
    return kids


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs Linux /proc")
def test_workers_exit_when_their_driver_is_killed(tmp_path):
    script = KILL_SCRIPT.replace("execute(specs, sys.argv[1])", "execute(specs, sys.argv[1], Executor(2))")
    script = script.replace("import RunSpec, execute", "import Executor, RunSpec, execute")
    proc = subprocess.Popen([sys.executable, "-c", script, str(tmp_path / "runs")], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "start"
    deadline = time.time() + 600  # a bound on waiting for the event, not a timing
    while time.time() < deadline and len(workers := children(proc.pid)) < 3:  # 2 workers and the resource tracker
        time.sleep(0.1)
    assert len(workers) >= 2
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    deadline = time.time() + 300
    while time.time() < deadline and any(Path(f"/proc/{w}").exists() for w in workers):
        time.sleep(0.2)
    alive = [w for w in workers if Path(f"/proc/{w}").exists() and "Z" not in Path(f"/proc/{w}/stat").read_text()]
    for w in alive:  # do not leave them behind if the test fails
        os.kill(w, signal.SIGKILL)
    assert alive == []


def test_pool_workers_share_the_cores_among_the_parallel_kernels():
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    from sweep_env import kernels

    assert [jobs.kernel_threads(w, cores=8) for w in (1, 2, 3, 8, 16)] == [8, 4, 2, 1, 1]
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(1, mp_context=ctx, initializer=jobs._exit_with, initargs=(os.getpid(), 1)) as pool:
        assert pool.submit(kernels.threads).result() == 1  # numba's default would be one thread per core
    with pytest.raises(ValueError, match=r"n must be an integer \[1, \d+\], got 0"):
        kernels.set_threads(0)


def test_killed_run_leaves_no_partial_file(tmp_path):
    folder = tmp_path / "runs"
    proc = subprocess.Popen([sys.executable, "-c", KILL_SCRIPT, str(folder)], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "start"
    deadline = time.time() + 600  # a bound on waiting for the event, not a timing
    while time.time() < deadline and len(list(folder.glob("*.json"))) < 3:
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    finished = list(folder.glob("*.json"))
    assert 3 <= len(finished) < 200
    for p in finished:  # every result file is whole
        assert json.loads(p.read_text())["record"]["episodes"]
    specs = [RunSpec("random", t, 40, TINY_ENV) for t in range(len(finished) + 2)]
    res = execute(specs, folder)
    assert len(res) == len(specs) and not list(Path(folder).glob(".tmp-*"))


def test_the_default_rules_pair_egocentric_ppos_that_differ_in_one_setting():
    from baselines.experiments.report import candidate_rule

    assert candidate_rule("ppo_vector_egocentric_plain", "ppo_vector_egocentric") == "cnn"  # plain against scales
    assert candidate_rule("ppo_vector_egocentric", "ppo_vector_egocentric_2ep") == "epochs"  # 4 against 2 epochs
    assert candidate_rule("ppo_vector_egocentric", "ppo_vector_egocentric_narrow") == "narrow"  # 16 against 8
    # two settings apart: no one rule judges that pair (the report pairs each candidate with the default instead)
    assert candidate_rule("ppo_vector_egocentric_plain", "ppo_vector_egocentric_2ep") is None
    assert candidate_rule("ppo_vector_egocentric_2ep", "ppo_vector_egocentric_narrow") is None
    assert candidate_rule("ppo_vector_egocentric", "ppo_vector_egocentric") is None  # the same learner
    assert candidate_rule("ppo_vector", "ppo_vector_egocentric") is None  # the features PPO has no CNN


def test_deep_budget_section_scores_trials_and_applies_the_default_rules_once_all_are_in(tmp_path):
    from baselines.experiments.plan import FULL, deep_spec
    from baselines.experiments.report import Context, deep_budget

    def rec(steps: list[int]) -> TrialRecord:
        eps = [{"steps": s, "ret": 0.0, "terminated": True, "coverage": 0.8} for s in steps]
        return TrialRecord("x", 0, 0, 0, eps, budget_steps=sum(steps), seconds=1.0)

    plain, scales, two, narrow = FULL.deep_long_agents
    found = {deep_spec(FULL, plain, t, 10.0).key: rec([1000 + 10 * t] * 120) for t in range(3)}
    found |= {deep_spec(FULL, scales, t, 10.0).key: rec([900 + 10 * t] * 120) for t in range(2)}
    found[deep_spec(FULL, scales, 0, 1.0).key] = rec([])  # a trial that finished no episode has no score

    def report(runs: dict[str, TrialRecord]) -> tuple[str, Context]:
        ctx = Context(FULL, tmp_path, tmp_path, runs.get)
        return "\n".join(deep_budget(ctx)), ctx

    md, ctx = report(found)
    assert f"| {scales} | 1 x | 1 | 0 | 1 s | 0 | - | - | - | - |" in md
    assert f"| {plain} | 10 x | 3 | 363,600 | 3 s | 360 | 1010 | 1010 | 1010 [1000, 1020] | 100% |" in md
    assert "waits for its trials: 2 and 3 of 3 trials scored" in md and not any("CNN" in f for f in ctx.findings)
    found[deep_spec(FULL, scales, 2, 10.0).key] = rec([920] * 120)
    md, ctx = report(found)
    assert f"**{scales} learns at least as well as {plain}**: 0.901 [0.889, 0.914]" in md
    assert any(f.startswith("**Egocentric CNN**") for f in ctx.findings)
    # the 2-epoch candidate is judged against the scale-grouped default (same CNN), not the plain one
    assert f"The rule 'epochs' ({two} against {scales}) waits for its trials: 0 and 3 of 3 trials scored" in md
    found |= {deep_spec(FULL, two, t, 10.0).key: rec([1000 + 10 * t] * 120) for t in range(3)}
    md, ctx = report(found)
    assert f"**{two} does not learn as well as {scales}**: 1.110 [1.095, 1.125]" in md
    assert any(f.startswith("**Egocentric PPO's update epochs**") for f in ctx.findings)
    # the narrower CNN is judged against the default too (one setting apart), not against the 2-epoch candidate
    assert f"The rule 'narrow' ({narrow} against {scales}) waits for its trials: 0 and 3 of 3 trials scored" in md
    found |= {deep_spec(FULL, narrow, t, 10.0).key: rec([895 + 10 * t] * 120) for t in range(3)}
    md, ctx = report(found)
    assert f"**{narrow} learns at least as well as {scales}**: 0.995 [0.980, 1.009]" in md
    assert any(f.startswith("**Egocentric CNN's width**") for f in ctx.findings)
