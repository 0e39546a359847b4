"""Gymnasium/SB3 conformance, registration, vector envs, layouts, noise and properties."""

from __future__ import annotations

import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import sweep_env
from sweep_env import HideSweptFlag, SweepFieldEnv, decode_obs, encode_obs
from sweep_env.geometry import disk_offsets
from sweep_env.layout import LayoutError
from sweep_env.sensors import reading

SMALL = {"field_size": 200, "n_obstacles": 4, "obstacle_size": (15, 40)}


def test_gymnasium_check_env_has_no_warnings():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(gym.make("SweepField-v0", render_mode="rgb_array", **SMALL).unwrapped)


def test_sb3_check_env_has_no_warnings():
    sb3 = pytest.importorskip("stable_baselines3.common.env_checker")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sb3.check_env(gym.make("SweepField-v0", **SMALL).unwrapped, warn=True)


def test_step_returns_plain_python_types():
    env = gym.make("SweepField-v0", **SMALL)
    obs, info = env.reset(seed=0)
    assert type(obs) is int
    obs, reward, term, trunc, info = env.step(np.int64(0))
    assert type(obs) is int and type(reward) is float and type(term) is bool and type(trunc) is bool
    assert type(info["coverage"]) is float and type(info["collided"]) is bool and type(info["heading"]) is int
    assert type(info["gain_cells"]) is int and type(info["gain_max"]) is int
    # Arrays, not tuples, so that vector envs stack them.
    assert info["position"].shape == (2,) and info["distances"].shape == (3,)
    assert info["position"].dtype == info["distances"].dtype == np.float64


def test_registration_is_idempotent_and_works_without_import():
    import importlib

    importlib.reload(sweep_env)
    assert "SweepField-v0" in gym.registry
    code = "import gymnasium as gym; e = gym.make('sweep_env:SweepField-v0'); print(e.reset(seed=0)[0])"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip().isdigit()


@pytest.mark.parametrize("mode", ["sync", "async"])
def test_make_vec(mode):
    envs = gym.make_vec("SweepField-v0", num_envs=2, vectorization_mode=mode, **SMALL)
    obs, _ = envs.reset(seed=0)
    assert obs.shape == (2,)
    for _ in range(20):
        obs, rew, term, trunc, info = envs.step(envs.action_space.sample())
    assert rew.shape == (2,) and np.all(rew >= -1) and np.all(rew <= 1)
    envs.close()


def rollout(env: gym.Env, seed: int, n: int):
    obs, info = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    out = [(obs, tuple(info["position"]), info["heading"])]
    for a in rng.integers(0, 3, size=n):
        obs, r, term, trunc, info = env.step(int(a))
        out.append((obs, r, term, tuple(info["position"]), info["coverage"], tuple(info["distances"])))
        if term or trunc:
            obs, info = env.reset()
    return out


def test_same_seed_same_trajectory_bit_for_bit():
    for kw in ({}, {"sensor_noise": 3.0, "motion_noise": (1.0, 5.0), "swept_flip_prob": 0.1}):
        a = rollout(gym.make("SweepField-v0", **SMALL, **kw), 7, 1500)
        b = rollout(gym.make("SweepField-v0", **SMALL, **kw), 7, 1500)
        assert a == b
        c = rollout(gym.make("SweepField-v0", **SMALL, **kw), 8, 1500)
        assert a != c


@pytest.mark.parametrize("seed", range(4))
def test_properties_under_random_actions(seed):
    env = SweepFieldEnv(**SMALL)
    obs, info = env.reset(seed=seed)
    lay = env.layout
    rng = np.random.default_rng(seed)
    cov = info["coverage"]
    offsets = np.array(disk_offsets(env.config.robot_radius))
    for a in rng.integers(0, 3, size=3000):
        obs, r, term, trunc, info = env.step(int(a))
        assert -1.0 <= r <= 1.0
        assert info["coverage"] >= cov
        gain_cells = round(info["coverage_gain"] * lay.working_area)
        assert gain_cells == info["gain_cells"]
        assert r == 2 * gain_cells / info["gain_max"] - 1
        assert info["coverage"] == pytest.approx(cov + info["coverage_gain"])
        cov = info["coverage"]
        # The footprint never overlaps an obstacle or wall.
        x, y = info["position"]
        cx, cy = int(np.floor(x)) + lay.pad, int(np.floor(y)) + lay.pad
        assert not lay.blocked[cy + offsets[:, 1], cx + offsets[:, 0]].any()
        # The observation is what the info says the sensors read.
        o = decode_obs(obs)
        cr, fr = env.config.close_range, env.config.far_range
        assert (o.front, o.left, o.right) == tuple(reading(d, cr, fr) for d in info["distances"])
        assert o.alpha == int(info["front_swept"] >= env.config.theta)
        if term:
            assert info["coverage"] >= env.config.coverage_goal
            break
    assert env.swept_mask.sum() == round(cov * lay.working_area)
    assert not (env.swept_mask & ~env.working_mask).any()


def test_obs_codec_is_a_bijection():
    seen = {encode_obs(f, le, r, a) for f in range(3) for le in range(3) for r in range(3) for a in range(2)}
    assert seen == set(range(54))
    for k in range(54):
        assert encode_obs(*decode_obs(k)) == k
    assert encode_obs(2, 1, 0, 1) == ((2 * 3 + 1) * 3 + 0) * 2 + 1
    with pytest.raises(ValueError, match="alpha"):
        encode_obs(0, 0, 0, 2)
    with pytest.raises(ValueError, match="obs"):
        decode_obs(54)


def test_hide_swept_flag():
    env = HideSweptFlag(gym.make("SweepField-v0", **SMALL))
    assert env.observation_space == gym.spaces.Discrete(27)
    obs, _ = env.reset(seed=0)
    raw = env.unwrapped._observe(0, 190, False)[0]
    assert obs == raw // 2 and 0 <= obs < 27
    with pytest.raises(ValueError, match="Discrete\\(54\\)"):
        HideSweptFlag(gym.make("CartPole-v1"))


def test_layout_seed_pins_one_field_and_none_redraws():
    pinned = SweepFieldEnv(**SMALL, layout_seed=3)
    pinned.reset(seed=0)
    first = pinned.layout.obstacles.copy()
    pinned.reset(seed=1)
    assert np.array_equal(first, pinned.layout.obstacles)
    assert np.array_equal(first, SweepFieldEnv(**SMALL, layout_seed=3).layout.obstacles)

    env = SweepFieldEnv(**SMALL)
    env.reset(seed=5)
    a = env.layout.obstacles.copy()
    env.reset()
    assert not np.array_equal(a, env.layout.obstacles)
    env.reset(seed=5)
    assert np.array_equal(a, env.layout.obstacles)


def test_obstacles_respect_count_size_and_start():
    env = SweepFieldEnv(n_obstacles=11)
    env.reset(seed=0)
    assert env.layout.obstacles.any()
    r0, c0 = env.layout.start
    assert env.layout.reach[r0, c0]
    assert env.layout.working_area > 0.5 * 400 * 400


def test_custom_layouts_ascii_and_array_agree():
    rows = ["." * 20 for _ in range(20)]
    rows[3] = "..####" + "." * 14
    ascii_env = SweepFieldEnv(layout="\n".join(rows))
    arr = np.array([[c == "#" for c in row] for row in rows])
    arr_env = SweepFieldEnv(layout=arr)
    assert np.array_equal(ascii_env.layout.obstacles, arr_env.layout.obstacles)
    assert ascii_env.layout.obstacles[30:40, 20:60].all() and ascii_env.config.field_size == 200
    assert SweepFieldEnv(layout=arr.astype(int), layout_cell_size=5).config.field_size == 100


@pytest.mark.parametrize(
    ("layout", "match"),
    [
        ("....\n..x.\n....\n....", "row 1, column 2"),
        ("." * 20 + "\n" + "." * 19, "row 1 has 19 columns"),
        ("\n".join(["." * 20] * 10), "square"),
        (np.zeros((20, 20)), "dtype bool"),
        (np.array([[0, 2], [0, 0]]), "row 0, column 1"),
        (np.zeros(20, dtype=bool), "2-D"),
        (42, "ASCII string"),
        ("\n".join(["." * 4] * 4), "50..4000 px"),
        ("\n".join(["#" * 20] * 20), "start footprint"),
    ],
)
def test_bad_custom_layouts(layout, match):
    with pytest.raises(ValueError, match=match):
        SweepFieldEnv(layout=layout)


def test_boxed_in_start_is_rejected():
    rows = ["#" * 20 for _ in range(20)]
    for r in (9, 10, 11):
        rows[r] = "#" * 9 + "..." + "#" * 8
    with pytest.raises(LayoutError, match="boxed in|out of reach|start footprint"):
        SweepFieldEnv(layout="\n".join(rows))


def test_impossible_random_request_fails_fast():
    with pytest.raises(LayoutError, match="no usable layout in max_layout_attempts=20 draws.*boxed in"):
        SweepFieldEnv(n_obstacles=300, obstacle_size=(60, 80), layout_seed=0)
    with pytest.raises(LayoutError, match="could not place obstacle 0"):
        SweepFieldEnv(n_obstacles=1, obstacle_size=(390, 400), layout_seed=0)


def test_every_kind_of_noise_acts_from_the_reset_seed():
    noisy = SweepFieldEnv(**SMALL, sensor_noise=15.0, layout_seed=1)
    clean = SweepFieldEnv(**SMALL, layout_seed=1)
    _, i1 = noisy.reset(seed=0)
    _, i2 = clean.reset(seed=0)
    assert (i1["distances"] != i2["distances"]).all()
    flip = SweepFieldEnv(**SMALL, swept_flip_prob=1.0, layout_seed=1)
    o3, i3 = flip.reset(seed=0)
    assert decode_obs(o3).alpha == 1 - int(i3["front_swept"] >= 1.0)
    moving = SweepFieldEnv(**SMALL, motion_noise=(2.0, 10.0), layout_seed=1)
    moving.reset(seed=0)
    _, _, _, _, info = moving.step(0)
    assert info["collided"] or tuple(info["position"]) != (100.5, 100.5)
    assert tuple(info["position"]) != (110.5, 100.5)


BAD_ARGS = [
    ("field_size", 10, "field_size must be an integer \\[50, 4000\\]"),
    ("field_size", 200.5, "field_size"),
    ("n_obstacles", -1, "n_obstacles must be an integer \\[0, 10000\\]"),
    ("obstacle_size", (0, 5), "obstacle_size\\[0\\]"),
    ("obstacle_size", (40, 20), "obstacle_size\\[1\\] must be an integer \\[40, 400\\]"),
    ("obstacle_size", 5, "obstacle_size must be a pair"),
    ("robot_radius", 0, "robot_radius must be an integer \\[1, 100\\]"),
    ("step_length", 0, "step_length must be an integer \\[1, 20\\]"),
    ("step_length", 25, "step_length"),
    ("step_length", 10.5, "step_length must be an integer"),
    ("step_length", float("nan"), "step_length"),
    ("front_field", "ahead", "front_field must be one of 'crescent', 'footprint', 'strip'"),
    ("sensor_model", None, "sensor_model must be one of 'band', 'ray'"),
    ("start_heading", 8, "start_heading must be an integer \\[0, 7\\]"),
    ("close_range", 0, "close_range"),
    ("far_range", 10, "far_range must be a finite number > 20.0"),
    ("theta", 1.5, "theta must be a finite number in \\[0.0, 1.0\\]"),
    ("theta", -0.1, "theta"),
    ("coverage_goal", 0, "coverage_goal must be a finite number in \\(0.0, 1.0\\]"),
    ("coverage_goal", 1.2, "coverage_goal"),
    ("layout_seed", -1, "layout_seed"),
    ("layout_seed", "a", "layout_seed"),
    ("sensor_noise", -1, "sensor_noise must be a finite number >= 0.0"),
    ("motion_noise", -1, "motion_noise\\[0\\]"),
    ("motion_noise", (1, 2, 3), "motion_noise must be a number"),
    ("swept_flip_prob", 2, "swept_flip_prob must be a finite number in \\[0.0, 1.0\\]"),
    ("max_layout_attempts", 0, "max_layout_attempts"),
    ("render_scale", 0, "render_scale must be an integer \\[1, 16\\]"),
    ("render_fps", 0, "render_fps"),
    ("layout_cell_size", 0, "layout_cell_size"),
    ("min_working_fraction", 1.5, "min_working_fraction must be a finite number in \\[0.0, 1.0\\]"),
    ("theta", True, "theta"),
]


@pytest.mark.parametrize(("name", "value", "match"), BAD_ARGS)
def test_bad_arguments_name_parameter_and_range(name, value, match):
    with pytest.raises(ValueError, match=match):
        gym.make("SweepField-v0", **{name: value})


def test_bad_render_mode_action_and_unknown_kwarg():
    with pytest.raises(ValueError, match="render_mode"):
        SweepFieldEnv(render_mode="video")
    env = SweepFieldEnv(**SMALL)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(0)
    env.reset(seed=0)
    for bad in (3, -1, 0.5, "forward"):
        with pytest.raises(ValueError, match="action must be 0"):
            env.step(bad)
    with pytest.raises(TypeError):
        SweepFieldEnv(fieldsize=100)
    with pytest.raises(ValueError, match="layout_seed cannot be combined"):
        SweepFieldEnv(layout="\n".join(["." * 20] * 20), layout_seed=1)
    with pytest.raises(ValueError, match="field_size=300 contradicts layout"):
        SweepFieldEnv(layout="\n".join(["." * 20] * 20), field_size=300)
