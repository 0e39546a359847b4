"""The deep-RL interface: observation modes, preset ids, the native vector env, pickling, the version."""

from __future__ import annotations

import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env, data_equivalence

import sweep_env
from sweep_env.observations import EGO_SIZE, FEATURES
from sweep_env.vector import SweepFieldVectorEnv

TINY = {"field_size": 120, "n_obstacles": 2, "obstacle_size": (15, 25)}


@pytest.mark.parametrize("mode", ["discrete", "features", "egocentric"])
def test_every_obs_mode_passes_both_checkers(mode):
    sb3 = pytest.importorskip("stable_baselines3.common.env_checker")
    env = gym.make("SweepField-v0", obs_mode=mode, **TINY).unwrapped
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env)
        sb3.check_env(env, warn=True)


def test_features_are_the_readings_unbucketed():
    env = gym.make("SweepField-v0", obs_mode="features", layout="\n".join(["." * 20] * 20))
    obs, info = env.reset(seed=0)
    assert obs.dtype == np.float32 and len(obs) == len(FEATURES)
    assert obs[:3] == pytest.approx(np.minimum(info["distances"] / 60.0, 1.0))  # 89.5 px: beyond far range
    assert (obs[3], obs[4], obs[5], obs[6]) == (info["front_swept"], 0.0, 1.0, 0.0)  # facing east, fresh ground
    for _ in range(2):
        obs, *_ = env.step(1)  # rotate left twice: north
    assert (obs[4], obs[5]) == (1.0, 0.0)


def test_egocentric_maps_show_the_robot_what_it_has_swept_and_sensed():
    env = gym.make("SweepField-v0", obs_mode="egocentric", layout="\n".join(["." * 30] * 30))
    obs, _ = env.reset(seed=0)
    maps = obs["maps"]
    assert maps.shape == (9, EGO_SIZE, EGO_SIZE) and maps.dtype == np.uint8
    c = EGO_SIZE // 2
    assert maps[0, c, c] == 255 and maps[0, 0, 0] == 0  # at 1 px/cell: swept under the robot, not 18 px away
    assert maps[2, 0, c] == 0 and maps[2, c, 0] == 0  # ahead and to the left, on the sensors' bands: known free
    assert maps[2, EGO_SIZE - 1, c] == 255 and maps[2, 0, 0] == 255  # behind, and ahead-left: no sensor, unknown
    assert maps[7, 0, c] == 255  # at 16 px/cell, far beyond the field: obstacle
    for _ in range(3):
        obs, *_ = env.step(0)  # forward: the swept trail now runs behind the robot (down the crop)
    assert obs["maps"][0, c + 10, c] == 255 and obs["maps"][0, c - 15, c] == 0


def test_preset_ids():
    for env_id, (kwargs, limit) in sweep_env.PRESETS.items():
        env = gym.make(env_id)
        cfg = env.unwrapped.config
        assert all(getattr(cfg, k) == (tuple(v) if isinstance(v, tuple) else v) for k, v in kwargs.items()), env_id
        assert env.spec.max_episode_steps == limit and env.spec.vector_entry_point
    assert isinstance(gym.make("SweepField-Egocentric-v0").observation_space, gym.spaces.Dict)
    assert gym.make("SweepField-Small-v0").unwrapped.config.field_size == 200


def run_both(n: int, steps: int, seed: int = 0, env_id: str = "SweepField-v0", **kwargs) -> tuple[int, int]:
    """Step Gymnasium's SyncVectorEnv and the native one side by side; assert they agree bit for bit; return the
    fewest terminations and truncations of any one env."""
    sync = gym.make_vec(env_id, num_envs=n, vectorization_mode="sync", **kwargs)
    native = gym.make_vec(env_id, num_envs=n, **kwargs)
    assert isinstance(native.unwrapped, SweepFieldVectorEnv)
    assert native.metadata["autoreset_mode"] == gym.vector.AutoresetMode.NEXT_STEP
    assert data_equivalence(sync.reset(seed=seed), native.reset(seed=seed), exact=True)
    rng = np.random.default_rng(seed)
    terms, truncs = np.zeros(n, dtype=int), np.zeros(n, dtype=int)
    for t in range(steps):
        actions = rng.choice(3, size=n, p=[0.6, 0.2, 0.2])
        a, b = sync.step(actions), native.step(actions)
        assert data_equivalence(a, b, exact=True), f"step {t}"
        terms += a[2]
        truncs += a[3]
    return int(terms.min()), int(truncs.min())


ROOM = "\n".join(["#" * 12] + ["#" + "." * 10 + "#"] * 3 + ["#...##.....#"] + ["#" + "." * 10 + "#"] * 6 + ["#" * 12])
"""A 120 px custom map with a wall stub: random episodes to half coverage take 270 steps (median)."""


@pytest.mark.parametrize(
    "kwargs",
    [
        {"max_episode_steps": 150},
        {"layout_seed": 3, "front_field": "footprint", "max_episode_steps": 120},
        {"sensor_noise": 4.0, "motion_noise": (1.0, 5.0), "swept_flip_prob": 0.1, "max_episode_steps": 150},
        {"obs_mode": "features", "front_field": "strip", "max_episode_steps": 150},
        {"obs_mode": "egocentric", "sensor_model": "ray", "max_episode_steps": 100},
    ],
    ids=["default", "pinned-footprint", "noisy", "features-strip", "egocentric-ray"],
)
def test_native_vector_env_equals_single_envs_bit_for_bit_across_autoresets(kwargs):
    assert sum(run_both(3, 300, **TINY, **kwargs)) >= 1  # every env autoresets on the way


@pytest.mark.parametrize(
    "kwargs",
    [
        {"layout": ROOM},
        {"layout": ROOM, "obs_mode": "features", "sensor_model": "ray", "sensor_noise": 3.0, "swept_flip_prob": 0.2},
        {"layout": ROOM, "front_field": "strip", "motion_noise": (1.0, 6.0), "sensor_noise": 2.0},
        {"layout": ROOM, "obs_mode": "egocentric", "swept_flip_prob": 0.1, "sensor_noise": 3.0},
        {"field_size": 80, "n_obstacles": 2, "obstacle_size": (10, 20), "robot_radius": 7, "step_length": 5},
        {"field_size": 100, "n_obstacles": 1, "robot_radius": 12, "step_length": 24, "front_field": "footprint"},
    ],
    ids=["room", "room-features-ray-noisy", "room-strip-motion", "room-egocentric-noisy", "r7-step5", "r12-step24"],
)
def test_native_vector_env_equals_single_envs_through_many_terminations(kwargs):
    """N = 8; each env terminates (reaches the goal, here half the working field) at least 3 times."""
    terms, _ = run_both(8, 2000, max_episode_steps=5000, coverage_goal=0.5, **kwargs)
    assert terms >= 3


def test_vector_infos_stack():
    envs = gym.make_vec("SweepField-v0", num_envs=4, **TINY)
    obs, info = envs.reset(seed=0)
    assert obs.shape == (4,) and obs.dtype == np.int64
    assert info["position"].shape == (4, 2) and info["distances"].shape == (4, 3) and info["_position"].all()
    with pytest.raises(ValueError, match="actions must be 4 integers"):
        envs.step(np.array([0, 1, 2, 3]))
    with pytest.raises(ValueError, match="num_envs must be an integer"):
        SweepFieldVectorEnv(num_envs=0)


@pytest.mark.parametrize("mode", ["discrete", "egocentric"])
def test_a_reset_env_pickles_small_and_continues_exactly(mode):
    env = gym.make("SweepField-v0", obs_mode=mode)
    env.reset(seed=0)
    for a in np.random.default_rng(0).integers(0, 3, 200):
        env.step(int(a))
    blob = pickle.dumps(env)
    assert len(blob) <= 1_000_000
    twin = pickle.loads(blob)
    for a in np.random.default_rng(1).integers(0, 3, 300):
        assert data_equivalence(env.step(int(a)), twin.step(int(a)))


def test_the_version_comes_from_the_package_metadata():
    from importlib.metadata import version

    assert sweep_env.__version__ == version("sweepfield")


def test_sb3_multi_input_policy_learns_from_the_egocentric_observation():
    pytest.importorskip("stable_baselines3")
    from baselines.sb3 import SB3Agent

    agent = SB3Agent("ppo_egocentric", gym.make("SweepField-v0", obs_mode="egocentric", layout_seed=0, **TINY), seed=0)
    agent.model.n_steps = 256  # a short rollout for the test
    agent.model.rollout_buffer.buffer_size = 256
    agent.learn(600)
    assert agent.model.num_timesteps >= 600 and agent.model._n_updates > 0  # rollouts collected, policy updated
    obs, _ = agent.env.reset(seed=1)
    assert agent.act(obs) in (0, 1, 2)
