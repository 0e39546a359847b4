"""Baselines: the paper's rule per state, fixed policies, SB3 on a tiny budget, the compare command."""

from __future__ import annotations

import csv
import json
import tempfile

import gymnasium as gym
import numpy as np
import pytest

from baselines import Heuristic, RandomBounce, RandomPolicy
from baselines.experiments.metrics import summarize
from baselines.experiments.protocol import run_trial
from baselines.experiments.registry import REGISTRY, AgentEntry, entry
from lcrs_agent import Policy, run_episode
from sweep_env import FORWARD, ROTATE_LEFT, decode_obs

TINY = {"field_size": 120, "n_obstacles": 2, "obstacle_size": (15, 25)}
EMPTY = "\n".join(["." * 10] * 10)  # 100 x 100 px


@pytest.mark.parametrize(("reading", "threshold"), [("close", 2), ("far", 1)])
def test_heuristic_rule_per_state(reading, threshold):
    h = Heuristic(reading)
    for s in range(54):
        expected = ROTATE_LEFT if decode_obs(s).front >= threshold else FORWARD
        assert h.act(s) == expected, s
    with pytest.raises(ValueError, match="obstacle_reading must be 'close' or 'far'"):
        Heuristic("near")


def test_every_policy_satisfies_the_runner_protocol():
    for p in (Heuristic(), RandomBounce(seed=0), RandomPolicy(seed=0)):
        assert isinstance(p, Policy)


def test_fixed_policies_complete_episodes_on_a_small_field():
    for policy in (RandomBounce(seed=0), RandomPolicy(seed=0)):
        env = gym.make("SweepField-v0", layout_seed=0, max_episode_steps=20_000, **TINY)
        assert isinstance(policy, Policy)
        for e in range(2):
            res = run_episode(env, policy, seed=e)
            assert res.terminated and res.coverage >= 0.8
    # The deterministic rule loops for ever in a noise-free field; with imperfect motion it completes.
    env = gym.make("SweepField-v0", layout=EMPTY, max_episode_steps=20_000)
    assert not run_episode(env, Heuristic(), seed=0).terminated
    noisy = gym.make("SweepField-v0", layout=EMPTY, motion_noise=(2.0, 10.0), max_episode_steps=20_000)
    res = run_episode(noisy, Heuristic(), seed=0)
    assert res.terminated and res.coverage >= 0.8


def test_random_bounce_is_reproducible_from_its_seed():
    def actions(seed):
        env = gym.make("SweepField-v0", layout_seed=1, max_episode_steps=3000, **TINY)
        pol = RandomBounce(seed=seed)
        obs, _ = env.reset(seed=0)
        out = []
        for _ in range(2000):
            a = pol.act(obs)
            out.append(a)
            obs, _, term, trunc, _ = env.step(a)
            if term or trunc:
                break
        return out

    assert actions(3) == actions(3)
    assert actions(3) != actions(4)
    assert set(actions(3)) == {0, 1, 2}


@pytest.mark.parametrize("algo", ["dqn", "ppo"])
def test_sb3_trains_a_tiny_budget_and_evaluates(algo, tmp_path, monkeypatch):
    pytest.importorskip("stable_baselines3")
    scratch = tmp_path / "tmp"
    scratch.mkdir()
    monkeypatch.setenv("SB3_LOGDIR", str(scratch / "sb3-log"))  # where SB3's default logger would write
    monkeypatch.setattr(tempfile, "tempdir", str(scratch))
    rec = run_trial(algo, 0, 0, {**TINY, "max_episode_steps": 1500}, eval_episodes=1, budget_steps=3000)
    assert 3000 <= rec.budget_steps < 3000 + 1024 and sum(e["steps"] for e in rec.episodes) <= rec.budget_steps
    assert len(rec.episodes) >= 1 and len(rec.eval_episodes) == 1
    assert rec.eval_episodes[0]["steps"] >= 1
    from baselines.sb3 import SB3Agent

    agent = SB3Agent(algo, gym.make("SweepField-v0", layout_seed=0, **TINY), seed=0)
    agent.learn(500)
    agent.save(tmp_path / "model.zip")
    assert (tmp_path / "model.zip").stat().st_size > 1000
    assert [p.name for p in scratch.iterdir() if p.name.startswith(("SB3-", "sb3-log"))] == []  # no log folders


def test_seed_actions_makes_sb3_actions_reproducible():
    """DQN's evaluation is epsilon-greedy (epsilon 0.04): its random actions come from the action space's own RNG,
    which seed_actions reseeds too; PPO samples its policy from torch's."""
    pytest.importorskip("stable_baselines3")
    from baselines.sb3 import SB3Agent

    for algo, extra in (("dqn", {"exploration_final_eps": 0.5}), ("ppo", {})):
        agent = SB3Agent(algo, gym.make("SweepField-v0", layout_seed=0, **TINY), seed=0, **extra)
        agent.learn(300)  # DQN's epsilon is its schedule's end, 0.5 here, only after training
        runs = []
        for _ in range(2):
            agent.seed_actions(7)
            runs.append([agent.act(s % 54) for s in range(400)])
        assert runs[0] == runs[1] and len(set(runs[0])) == 3


def test_protocol_errors():
    with pytest.raises(ValueError, match="unknown agent 'a2c'"):
        entry("a2c")
    with pytest.raises(ValueError, match="layout_seed is set by the protocol"):
        run_trial("random", 0, 1, {"layout_seed": 3})
    with pytest.raises(ValueError, match="needs budget_steps"):
        run_trial("dqn", 0, 1, TINY)
    kinds = {"lcrs", "fixed", "planner", "sb3", "vector"}
    for name, e in REGISTRY.items():  # derived from the registry: an agent a user adds keeps this green
        assert entry(name) is e and e.name == name and e.kind in kinds and e.description
        if e.kind == "vector":  # its settings are PPOVectorConfig's
            from baselines.ppo_vector import PPOVectorConfig

            assert PPOVectorConfig(obs_mode=e.target, **e.config).obs_mode == e.target
    with pytest.raises(ValueError, match="config cannot set obs_mode"):
        AgentEntry("mine", "vector", "features", "a PPO", config={"obs_mode": "egocentric"})


def test_trial_uses_layout_seed_i_and_agent_seed_i():
    a = run_trial("random", 1, 2, {**TINY, "max_episode_steps": 4000})
    b = run_trial("random", 1, 2, {**TINY, "max_episode_steps": 4000})
    assert a.layout_seed == 1 and a.seed == 1 and a.episodes == b.episodes
    c = run_trial("random", 2, 2, {**TINY, "max_episode_steps": 4000})
    assert c.episodes != a.episodes


def test_compare_end_to_end(tmp_path):
    from baselines.compare import main
    from baselines.experiments.compare import load_records

    out = tmp_path / "cmp"
    args = [
        "--agents",
        "lcrs,sarsa,heuristic,random,ppo",
        "--trials",
        "2",
        "--episodes",
        "3",
        "--eval-episodes",
        "1",
        "--env-arg",
        "field_size=120",
        "--env-arg",
        "n_obstacles=2",
        "--env-arg",
        "obstacle_size=(15, 25)",
        "--env-arg",
        "max_episode_steps=2500",
        "--out",
        str(out),
        "--no-progress",
    ]
    assert main(args) == 0
    for name in ("summary.csv", "summary.md", "learning_curves.png", "records.json"):
        assert (out / name).stat().st_size > 100, name
    for agent in ("lcrs", "sarsa", "heuristic", "random", "ppo"):
        assert (out / f"{agent}.mp4").stat().st_size > 1000
        assert (out / f"final_field_{agent}.png").stat().st_size > 500
    records = load_records(out / "records.json")
    assert len(records) == 10
    # PPO trained on the step budget of the LCRS run of the same trial.
    budgets = {(r.agent, r.trial): r.budget_steps for r in records}
    for t in range(2):
        assert budgets[("lcrs", t)] <= budgets[("ppo", t)] < budgets[("lcrs", t)] + 1024  # whole PPO rollouts
    with open(out / "summary.csv", newline="") as f:
        rows = {r["agent"]: r for r in csv.DictReader(f)}
    for agent in ("lcrs", "heuristic", "random"):
        per_trial = [np.mean([e["steps"] for e in r.episodes[-100:]]) for r in records if r.agent == agent]
        assert float(rows[agent]["t80"]) == pytest.approx(np.mean(per_trial), abs=0.5)
        assert float(rows[agent]["std_over_trials"]) == pytest.approx(np.std(per_trial), abs=0.5)
        ref = [np.mean([e["steps"] for e in r.episodes[-100:]]) for r in records if r.agent == "heuristic"]
        assert float(rows[agent]["ratio_to_heuristic"]) == pytest.approx(np.mean(per_trial) / np.mean(ref), abs=0.01)
    assert rows["heuristic"]["ratio_to_heuristic"] == "1.00"
    assert "| lcrs |" in (out / "summary.md").read_text()
    assert json.loads((out / "records.json").read_text())["records"][0]["agent"] == "lcrs"
    assert summarize(records)[0].agent == "lcrs"
