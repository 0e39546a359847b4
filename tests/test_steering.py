"""Continuous steering (action_mode="continuous", sweep_env.steering): hand-computed moves and readings on an open
field, the move rule checked against a dense walk along each move, bad input, the checkers, and the vector env
equal to single envs bit for bit."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from helpers import step_alike

import sweep_env
from sweep_env import steering
from sweep_env.config import SweepConfig

OPEN = "\n".join(["." * 10] * 10)  # 100 x 100 px, no obstacles: the walls are the padding
SMALL = {"field_size": 120, "n_obstacles": 3, "obstacle_size": (15, 30), "max_episode_steps": 300}
CONT = {"action_mode": "continuous", "obs_mode": "features"}


def _open_env(**kw):
    env = gym.make("SweepField-v0", layout=OPEN, **{**CONT, **kw}).unwrapped
    env.reset(seed=0)
    return env


def test_a_step_turns_then_moves_by_hand():
    env = _open_env(sensor_model="ray", max_turn=30.0)
    f = env.field
    assert (f.x[0], f.y[0], f.angle[0]) == (50.5, 50.5, 0.0)
    _, r, _, _, info = env.step([1.0, 0.0])  # a whole step east: 10 px, 190 fresh cells, eq. 3 gives 1
    assert (f.x[0], f.y[0]) == (60.5, 50.5) and info["gain_cells"] == info["gain_max"] == 190 and r == 1.0
    _, _, _, _, info = env.step([0.0, 1.0])  # turn 30 degrees left, then half a step
    assert info["angle"] == 30.0 and info["heading"] == 1  # the nearest lattice heading: north-east
    assert steering.lattice_heading(22.5) == 1 and steering.lattice_heading(337.4) == 7  # ties counter-clockwise
    assert f.x[0] == 60.5 + 5.0 * math.cos(math.radians(30.0))
    assert f.y[0] == 50.5 - 5.0 * math.sin(math.radians(30.0))
    _, r, _, _, info = env.step([-1.0, -1.0])  # a turn in place: nothing swept, eq. 3 gives -1, no collision
    assert info["angle"] == 0.0 and r == -1.0 and not info["collided"] and info["gain_cells"] == 0


def test_readings_by_hand_for_rays_and_bands():
    # The field is [0, 100) px; from (50.5, 50.5) the ray enters the wall column 100 after 49.5 px east (39.5 from
    # the robot's edge, less the radius), the wall row -1 after 50.5 px north (40.5) and row 100 after 49.5 south.
    ray = _open_env(sensor_model="ray")
    _, _, _, _, info = ray.step([-1.0, 0.0])
    assert info["distances"].tolist() == [39.5, 40.5, 39.5]
    # A band stops where the body no longer fits: the centre cell col 90 (90 + 10 reaches the wall), 39.5 px east.
    band = _open_env(sensor_model="band")
    _, _, _, _, info = band.step([-1.0, 0.0])
    assert info["distances"].tolist() == [39.5, 40.5, 39.5]
    # Far readings read far_range: from a corner-facing pose at 45 degrees the readings are still exact.
    ray2 = _open_env(sensor_model="ray", far_range=30.0, close_range=10.0)
    obs, _, _, _, info = ray2.step([-1.0, 0.0])
    assert info["distances"].tolist() == [30.0, 30.0, 30.0] and obs[:3].tolist() == [1.0, 1.0, 1.0]


def test_a_move_into_the_wall_is_blocked_and_leaves_the_robot_in_place():
    env = _open_env()
    f = env.field
    for _ in range(3):  # 50.5 -> 80.5: the last centre where the body fits is col 89
        env.step([1.0, 0.0])
    assert f.x[0] == 80.5
    _, r, _, _, info = env.step([1.0, 0.0])  # 90.5 lies in col 90, where the body would touch the wall
    assert info["collided"] and f.x[0] == 80.5 and info["gain_cells"] == 0 and r == -1.0
    _, _, _, _, info = env.step([0.6, 0.0])  # 8 px: to 88.5, col 88, fits
    assert not info["collided"] and f.x[0] == 88.5


def test_the_move_rule_against_a_dense_walk():
    # A move is blocked exactly when some cell the centre passes through does not fit the body: checked against
    # 400 points along each segment, on random layouts with obstacles.
    env = gym.make("SweepField-v0", **SMALL, **CONT).unwrapped
    rng = np.random.default_rng(3)
    blocked_seen = free_seen = 0
    for ep in range(4):
        env.reset(seed=ep)
        f, lay = env.field, env.layout
        reach = lay.reach
        for _ in range(150):
            a = rng.uniform(-1, 1, 2)
            x, y = f.x[0], f.y[0]
            angle = steering.turned(f.angle[0], a[1], 45.0)
            d = steering.distance_of(a[0], 10)
            nx, ny = x + d * math.cos(math.radians(angle)), y - d * math.sin(math.radians(angle))
            ts = np.linspace(0.0, 1.0, 401)
            px, py = x + ts * (nx - x), y + ts * (ny - y)
            ok = reach[np.floor(py).astype(int) + lay.pad, np.floor(px).astype(int) + lay.pad].all()
            _, _, _, _, info = env.step(a)
            if d > 0 and not ok:  # a sampled point outside: the grid walk must have found it too
                assert info["collided"]
            if not info["collided"]:
                assert reach[math.floor(f.y[0]) + lay.pad, math.floor(f.x[0]) + lay.pad]
            blocked_seen += info["collided"]
            free_seen += not info["collided"]
    assert blocked_seen > 20 and free_seen > 200


def test_cells_along_enters_every_cell_a_segment_crosses():
    cells = [(c, r) for c, r, _ in steering.cells_along(0.5, 0.5, 1.0, 0.0, 3.0)]
    assert cells == [(1, 0), (2, 0), (3, 0)]
    # From (0.25, 0.5) down and right at 45 degrees: row 1 after 0.5 / sqrt(0.5) px, column 1 after 0.75 / sqrt(0.5);
    # row 2 would take 1.5 / sqrt(0.5) > 1.5.
    u = math.sqrt(0.5)
    diag = list(steering.cells_along(0.25, 0.5, u, u, 1.5))
    assert diag == [(0, 1, 0.5 / u), (1, 1, 0.75 / u)]


def test_bad_keywords_and_actions_name_what_is_wrong():
    with pytest.raises(ValueError, match="action_mode must be one of"):
        SweepConfig(action_mode="steer")
    with pytest.raises(ValueError, match="needs obs_mode='features' or 'egocentric'"):
        SweepConfig(action_mode="continuous")
    with pytest.raises(ValueError, match="max_turn"):
        SweepConfig(action_mode="continuous", obs_mode="features", max_turn=0)
    with pytest.raises(ValueError, match="max_turn"):
        SweepConfig(action_mode="continuous", obs_mode="features", max_turn=181)
    with pytest.raises(ValueError, match="is the turn of action_mode='continuous'"):
        SweepConfig(max_turn=30)
    env = _open_env()
    for bad in ([1.5, 0.0], [0.0], [np.nan, 0.0], "up", 0):
        with pytest.raises(ValueError, match=r"action must be two numbers in \[-1, 1\]"):
            env.step(bad)
    vec = gym.make_vec("SweepField-v0", num_envs=2, layout=OPEN, **CONT)
    vec.reset(seed=0)
    with pytest.raises(ValueError, match=r"actions must be 2 pairs"):
        vec.step(np.zeros(2))
    with pytest.raises(ValueError, match="backend='numba' cannot run action_mode='continuous'"):
        gym.make_vec("SweepField-v0", num_envs=2, backend="numba", **CONT)
    pytest.importorskip("pettingzoo")
    with pytest.raises(ValueError, match="action_mode='continuous' steers one robot"):
        sweep_env.parallel_env(2, **CONT)


@pytest.mark.parametrize("obs_mode", ["features", "egocentric"])
def test_the_checkers_pass(obs_mode):
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make("SweepField-v0", **SMALL, action_mode="continuous", obs_mode=obs_mode)
    assert env.action_space == gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
    check_env(env.unwrapped, skip_render_check=True)
    sb3_check_env(env.unwrapped)


def test_egocentric_maps_mark_what_the_rays_saw():
    env = gym.make("SweepField-v0", layout=OPEN, action_mode="continuous", obs_mode="egocentric").unwrapped
    env.reset(seed=0)
    obs, _, _, _, _ = env.step([-1.0, 0.5])  # face 22.5 degrees: crops at the nearest lattice heading, 0
    known = env.ego.known.reshape(env.layout.shape)
    p = env.layout.pad
    # The front ray at 22.5 degrees runs from (50.5, 50.5) up and right: a cell 20 px along it is known free.
    a = math.radians(22.5)
    assert known[math.floor(50.5 - 20 * math.sin(a)) + p, math.floor(50.5 + 20 * math.cos(a)) + p] == 1
    assert (known == 2).sum() > 0  # the left ray met the north wall within the far range
    assert obs["maps"].shape == (9, 36, 36)


SAMPLE = {"sample": lambda rng, n: rng.uniform(-1, 1, (n, 2)).astype(np.float32)}


@pytest.mark.parametrize(
    "extra",
    [
        {"obs_mode": "features"},
        {"obs_mode": "features", "motion_noise": (1.0, 5.0), "sensor_noise": 2.0, "swept_flip_prob": 0.1},
        {"obs_mode": "egocentric", "sensor_model": "ray", "sensor_noise": 2.0},
        {"obs_mode": "egocentric", "ego_channels": ("swept", "obstacle", "unknown", "frontier"), "max_turn": 90.0},
        {"obs_mode": "features", "reward_mode": "coverage_tv", "collision_penalty": 0.5},
    ],
)
def test_the_vector_env_steers_as_single_envs_do(extra):
    kwargs = {**SMALL, "action_mode": "continuous", "coverage_goal": 0.3, **extra}
    sync = gym.make_vec("SweepField-v0", num_envs=3, vectorization_mode="sync", **kwargs)
    native = gym.make_vec("SweepField-v0", num_envs=3, **kwargs)
    _, ends = step_alike(sync, native, 350, (0, 0, 0), action_seed=2, copy_at=100, **SAMPLE)
    assert ends >= 2  # across autoresets


def _coverage(env_id: str, act, seeds: range, steps: int) -> list[float]:
    """Coverage after ``steps`` steps (or at the goal) of one episode per reset seed, acting with ``act``."""
    out = []
    for s in seeds:
        env = gym.make(env_id, action_mode="continuous", obs_mode="features")
        obs, _ = env.reset(seed=s)
        rng = np.random.default_rng(s)
        for _ in range(steps):
            obs, _, term, trunc, info = env.step(act(obs, rng))
            if term or trunc:
                break
        out.append(info["coverage"])
    return out


def test_sb3_sac_learns_to_steer_through_the_vector_env():
    # SAC (the registry's hyperparameters, learning from step 500) on 4 native envs of SweepField-Small-v0 for
    # 5 000 steps, then 400 steps on 8 layouts it did not train on: its IQM coverage beats uniform random
    # steering's by more than 0.08 of the field, and it sweeps more on at least 6 of the 8 layouts.
    import torch
    from stable_baselines3 import SAC

    from baselines.sb3 import HYPERPARAMS, SB3VecEnv
    from sweep_env.stats import iqm

    torch.set_num_threads(1)
    vec = SB3VecEnv.make("SweepField-Small-v0", 4, action_mode="continuous", obs_mode="features")
    vec.seed(0)
    model = SAC("MlpPolicy", vec, seed=0, device="cpu", **{**HYPERPARAMS["sac"], "learning_starts": 500})
    model.learn(5000)
    seeds = range(1000, 1008)
    sac = _coverage("SweepField-Small-v0", lambda o, rng: model.predict(o)[0], seeds, 400)
    rand = _coverage("SweepField-Small-v0", lambda o, rng: rng.uniform(-1, 1, 2).astype(np.float32), seeds, 400)
    assert iqm(sac) - iqm(rand) > 0.08, (sac, rand)
    assert sum(a > b for a, b in zip(sac, rand, strict=True)) >= 6, (sac, rand)


def test_the_registry_sac_trains_and_acts_on_continuous_steering():
    from baselines.experiments import agents

    agent = agents.make("sac", seed=0, agent_kwargs={"learning_starts": 100})
    env_kwargs = {**SMALL, "max_episode_steps": 200}
    agent.learn(env_kwargs, budget=300)
    assert agent.steps_trained == 300
    env = gym.make("SweepField-v0", **agent._keywords(env_kwargs))
    assert env.unwrapped.config.action_mode == "continuous" and env.unwrapped.config.obs_mode == "features"
    obs, _ = env.reset(seed=0)
    a = agent.policy.act(obs)
    assert a.shape == (2,) and a.dtype == np.float32 and np.abs(a).max() <= 1.0


def test_frames_draw_the_real_heading():
    from sweep_env.render import BORDER, COLORS

    env = gym.make("SweepField-v0", layout=OPEN, render_mode="rgb_array", **CONT).unwrapped
    env.reset(seed=0)
    env.step([-1.0, 2 / 3])  # turn 30 degrees left in place
    frame = env.render()
    a = math.radians(30.0)
    x, y = 50.5 + 8 * math.cos(a), 50.5 - 8 * math.sin(a)  # 8 px along the heading line, inside the body
    assert tuple(frame[math.floor(y) + BORDER, math.floor(x) + BORDER]) == COLORS["heading"]  # BORDER px of wall
