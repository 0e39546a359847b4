"""Adaptive theta (the paper's future work 1): the rules with hand-computed values, and the envs agree."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import data_equivalence

import sweep_env
from sweep_env.dynamics import SWEPT, UNSWEPT, local_swept_share, theta_at


def test_theta_rules_by_hand():
    cfg = sweep_env.SweepConfig(theta=0.9, theta_mode="local", theta_low=0.3)
    assert theta_at(cfg, 0.7, 0.0) == pytest.approx(0.3)
    assert theta_at(cfg, 0.7, 0.5) == pytest.approx(0.3 + 0.6 * 0.5)  # 0.6
    assert theta_at(cfg, 0.7, 1.0) == pytest.approx(0.9)
    cfg = sweep_env.SweepConfig(theta_mode="schedule", theta_schedule=[(0, 1.0), (0.4, 0.6), (0.7, 0.2)])
    assert [theta_at(cfg, s, 0.0) for s in (0.0, 0.39, 0.4, 0.69, 0.7, 0.95)] == [1.0, 1.0, 0.6, 0.6, 0.2, 0.2]
    assert theta_at(sweep_env.SweepConfig(theta=0.35), 0.9, 0.9) == 0.35  # fixed: eq. (2) as written


def test_the_local_share_counts_working_cells_in_the_window():
    state = np.zeros((7, 7), dtype=np.int8)
    state[1:6, 1:6] = UNSWEPT  # 25 working cells
    state[2, 1:6] = SWEPT  # 5 swept
    state[5, 5] = SWEPT  # outside the window below
    assert local_swept_share(state.ravel(), (7, 7), 3 * 7 + 3, 1) == pytest.approx(3 / 9)  # rows 2-4, cols 2-4
    assert local_swept_share(state.ravel(), (7, 7), 3 * 7 + 3, 3) == pytest.approx(6 / 25)
    assert local_swept_share(np.zeros(49, np.int8), (7, 7), 24, 2) == 1.0  # no working cell: counts as swept


@pytest.mark.parametrize(
    "kwargs",
    [
        {"theta_mode": "local", "theta_low": 0.2},
        {"theta_mode": "schedule", "theta_schedule": ((0.0, 1.0), (0.3, 0.4))},
        {"theta_mode": "local", "theta_radius": 15, "obs_mode": "features"},
    ],
)
def test_adaptive_theta_changes_alpha_and_the_vector_env_agrees(kwargs):
    tiny = {"field_size": 120, "n_obstacles": 2, "obstacle_size": (15, 25), "max_episode_steps": 200}
    sync = gym.make_vec("SweepField-v0", num_envs=3, vectorization_mode="sync", **tiny, **kwargs)
    native = gym.make_vec("SweepField-v0", num_envs=3, **tiny, **kwargs)
    fixed = gym.make_vec("SweepField-v0", num_envs=3, **tiny, obs_mode=kwargs.get("obs_mode", "discrete"))
    assert data_equivalence(sync.reset(seed=0), native.reset(seed=0), exact=True)
    fixed.reset(seed=0)
    rng = np.random.default_rng(0)
    differ = 0
    for _ in range(300):
        a = rng.choice(3, size=3, p=[0.6, 0.2, 0.2])
        out, out2, base = sync.step(a), native.step(a), fixed.step(a)
        assert data_equivalence(out, out2, exact=True)
        differ += not data_equivalence(out[0], base[0])
    assert differ > 0  # the threshold moved alpha somewhere


def test_theta_keywords_are_checked():
    for bad, msg in [
        ({"theta_mode": "auto"}, "theta_mode must be one of"),
        ({"theta_low": 1.5}, "theta_low"),
        ({"theta_radius": 0.5}, "theta_radius"),
        ({"theta_schedule": ((0.1, 1.0),)}, "start at 0"),
        ({"theta_schedule": ((0.0, 1.0), (0.5, 1.2))}, r"theta_schedule\[1\] theta"),
        ({"theta_schedule": "fast"}, "pairs"),
    ]:
        with pytest.raises(ValueError, match=msg):
            sweep_env.SweepConfig(**bad)


def test_the_adaptive_theta_agents_run_lcrs_with_their_theta_mode():
    from baselines.experiments.protocol import run_trial

    tiny = {"field_size": 120, "n_obstacles": 2, "obstacle_size": (15, 25), "max_episode_steps": 3000}
    local = run_trial("lcrs_theta_local", 0, 3, {**tiny, "theta": 1.0})
    plain = run_trial("lcrs", 0, 3, {**tiny, "theta": 1.0})
    assert local.agent == "lcrs_theta_local" and len(local.episodes) == 3
    assert [e["steps"] for e in local.episodes] != [e["steps"] for e in plain.episodes]  # alpha changed
