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
    # Readings beyond far_range read far_range: with a 30 px far range nothing is that near.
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


def _crossed(x0: float, y0: float, x1: float, y1: float) -> set[tuple[int, int]]:
    """The cells (col, row) whose square the segment crosses for more than 1e-7 px, by clipping it to each square
    of its bounding box (Liang-Barsky): the move rule's cells, computed another way."""
    length = math.hypot(x1 - x0, y1 - y0)
    out = set()
    for col in range(math.floor(min(x0, x1)) - 1, math.floor(max(x0, x1)) + 2):
        for row in range(math.floor(min(y0, y1)) - 1, math.floor(max(y0, y1)) + 2):
            lo, hi = 0.0, 1.0
            for p, q0, a, b in ((x1 - x0, x0, col, col + 1), (y1 - y0, y0, row, row + 1)):
                if p == 0.0:
                    if not a <= q0 <= b:
                        lo, hi = 1.0, 0.0
                    continue
                t0, t1 = sorted(((a - q0) / p, (b - q0) / p))
                lo, hi = max(lo, t0), min(hi, t1)
            if (hi - lo) * length > 1e-7:
                out.add((col, row))
    return out


def test_the_move_rule_against_clipping():
    # A move is blocked exactly when a cell its centre crosses does not fit the body, on random layouts with
    # obstacles; half the actions exact -1 or 1 (SAC's squashed actions often are), so diagonals from cell
    # centres through cell corners are tried too.
    env = gym.make("SweepField-v0", **SMALL, **CONT).unwrapped
    rng = np.random.default_rng(3)
    blocked_seen = free_seen = 0
    for ep in range(4):
        env.reset(seed=ep)
        f, lay = env.field, env.layout
        for _ in range(150):
            a = rng.uniform(-1, 1, 2)
            exact = rng.random(2) < 0.5
            a[exact] = rng.choice([-1.0, 1.0], size=int(exact.sum()))
            x, y = f.x[0], f.y[0]
            angle = steering.turned(f.angle[0], a[1], 45.0)
            d = steering.distance_of(a[0], 10)
            nx, ny = x + d * math.cos(angle * steering.RAD), y - d * math.sin(angle * steering.RAD)
            cells = _crossed(x, y, nx, ny) if d > 0 else set()
            fits = all(lay.reach[r + lay.pad, c + lay.pad] for c, r in cells)
            _, _, _, _, info = env.step(a)
            assert info["collided"] == (not fits), (x, y, angle, d)
            blocked_seen += info["collided"]
            free_seen += not info["collided"]
    assert blocked_seen > 20 and free_seen > 200


def test_cells_along_enters_every_cell_a_segment_crosses():
    cells = [(c, r) for c, r, _ in steering.cells_along(0.5, 0.5, 1.0, 0.0, 3.0)]
    assert cells == [(1, 0), (2, 0), (3, 0)]
    # Through a corner at 45 degrees from a cell centre: the diagonal cells only, as the lattice diagonal moves.
    up = list(steering.cells_along(0.5, 0.5, math.cos(math.pi / 4), -math.sin(math.pi / 4), 3.0))
    assert [(c, r) for c, r, _ in up] == [(1, -1), (2, -2)]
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
    from baselines.ppo_vector import PPOVectorConfig

    with pytest.raises(ValueError, match=r"env_kwargs\['action_mode'\] must be 'discrete'"):
        PPOVectorConfig(obs_mode="features", env_kwargs={"action_mode": "continuous"})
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


def _steering_actions(rng: np.random.Generator, n: int) -> np.ndarray:
    """Uniform (forward, turn) pairs, a third of the numbers exactly -1 or 1."""
    a = rng.uniform(-1, 1, (n, 2)).astype(np.float32)
    exact = rng.random((n, 2)) < 1 / 3
    a[exact] = rng.choice([-1.0, 1.0], size=int(exact.sum()))
    return a


SAMPLE = {"sample": _steering_actions}


@pytest.mark.parametrize(
    "extra",
    [
        {"obs_mode": "features"},
        {"obs_mode": "features", "motion_noise": (1.0, 5.0), "sensor_noise": 2.0, "swept_flip_prob": 0.1},
        {"obs_mode": "egocentric", "sensor_model": "ray", "sensor_noise": 2.0},
        {"obs_mode": "egocentric", "ego_channels": ("swept", "obstacle", "unknown", "frontier"), "max_turn": 90.0},
        {"obs_mode": "features", "reward_mode": "coverage_tv", "collision_penalty": 0.5},
        {"obs_mode": "egocentric", "autoreset_mode": gym.vector.AutoresetMode.SAME_STEP, "motion_noise": 1.0},
    ],
)
def test_the_vector_env_steers_as_single_envs_do(extra):
    kwargs = {**SMALL, "action_mode": "continuous", "coverage_goal": 0.3, **extra}
    mode = kwargs.pop("autoreset_mode", gym.vector.AutoresetMode.NEXT_STEP)
    vector_kwargs = {"autoreset_mode": mode}
    sync = gym.make_vec("SweepField-v0", 3, vectorization_mode="sync", vector_kwargs=vector_kwargs, **kwargs)
    native = gym.make_vec("SweepField-v0", num_envs=3, autoreset_mode=mode, **kwargs)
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


def test_the_benchmark_scores_a_steering_policy_and_a_saved_sac_model(tmp_path):
    # A small suite of two held-out layouts cut at 600 steps: an outside policy that names its action_mode and acts
    # on batches (the native vector env), and a saved SB3 SAC model (a box action space: continuous steering).
    from stable_baselines3 import SAC

    from baselines.sb3 import HYPERPARAMS
    from sweep_env import TEST_LAYOUT_SEEDS
    from sweep_env.benchmark import Suite, Track, evaluate

    track = Track("rects", "rects", tuple(TEST_LAYOUT_SEEDS[:2]), "test", "rects", max_steps=600)
    small = tuple((k, v) for k, v in SMALL.items() if k != "max_episode_steps")
    suite = Suite("steer", 1, "two small held-out layouts", (track,), budget=0, env=small)

    class Arc:
        action_mode, obs_mode = "continuous", "features"

        def act_batch(self, obs):
            return np.tile(np.array([1.0, 0.3], np.float32), (len(obs), 1))

    arc = evaluate(Arc(), suite=suite, num_envs=2, seed=0, progress=False)
    assert [e["layout_seed"] for e in arc.episodes] == list(TEST_LAYOUT_SEEDS[:2])
    assert all(0 < e["coverage_1x"] < e["coverage"] < 1 and e["path_px"] > 0 for e in arc.episodes)
    env = gym.make("SweepField-Small-v0", action_mode="continuous", obs_mode="features")
    model = SAC("MlpPolicy", env, seed=0, device="cpu", **{**HYPERPARAMS["sac"], "learning_starts": 50})
    model.learn(100)
    model.save(tmp_path / "sac.zip")
    saved = evaluate(str(tmp_path / "sac.zip"), suite=suite, seed=0, progress=False)
    assert len(saved.episodes) == 2 and "SAC" in saved.agent["description"]
