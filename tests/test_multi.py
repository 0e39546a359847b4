"""Several robots: PettingZoo's API tests, the rules of docs/multi.md, the team runner, LCRS teams."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("pettingzoo")
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test  # noqa: E402

import sweep_env  # noqa: E402
from lcrs_agent import make_variant, train  # noqa: E402
from lcrs_agent.team import make_lcrs_team, run_team_episode, train_team  # noqa: E402
from sweep_env.geometry import overlap_table  # noqa: E402

SMALL = {"field_size": 200, "n_obstacles": 4, "obstacle_size": (15, 40)}


def test_pettingzoo_api_tests_pass():
    parallel_api_test(sweep_env.parallel_env(3, **SMALL), num_cycles=400)
    parallel_seed_test(lambda: sweep_env.parallel_env(3, **SMALL), num_cycles=300)
    api_test(sweep_env.aec_env(2, **SMALL), num_cycles=300)


def footprints_overlap(env, i: int, j: int) -> bool:
    stride, f, t = env.layout.stride, env.field, overlap_table(env.config.robot_radius)
    (ri, ci), (rj, cj) = divmod(f.cell[i], stride), divmod(f.cell[j], stride)
    dy, dx = rj - ri + 20, cj - ci + 20
    return 0 <= dy <= 40 and 0 <= dx <= 40 and bool(t[dy, dx])


@pytest.mark.parametrize("seed", range(3))
def test_robots_never_overlap_and_share_the_team_goal(seed):
    env = sweep_env.parallel_env(4, **SMALL, layout_seed=seed)
    obs, infos = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    for _ in range(3000):
        obs, rewards, terms, truncs, infos = env.step({a: int(rng.integers(3)) for a in env.agents})
        assert not any(footprints_overlap(env, i, j) for i in range(4) for j in range(i + 1, 4))
        for a in obs:
            r = infos[a]
            assert rewards[a] == 2 * r["gain_cells"] / r["gain_max"] - 1  # eq. (3) on the robot's own gain
        assert len(set(terms.values())) == 1 and len(set(truncs.values())) == 1
        if any(terms.values()):
            assert env.coverage >= env.config.coverage_goal and env.agents == []
            assert env.field.swept == sum(np.sum(env.field.owner == i) for i in range(4))
            break
    else:
        pytest.fail("4 random robots did not reach the goal in 3000 team steps")
    state = env.state()
    assert state.shape == (3, 200, 200) and state.dtype == np.uint8
    assert state[0].sum() == env.field.swept and (state[1] == env.layout.obstacles).all()


def test_another_robot_is_an_obstacle_to_moves_and_sensors():
    open_field = "\n".join(["." * 20] * 20)
    env = sweep_env.parallel_env(2, layout=open_field)
    env.reset(seed=0)
    f = env.field
    # Put robot 1 31 px east of robot 0 (footprints 21 or more apart do not overlap).
    f.cell[1], f.x[1], f.y[1] = f.cell[0] + 31, f.x[0] + 31, f.y[0]
    alone = sweep_env.SweepFieldEnv(layout=open_field)
    _, info_alone = alone.reset(seed=0)
    obs, _, _, _, infos = env.step({"robot_0": 1, "robot_1": 1})  # both turn left and back
    obs, _, _, _, infos = env.step({"robot_0": 2, "robot_1": 2})
    # The footprints would touch after 11 cell steps (centres 20 apart): the front reads 10.5 px, not the wall.
    assert infos["robot_0"]["distances"][0] == pytest.approx(10.5) and info_alone["distances"][0] == 89.5
    obs, rewards, _, _, infos = env.step({"robot_0": 0, "robot_1": 1})
    assert tuple(infos["robot_0"]["position"]) == (110.5, 100.5)  # one move: 21 apart now
    obs, rewards, _, _, infos = env.step({"robot_0": 0, "robot_1": 1})
    assert infos["robot_0"]["collided"] and rewards["robot_0"] == -1.0  # blocked by robot 1, as by a wall
    assert infos["robot_0"]["front_swept"] == 1.0  # a blocked move sweeps nothing


def test_start_poses_are_spread_seeded_and_free():
    a, b = sweep_env.parallel_env(4, **SMALL, layout_seed=1), sweep_env.parallel_env(4, **SMALL, layout_seed=1)
    a.reset(seed=5)
    b.reset(seed=5)
    assert a.field.cell == b.field.cell and a.field.heading == b.field.heading
    assert a.field.cell[0] == a.layout.flat(*a.layout.start)  # robot 0 where the single robot starts
    assert not any(footprints_overlap(a, i, j) for i in range(4) for j in range(i + 1, 4))
    b.reset(seed=6)
    assert a.field.cell != b.field.cell
    with pytest.raises(ValueError, match="n_robots must be an integer \\[1, 16\\]"):
        sweep_env.parallel_env(0)


def test_a_team_of_one_is_the_single_robot():
    env, agent = make_variant("lcrs", seed=3, **SMALL, layout_seed=0)
    single = train(env, agent, 4, seed=3)
    team_env, agents = make_lcrs_team("lcrs", 1, seed=3, **SMALL, layout_seed=0)
    team = train_team(team_env, agents, 4, seed=3)
    assert [r.steps for r in single] == [r.steps for r in team]
    assert [r.ret for r in single] == [r.ret for r in team]
    assert [r.coverage_steps for r in single] == [r.coverage_steps for r in team]


@pytest.mark.parametrize("obs_mode", ["features", "egocentric"])
def test_every_observation_mode_and_a_team_of_one_sees_what_the_single_robot_sees(obs_mode):
    single = gym.make("SweepField-v0", obs_mode=obs_mode, **SMALL, layout_seed=2)
    team = sweep_env.parallel_env(1, obs_mode=obs_mode, **SMALL, layout_seed=2)
    assert team.observation_space("robot_0") == single.observation_space
    a, _ = single.reset(seed=5)
    b, _ = team.reset(seed=5)
    rng = np.random.default_rng(0)
    for _ in range(60):
        for x, y in zip(leaves(a), leaves(b["robot_0"]), strict=True):
            np.testing.assert_array_equal(x, y)
        action = int(rng.integers(3))
        a = single.step(action)[0]
        b = team.step({"robot_0": action})[0]


def test_egocentric_maps_show_the_team_swept_map():
    env = sweep_env.parallel_env(2, obs_mode="egocentric", **SMALL, layout_seed=2)
    obs, _ = env.reset(seed=1)
    assert env.observation_space("robot_1").contains(obs["robot_1"])
    before = int(obs["robot_1"]["maps"][6].sum())  # swept channel at the coarsest scale
    for _ in range(8):  # robot 0 sweeps; robot 1 only turns on the spot
        obs = env.step({"robot_0": 0, "robot_1": 1})[0]
    assert int(obs["robot_1"]["maps"][6].sum()) > before


def leaves(obs) -> list:
    """The arrays of an observation, in a fixed order (dict observations by key)."""
    return [obs[k] for k in sorted(obs)] if isinstance(obs, dict) else [obs]


def test_shared_team_updates_one_table_and_independent_teams_do_not():
    env, shared = make_lcrs_team("lcrs", 3, shared=True, seed=0, **SMALL, layout_seed=0)
    train_team(env, shared, 30, seed=0)
    assert shared[1].macros is shared[0].macros and shared[0].n_macros > 54 * 3  # generated, by any robot
    assert all(a.u > 0 for a in shared)
    env, independent = make_lcrs_team("lcrs", 3, seed=0, **SMALL, layout_seed=0)
    results = train_team(env, independent, 6, seed=0)
    assert len({id(a.macros) for a in independent}) == 3
    assert all(r.robots[0].steps == r.steps and len(r.robots) == 3 for r in results)
    assert 0.0 < results[-1].robot_overlap < 1.0


def test_team_runner_drives_planners_with_their_pose():
    from baselines.planners import BAStar
    from baselines.planners.pose import with_pose

    env = sweep_env.parallel_env(2, **SMALL, layout_seed=0, max_cycles=3000)
    res = run_team_episode(env, [BAStar(seed=0), BAStar(seed=1)], seed=0, views=[with_pose] * 2)
    assert res.terminated and res.coverage >= 0.8


def test_rendering_shows_every_robot_in_its_colour(tmp_path):
    from sweep_env.render import ROBOT_COLORS

    env = sweep_env.parallel_env(3, **SMALL, layout_seed=0, render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    for color in ROBOT_COLORS[:3]:
        assert np.all(frame == color, axis=-1).any()
