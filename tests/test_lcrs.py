"""LCRS by hand: Table I, eq. (19), eqs. (11)-(16), L_max, cycles, softmax, checkpoints, learning."""

from __future__ import annotations

import json
import math
import random

import gymnasium as gym
import numpy as np
import pytest

from lcrs_agent import CheckpointError, LCRSAgent, LCRSConfig, evaluate, make_variant, run_episode, train
from lcrs_agent.generation import Experience, estimate_pairs, generate
from lcrs_agent.macro import MacroSet

S_I, S_J, S_K, S_L = 0, 1, 2, 3
GAMMA = 0.9


class ScriptedEnv(gym.Env):
    """Emits a fixed sequence of states and rewards, whatever the actions; terminates at its end."""

    def __init__(self, states: list[int], rewards: list[float], n_states: int = 4, n_actions: int = 1):
        self.observation_space = gym.spaces.Discrete(n_states)
        self.action_space = gym.spaces.Discrete(n_actions)
        self.states, self.rewards = states, rewards
        self.actions: list[int] = []

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return self.states[0], {}

    def step(self, action):
        self.actions.append(int(action))
        self.t += 1
        done = self.t >= len(self.rewards)
        obs = self.states[min(self.t, len(self.states) - 1)]
        return obs, self.rewards[self.t - 1], done, False, {}


def fig2_agent(**cfg) -> LCRSAgent:
    """The four macros of Fig. 2 (the reading of docs/paper-notes.md), one action so selection is deterministic."""
    agent = LCRSAgent(4, 1, LCRSConfig(macros=False, **cfg), seed=0)
    ms = agent.macros
    m_i, m_j, m_k, m_l = (ms.primitive(s, 0) for s in (S_I, S_J, S_K, S_L))
    assert ms.combine_or_add(m_k, m_j, 0.0) == "combined"
    assert ms.combine_or_add(m_i, m_j, 0.0) == "combined"
    assert ms.combine_or_add(m_i, m_k, 0.0) == "combined"
    assert ms.combine_or_add(m_l, m_j, 0.0) == "combined"
    return agent


def test_fig2_lengths_eq7():
    ms = fig2_agent().macros
    m_i, m_j, m_k, m_l = (ms.primitive(s, 0) for s in (S_I, S_J, S_K, S_L))
    assert (m_i.length, m_j.length, m_k.length, m_l.length) == (3, 1, 2, 2)
    assert set(m_i.children) == {S_J, S_K} and m_i.children[S_J] is m_k.children[S_J]  # shared, not copied


def test_table1_experiences():
    agent = fig2_agent()
    rewards = [0.5, -1.0, 0.25, 1.0, -0.5]
    env = ScriptedEnv([S_I, S_K, S_J, S_L, S_J, S_J], rewards)
    res = run_episode(env, agent, seed=0)
    assert res.steps == 5
    ms = agent.macros
    m_i, m_l = ms.primitive(S_I, 0), ms.primitive(S_L, 0)
    e0, e1 = agent.history
    r0 = 0.5 + GAMMA * -1.0 + GAMMA**2 * 0.25
    r1 = 1.0 + GAMMA * -0.5
    assert (e0.macro, e0.k) == (m_i, 3) and e0.ret == pytest.approx(r0)
    assert (e1.macro, e1.k) == (m_l, 2) and e1.ret == pytest.approx(r1) and e1.terminal
    assert agent.u == 2


def test_sarsa_update_eq19_over_whole_application():
    agent = fig2_agent()
    ms = agent.macros
    m_i, m_l = ms.primitive(S_I, 0), ms.primitive(S_L, 0)
    m_i.q, m_l.q = 1.0, 2.0
    rewards = [0.5, -1.0, 0.25, 1.0, -0.5]
    run_episode(ScriptedEnv([S_I, S_K, S_J, S_L, S_J, S_J], rewards), agent)
    r0 = 0.5 + GAMMA * -1.0 + GAMMA**2 * 0.25
    # m_i (T = 3) bootstraps from m' = m_l, selected at t + 3, with Q(m_l) before its own update.
    assert m_i.q == pytest.approx(0.9 * 1.0 + 0.1 * (r0 + GAMMA**3 * 2.0))
    # m_l ends the episode: no bootstrap.
    assert m_l.q == pytest.approx(0.9 * 2.0 + 0.1 * (1.0 + GAMMA * -0.5))


def test_step3_repeat_is_bounded():
    agent = LCRSAgent(2, 1, LCRSConfig(macros=False, max_repeats=3), seed=0)
    env = ScriptedEnv([0] * 11, [0.0] * 10, n_states=2)
    run_episode(env, agent)
    assert [e.k for e in agent.history] == [4, 4, 2]  # 1 + 3 repeats, then a fresh selection


def test_frozen_evaluation_changes_nothing():
    env, agent = make_variant("lcrs", seed=0, field_size=120, n_obstacles=2, obstacle_size=(15, 25), layout_seed=0)
    train(env, agent, 3, seed=0)
    before = json.dumps(agent.state_dict())
    recs = evaluate(env, agent, 2, seed=5)
    assert len(recs) == 2 and all(r.steps > 0 for r in recs)
    assert json.dumps(agent.state_dict()) == before
    assert recs[0].steps == evaluate(env, agent, 1, seed=5)[0].steps  # its own seeded RNG


def make_history(ms: MacroSet, spec: list[tuple[int, int, float]], terminal_at: set[int] = frozenset()):
    return [Experience(ms.primitive(s, 0), k, r, i in terminal_at) for i, (s, k, r) in enumerate(spec)]


def test_q_estimate_eqs_11_to_13_by_hand():
    ms = MacroSet(6, 1, max_length=8)
    a, b, c, d = (ms.primitive(s, 0) for s in range(4))
    c.q, d.q, a.q = 0.3, -0.2, 0.7
    hist = make_history(ms, [(0, 2, 1.0), (1, 1, 0.5), (2, 3, -1.0), (0, 1, 2.0), (1, 2, 1.5), (3, 1, 0.0)])
    est = estimate_pairs(hist, GAMMA)
    ab = est[(a.id, b.id)]
    # Pairs (a, b) at j = 0 and j = 3: Sigma(R_j) = 1.5, Sigma(k_j) = 1.5, Sigma(R_j+1) = 1.0,
    # Sigma(k_j + k_j+1) = 3, Sigma(Q(m_j+2)) = (Q(c) + Q(d)) / 2 = 0.05.
    assert ab.n == 2
    assert ab.q3 == pytest.approx(1.5 + GAMMA**1.5 * 1.0 + GAMMA**3 * 0.05)
    bc = est[(b.id, c.id)]
    assert bc.q3 == pytest.approx(0.5 + GAMMA**1 * -1.0 + GAMMA**4 * a.q)
    # (b, d) at j = 4 has no E_(j+2): excluded (0 <= j < N - 2).
    assert (b.id, d.id) not in est


def test_q_estimate_never_spans_episodes():
    ms = MacroSet(4, 1, max_length=8)
    hist = make_history(ms, [(0, 1, 1.0), (1, 1, 1.0), (2, 1, 1.0), (3, 1, 1.0)], terminal_at={1})
    est = estimate_pairs(hist, GAMMA)
    assert (1, 2) not in est  # E_1 ended an episode
    assert est[(0, 1)].q3 == pytest.approx(1.0 + GAMMA * 1.0)  # Q(m_(j+2)) = 0 after a terminal E_(j+1)


def test_generation_conditions_14_to_16():
    cfg = LCRSConfig(c1=4.0, c2=4.0)
    ms = MacroSet(3, 2, max_length=8)
    m1, m2 = ms.primitive(0, 0), ms.primitive(1, 0)
    hist = [Experience(m1, 1, 3.0), Experience(m2, 1, 3.0), Experience(ms.primitive(2, 0), 1, 0.0)]
    q3 = 3.0 + GAMMA * 3.0  # 5.7
    m1.q, m2.q = 1.8, 1.6  # 5.7 > 1.8 + 4 fails (14)
    assert generate(ms, hist, cfg, random.Random(0)) is None
    m1.q = 1.6  # now 5.7 > 5.6 on both (14) and (15)
    assert generate(ms, hist, cfg, random.Random(0)) == "combined"  # (16): m1 had no child in state 1
    assert m1.children[1] is m2 and m1.length == 2 and len(ms) == 6
    # Another macro of state 1 following m1: m1 already has a child with state 1, so m3 is added.
    m2b = ms.primitive(1, 1)
    m2b.q = 1.0
    hist2 = [Experience(m1, 1, 3.0), Experience(m2b, 1, 3.0), Experience(ms.primitive(2, 0), 1, 0.0)]
    assert generate(ms, hist2, cfg, random.Random(0)) == "added"
    m3 = ms.macros[-1]
    assert (m3.state, m3.action, m3.children, m3.q) == (0, 0, {1: m2b}, pytest.approx(q3))
    assert m3 in ms.candidates(0)
    assert generate(ms, hist2, cfg, random.Random(0)) is None  # the same m3 again is a duplicate


def test_condition_15_alone_blocks_generation():
    cfg = LCRSConfig(c1=4.0, c2=4.0)
    ms = MacroSet(3, 2, max_length=8)
    m1, m2 = ms.primitive(0, 0), ms.primitive(1, 0)
    hist = [Experience(m1, 1, 3.0), Experience(m2, 1, 3.0), Experience(ms.primitive(2, 0), 1, 0.0)]
    m1.q, m2.q = 1.0, 1.8  # Q(m3) = 5.7: (14) 5.7 > 5.0 holds, (15) 5.7 > 5.8 fails
    assert estimate_pairs(hist, GAMMA)[(m1.id, m2.id)].q3 == pytest.approx(5.7)
    assert generate(ms, hist, cfg, random.Random(0)) is None
    assert m1.children == {} and len(ms) == 6 and m1.length == 1
    m2.q = 1.6  # now both hold
    assert generate(ms, hist, cfg, random.Random(0)) == "combined"


def test_pairs_with_the_same_state_are_skipped():
    cfg = LCRSConfig(c1=0.1, c2=0.1)
    ms = MacroSet(2, 2, max_length=8)
    m1, m2 = ms.primitive(0, 0), ms.primitive(0, 1)  # s1 = s2 = 0
    hist = [Experience(m1, 1, 3.0), Experience(m2, 1, 3.0), Experience(ms.primitive(1, 0), 1, 0.0)]
    assert estimate_pairs(hist, GAMMA)[(m1.id, m2.id)].q3 > 1.0  # (14) and (15) would hold
    assert generate(ms, hist, cfg, random.Random(0)) is None
    assert m1.children == {} and len(ms) == 4


def test_already_a_child_adds_m3_as_the_paper_says():
    """(16) fails when m2 is already m1's child at s2: m3 = ((s1, a1), {m2}) joins M(s1)."""
    ms = MacroSet(3, 2, max_length=8)
    m1, m2, mx = ms.primitive(0, 0), ms.primitive(1, 0), ms.primitive(2, 0)
    assert ms.combine_or_add(m1, m2, 0.0) == "combined"
    assert ms.combine_or_add(m1, m2, 0.0) == "rejected: duplicate"  # m1 = ((0, 0), {m2}) exactly
    assert ms.combine_or_add(m1, mx, 0.0) == "combined"  # now m1 = ((0, 0), {m2, mx})
    assert ms.combine_or_add(m1, m2, 2.5) == "added"
    m3 = ms.macros[-1]
    assert (m3.state, m3.action, m3.children, m3.q) == (0, 0, {1: m2}, 2.5) and m3 in ms.candidates(0)
    assert ms.combine_or_add(m1, m2, 2.5) == "rejected: duplicate"  # m3 itself now


def test_truncation_bootstraps_from_the_macro_drawn_in_the_last_state():
    agent = LCRSAgent(2, 1, LCRSConfig(macros=False, max_repeats=0), seed=0)
    m0, m1 = agent.macros.primitive(0, 0), agent.macros.primitive(1, 0)
    m1.q = 2.0

    class Truncating(ScriptedEnv):
        def step(self, action):
            obs, r, _, _, info = super().step(action)
            return obs, r, False, self.t >= 1, info

    run_episode(Truncating([0, 1], [0.5]), agent)
    # The step from state 0 ends in state 1 at the time limit: target 0.5 + gamma * Q(m1), not 0.5.
    assert m0.q == pytest.approx(0.1 * (0.5 + GAMMA * 2.0))
    assert m1.q == 2.0  # drawn for the bootstrap, not applied
    terminal = LCRSAgent(2, 1, LCRSConfig(macros=False, max_repeats=0), seed=0)
    terminal.macros.primitive(1, 0).q = 2.0
    run_episode(ScriptedEnv([0, 1], [0.5]), terminal)
    assert terminal.macros.primitive(0, 0).q == pytest.approx(0.1 * 0.5)  # terminal: no bootstrap


def test_generation_runs_every_n_macro_time_steps_and_never_between(monkeypatch):
    import lcrs_agent.agent as agent_mod

    calls: list[int] = []

    def spy(macros, history, cfg, rng):
        calls.append(agent.u)
        return None

    monkeypatch.setattr(agent_mod, "generate", spy)
    env, agent = make_variant("lcrs", seed=0, agent_config={"history_size": 7}, **SMALL)
    train(env, agent, 3, seed=0)
    assert agent.u > 30
    assert calls == list(range(7, agent.u + 1, 7))


@pytest.mark.parametrize("variant", ["sarsa", "sarsa_s"])
def test_variants_without_macros_are_per_step_sarsa(variant):
    env, agent = make_variant(variant, seed=0, field_size=120, n_obstacles=2, obstacle_size=(15, 25), layout_seed=0)
    assert agent.config.max_repeats == 0
    records = train(env, agent, 200, seed=0)
    assert agent.max_macro_length == 1 and agent.n_macros == agent.n_states * 3
    assert all(r.applications == r.steps for r in records)  # one eq. (19) update per step
    # The Step 3 ablation: repeating a rule while the state stays the same makes fewer, longer applications.
    env, agent = make_variant(variant, seed=0, agent_config={"max_repeats": 2}, **{**SMALL, "layout_seed": 0})
    records = train(env, agent, 5, seed=0)
    assert agent.config.max_repeats == 2 and all(r.applications < r.steps for r in records)


def test_lmax_and_cycles_are_rejected():
    ms = MacroSet(5, 1, max_length=3)
    a, b, c, d = (ms.primitive(s, 0) for s in range(4))
    assert ms.combine_or_add(c, d, 0.0) == "combined"  # |c| = 2
    assert ms.combine_or_add(b, c, 0.0) == "combined"  # |b| = 3
    assert ms.combine_or_add(a, b, 0.0) == "rejected: longer than L_max"  # |a| would be 4
    assert a.children == {}
    assert ms.combine_or_add(d, b, 0.0) == "rejected: cycle"  # b reaches d
    e = ms.primitive(4, 0)
    assert ms.combine_or_add(d, e, 0.0) == "rejected: an ancestor longer than L_max"  # |b| would be 4
    assert (b.length, c.length, d.length) == (3, 2, 1)


def test_max_macros_per_state_caps_additions_not_combinations():
    ms = MacroSet(3, 3, max_length=8, max_per_state=4)
    m1 = ms.primitive(0, 0)
    assert ms.combine_or_add(m1, ms.primitive(1, 0), 0.0) == "combined"
    assert ms.combine_or_add(m1, ms.primitive(1, 1), 5.0) == "added"  # |M(0)| = 4 now
    assert ms.combine_or_add(m1, ms.primitive(1, 2), 5.0) == "rejected: M(s1) is full"
    assert ms.combine_or_add(ms.primitive(0, 1), ms.primitive(2, 0), 0.0) == "combined"
    assert len(ms.candidates(0)) == 4
    with pytest.raises(ValueError, match="max_macros_per_state"):
        LCRSConfig(max_macros_per_state=0)


def test_softmax_probabilities_eq8_and_stability():
    agent = LCRSAgent(1, 3, LCRSConfig(tau=0.5), seed=0)
    for m, q in zip(agent.macros.candidates(0), (0.0, 1.0, 2.0), strict=True):
        m.q = q
    p = [x for _, x in agent.probabilities(0)]
    z = 1 + math.exp(2) + math.exp(4)
    assert p == pytest.approx([1 / z, math.exp(2) / z, math.exp(4) / z])
    counts = np.bincount([agent.select(0).action for _ in range(20000)], minlength=3) / 20000
    assert counts == pytest.approx(p, abs=0.01)
    for m, q in zip(agent.macros.candidates(0), (1e6, 1e6 - 1, -1e6), strict=True):
        m.q = q
    p = [x for _, x in agent.probabilities(0)]
    assert p[0] == pytest.approx(1 / (1 + math.exp(-2))) and p[2] == 0.0
    assert agent.select(0).action in (0, 1)


SMALL = {"field_size": 160, "n_obstacles": 3, "obstacle_size": (15, 30), "layout_seed": 1}


def test_same_seed_same_run_and_exact_resume(tmp_path):
    env, a = make_variant("lcrs", seed=3, **SMALL)
    ra = train(env, a, 16, seed=3)
    env2, b = make_variant("lcrs", seed=3, **SMALL)
    rb = train(env2, b, 8, seed=3)
    b.save(tmp_path / "agent.json")
    c = LCRSAgent.load(tmp_path / "agent.json")
    env3, _ = make_variant("lcrs", seed=0, **SMALL)
    rc = train(env3, c, 8, seed=3)
    assert [r.steps for r in ra] == [r.steps for r in rb + rc]
    assert [r.ret for r in ra] == [r.ret for r in rb + rc]
    assert json.dumps(a.state_dict()) == json.dumps(c.state_dict())
    assert a.max_macro_length > 1 and sum(a.generated.values()) > 0  # generated, and survived the round trip


def test_checkpoint_preserves_shared_children(tmp_path):
    agent = fig2_agent()
    agent.save(tmp_path / "a.json")
    ms = LCRSAgent.load(tmp_path / "a.json").macros
    m_i, m_k = ms.primitive(S_I, 0), ms.primitive(S_K, 0)
    assert m_i.children[S_J] is m_k.children[S_J] and m_i.length == 3


def test_bad_checkpoints_are_rejected(tmp_path):
    agent = fig2_agent()
    good = agent.state_dict()
    p = tmp_path / "x.json"
    p.write_text(json.dumps(good)[:-20])
    with pytest.raises(CheckpointError, match="corrupt JSON"):
        LCRSAgent.load(p)
    cases = [
        ({**good, "version": 99}, "unsupported checkpoint version 99"),
        ({**good, "format": "pickle"}, "not an LCRS checkpoint"),
        ({**good, "macros": good["macros"][:2]}, "shorter than the Step 0"),
        ({**good, "config": {**good["config"], "alpha": 7}}, "alpha must be"),
    ]
    cyc = json.loads(json.dumps(good))
    cyc["macros"][S_J][4] = [S_I]  # m_j -> m_i, while m_i -> m_j: a cycle
    cases.append((cyc, "cycle"))
    bad_child = json.loads(json.dumps(good))
    bad_child["macros"][0][4] = [999]
    cases.append((bad_child, "bad children"))
    for data, match in cases:
        p.write_text(json.dumps(data))
        with pytest.raises(CheckpointError, match=match):
            LCRSAgent.load(p)
    assert issubclass(CheckpointError, ValueError)


def test_save_is_atomic(tmp_path, monkeypatch):
    agent = fig2_agent()
    path = tmp_path / "agent.json"
    agent.save(path)
    before = path.read_text()
    import sweep_env.files as files

    def boom(*a, **k):
        raise OSError("disk full")

    monkeypatch.setattr(files.os, "fsync", boom)
    agent.macros.macros[0].q = 123.0
    with pytest.raises(OSError, match="disk full"):
        agent.save(path)
    assert path.read_text() == before
    assert [f.name for f in tmp_path.iterdir()] == ["agent.json"]  # no temp file left behind


def test_config_validation():
    for kw, match in [
        ({"alpha": 1.5}, "alpha must be a finite number in \\[0.0, 1.0\\]"),
        ({"gamma": -0.1}, "gamma"),
        ({"tau": 0}, "tau must be a finite number in \\(0.0"),
        ({"history_size": 2}, "history_size must be an integer \\[3"),
        ({"max_length": 0}, "max_length"),
        ({"c1": 0}, "c1"),
        ({"beta2": -1}, "beta2"),
        ({"macros": 1}, "macros must be True or False"),
        ({"max_repeats": -1}, "max_repeats"),
    ]:
        with pytest.raises(ValueError, match=match):
            LCRSConfig(**kw)
    with pytest.raises(ValueError, match="variant must be one of"):
        make_variant("dqn")
    with pytest.raises(ValueError, match="Discrete observation_space"):
        LCRSAgent.for_env(gym.make("CartPole-v1"))


def test_variants_are_wired_to_their_envs():
    for name, n_states, macros in [
        ("lcrs", 54, True),
        ("sarsa_s", 54, False),
        ("sarsa_m", 27, True),
        ("sarsa", 27, False),
    ]:
        env, agent = make_variant(name, **SMALL)
        assert env.observation_space.n == agent.n_states == n_states
        assert agent.config.macros is macros and agent.n_macros == n_states * 3
    with pytest.raises(ValueError, match="macros=True contradicts variant 'sarsa', which has macros=False"):
        make_variant("sarsa", agent_config={"macros": True})


def test_a_variant_takes_a_config_object_whose_default_fields_take_the_variants_values():
    _, agent = make_variant("sarsa_s", agent_config=LCRSConfig(tau=0.3), **SMALL)
    assert (agent.config.tau, agent.config.macros, agent.config.max_repeats) == (0.3, False, 0)
    _, agent = make_variant("lcrs", agent_config=LCRSConfig(tau=0.3, max_repeats=5), **SMALL)
    assert (agent.config.tau, agent.config.macros, agent.config.max_repeats) == (0.3, True, 5)
    with pytest.raises(ValueError, match="macros=False contradicts variant 'lcrs'"):
        make_variant("lcrs", agent_config=LCRSConfig(macros=False), **SMALL)


def test_inspection_text():
    ms = fig2_agent().macros
    tree = ms.tree(ms.primitive(S_I, 0))
    assert tree.splitlines()[0].startswith("m0 [0] -> 0  Q=+0.000 |m|=3")
    assert "├── m1 [1] -> 0" in tree and "└── m2 [2] -> 0" in tree and "    └── m1 [1] -> 0" in tree
    lines = ms.describe(S_I)
    assert lines[0] == "M(0):" and "|m|=3 children: m1, m2" in lines[1]


def test_learning_happens_on_a_small_fixed_field():
    env, agent = make_variant("lcrs", seed=0, field_size=200, n_obstacles=4, obstacle_size=(20, 40), layout_seed=0)
    steps = [r.steps for r in train(env, agent, 60, seed=0)]
    first, last = np.mean(steps[:10]), np.mean(steps[-10:])
    assert last < 0.8 * first, (first, last)


def test_lcrs_learns_frozen_lake_with_a_temperature_that_fits_its_rewards():
    """examples/other_envs.py: the paper's tau = 0.5 assumes returns of several units; FrozenLake's are below 1."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).parent.parent / "examples" / "other_envs.py"
    spec = importlib.util.spec_from_file_location("other_envs", path)
    example = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(example)
    assert example.learn_frozen_lake(0.1, 1000, seed=0) == (1.0, 1.0)
    assert example.learn_frozen_lake(0.1, 1000, seed=1)[1] >= 0.9
    assert example.learn_frozen_lake(0.5, 1000, seed=0)[1] < 0.5  # what docs/lcrs.md warns of


def test_copy_primitives_adds_the_combination_and_leaves_the_step0_rule_childless():
    ms = MacroSet(3, 2, max_length=8, copy_primitives=True)
    m1, m2, mx = ms.primitive(0, 0), ms.primitive(1, 0), ms.primitive(2, 0)
    assert ms.combine_or_add(m1, m2, 1.5) == "added"  # the paper would combine in place here
    m3 = ms.macros[-1]
    assert m1.children == {} and (m3.state, m3.action, m3.children, m3.q, m3.length) == (0, 0, {1: m2}, 1.5, 2)
    assert ms.combine_or_add(m1, m2, 1.5) == "rejected: duplicate"
    assert ms.combine_or_add(m3, mx, 0.0) == "combined"  # a generated macro is combined in place, as the paper
    assert m3.children == {1: m2, 2: mx}
    _, agent = make_variant("lcrs_copycombine", seed=0, layout_seed=0)
    assert agent.config.copy_primitives and agent.macros.copy_primitives
    with pytest.raises(ValueError, match="copy_primitives=False contradicts variant 'lcrs_copycombine'"):
        make_variant("lcrs_copycombine", agent_config={"copy_primitives": False}, layout_seed=0)


def _corner_stay(variant: str) -> tuple[int, list[tuple[int, int]], LCRSAgent]:
    """Trial 4 of experiment 1 at theta = 100 % (layout 4, seed 4) trained for 61 episodes, then episode 61:
    the longest run of steps on one cell, the (state, action) pairs of that run, and the agent."""
    from sweep_env.runner import episode_seed

    env, agent = make_variant(variant, seed=4, layout_seed=4, theta=1.0, max_episode_steps=30_000)
    train(env, agent, 61, seed=4)
    log: list[tuple[int, int, int]] = []

    class Tap(gym.Wrapper):
        def reset(self, **kw):
            out = super().reset(**kw)
            self.last = out[0]
            return out

        def step(self, a):
            cell = self.unwrapped.field.cell[0]
            out = super().step(a)
            log.append((self.last, int(a), cell))
            self.last = out[0]
            return out

    run_episode(Tap(env), agent, seed=episode_seed(4, 61))
    cells = np.array([c for *_, c in log])
    ends = np.concatenate([[0], np.flatnonzero(np.diff(cells)) + 1, [len(cells)]])
    k = int(np.argmax(np.diff(ends)))
    return int(ends[k + 1] - ends[k]), [(s, a) for s, a, _ in log[ends[k] : ends[k + 1]]], agent


def test_the_trap_of_trial_4_and_the_copycombine_variant_that_has_none():
    """The absorbing loop of docs/lcrs.md: from episode 61 of trial 4 the robot stands in a corner; every macro of
    its states 53, 41, 49 is worth -1/(1 - gamma); the rotation rules into the exit state 17 descend to rotations
    there, so forward is never chosen in 17. lcrs_copycombine, trained the same way, does not get stuck."""
    stay, steps, agent = _corner_stay("lcrs")
    assert stay >= 2000
    assert {s for s, _ in steps} == {53, 41, 17, 49}
    assert not [a for s, a in steps if s == 17 and a == 0]  # never forward in the exit state
    for s in (53, 41, 49):
        assert all(m.q == pytest.approx(-1 / (1 - GAMMA), abs=1e-3) for m in agent.macros.candidates(s))
    ms = agent.macros
    for s, turn in ((41, 1), (49, 2)):  # the only ways into 17: rotation rules with a rotation child there
        child = ms.primitive(s, turn).children[17]
        assert child.action == turn and child in ms.candidates(17)
    stay, _, _ = _corner_stay("lcrs_copycombine")
    assert stay < 200
