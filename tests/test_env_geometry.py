"""Geometry by hand: sensors, collisions, Delta S_max, rewards, termination, S'_t and alpha."""

from __future__ import annotations

import math

import gymnasium as gym
import pytest

import sweep_env
from sweep_env import FORWARD, ROTATE_LEFT, SweepFieldEnv, decode_obs
from sweep_env.sensors import CLOSE, FAR, NONE


def disk(cx: int, cy: int, r: int = 10) -> set[tuple[int, int]]:
    """Cells (col, row) whose centres lie within r of cell (cx, cy): the footprint, by brute force."""
    return {
        (x, y)
        for x in range(cx - r, cx + r + 1)
        for y in range(cy - r, cy + r + 1)
        if (x - cx) ** 2 + (y - cy) ** 2 <= r * r
    }


def field(rows: list[str]) -> str:
    return "\n".join(rows)


def open_env(**kw) -> SweepFieldEnv:
    env = SweepFieldEnv(layout=field(["." * 20] * 20), **kw)
    env.reset(seed=0)
    return env


def test_footprint_and_crescent_sizes_match_brute_force():
    env = open_env()
    assert len(env.layout.footprint) == len(disk(0, 0)) == 317
    shifts = [(10, 0), (7, 7), (7, 8), (8, 7), (8, 8)]
    sizes = [len(disk(sx, sy) - disk(0, 0)) for sx, sy in shifts]
    assert sizes == [190, 193, 205, 205, 216]
    assert env.gain_max == max(sizes) == 216  # Delta S_max of eq. (3), in cells


def test_distances_to_walls_in_open_field():
    env = open_env()
    obs, info = env.reset(seed=0)
    assert info["position"] == (100.5, 100.5)
    # Start cell (100, 100); first wall cell east at column 200: (100 - 0.5) - radius 10.
    assert info["distances"] == (89.5, 90.5, 89.5)  # front east, left north, right south
    assert decode_obs(obs)[:3] == (NONE, NONE, NONE)


@pytest.mark.parametrize(
    ("col", "dist", "reading"), [(13, 19.5, CLOSE), (14, 29.5, FAR), (17, 59.5, FAR), (18, 69.5, NONE)]
)
def test_front_sensor_buckets(col, dist, reading):
    rows = ["." * 20 for _ in range(20)]
    rows[10] = "." * col + "#" + "." * (19 - col)  # a 10 px obstacle cell east of the start
    env = SweepFieldEnv(layout=field(rows))
    obs, info = env.reset(seed=0)
    assert info["distances"][0] == pytest.approx(dist)
    assert decode_obs(obs).front == reading


def footprint_hits(cx: int, cy: int, x0: int, x1: int, y0: int, y1: int) -> bool:
    return any(x0 <= x <= x1 and y0 <= y <= y1 for x, y in disk(cx, cy))


def test_diagonal_sensor_sees_the_robots_band():
    rows = ["." * 20 for _ in range(20)]
    rows[7] = "." * 13 + "#" + "." * 6  # cells rows 70-79, cols 130-139
    env = SweepFieldEnv(layout=field(rows), start_heading=1)
    _, info = env.reset(seed=0)
    # First NE lattice step at which the footprint would touch the obstacle, by brute force.
    k = next(k for k in range(1, 60) if footprint_hits(100 + k, 100 - k, 130, 139, 70, 79))
    assert k == 21
    assert info["distances"][0] == pytest.approx((k - 0.5) * math.sqrt(2), abs=1e-4)
    assert decode_obs(env._observe(0, False)[0]).front == FAR


def test_obstacle_beside_the_centre_line_is_seen_in_front():
    rows = ["." * 20 for _ in range(20)]
    rows[9] = "." * 13 + "#" + "." * 6  # cells rows 90-99: off the centre line (row 100), in the body's band
    env = SweepFieldEnv(layout=field(rows))
    _, info = env.reset(seed=0)
    k = next(k for k in range(1, 60) if footprint_hits(100 + k, 100, 130, 139, 90, 99))
    assert info["distances"][0] == pytest.approx(k - 0.5)
    assert info["distances"][0] < 30


def test_collision_with_wall_leaves_robot_in_place():
    env = open_env()
    for _ in range(8):  # columns 110 .. 180; column 189 is the last free centre
        _, reward, _, _, info = env.step(FORWARD)
        assert not info["collided"]
    assert info["position"] == (180.5, 100.5)
    assert info["distances"][0] == 9.5
    assert decode_obs(env._observe(0, False)[0]).front == CLOSE
    cov = info["coverage"]
    _, reward, _, _, info = env.step(FORWARD)
    assert info["collided"] and info["position"] == (180.5, 100.5)
    assert reward == -1.0 and info["coverage"] == cov and info["coverage_gain"] == 0.0


def test_rewards_fresh_partial_and_fully_swept():
    env = open_env()
    w = env.layout.working_area
    _, r1, _, _, i1 = env.step(FORWARD)  # fresh field: the whole axis crescent
    assert r1 == pytest.approx(2 * 190 / 216 - 1)
    assert i1["coverage_gain"] == pytest.approx(190 / w)
    env.step(ROTATE_LEFT)
    _, r_rot, _, _, _ = env.step(ROTATE_LEFT)
    assert r_rot == -1.0  # a rotation sweeps nothing
    _, r2, _, _, _ = env.step(FORWARD)  # north from (110, 100): partly over the start footprint
    gain = len(disk(110, 90) - disk(100, 100) - disk(110, 100))
    assert 0 < gain < 190
    assert r2 == pytest.approx(2 * gain / 216 - 1)
    for _ in range(4):
        env.step(ROTATE_LEFT)  # face south
    _, r3, _, _, i3 = env.step(FORWARD)  # back onto swept cells
    assert r3 == -1.0 and i3["coverage_gain"] == 0.0


def test_coverage_starts_with_the_start_footprint():
    env = open_env()
    _, info = env.reset(seed=0)
    assert info["coverage"] == pytest.approx(317 / env.layout.working_area)
    target = math.ceil(0.8 * env.layout.working_area)
    assert info["lower_bound_steps"] == math.ceil((target - 317) / 216)


@pytest.mark.parametrize("extra", [0, 1])
def test_termination_exactly_at_goal(extra):
    base = SweepFieldEnv(layout=field(["." * 20] * 20))
    w = base.layout.working_area
    goal = (317 + 190 + extra) / w  # reached after one forward step (extra=0) or two (extra=1)
    env = open_env(coverage_goal=goal)
    _, _, term1, _, info1 = env.step(FORWARD)
    assert term1 == (extra == 0)
    assert (info1["coverage"] >= goal) == term1
    if extra:
        _, _, term2, _, info2 = env.step(FORWARD)
        assert term2 and info2["coverage"] >= goal


def front_fraction() -> float:
    """S'_t facing north at (110, 100) after sweeping (100, 100) and (110, 100)."""
    cres = disk(110, 90) - disk(110, 100)
    return len(cres & disk(100, 100)) / len(cres)


@pytest.mark.parametrize("theta", [0.0, 0.5, 1.0, "f", "f+"])
def test_front_swept_and_alpha(theta):
    f = front_fraction()
    assert 0.0 < f < 0.5  # a partly swept front field
    th = {"f": f, "f+": f + 1e-6}.get(theta, theta)
    env = open_env(theta=th)
    env.step(FORWARD)
    env.step(ROTATE_LEFT)
    obs, _, _, _, info = env.step(ROTATE_LEFT)
    assert info["front_swept"] == pytest.approx(f)
    assert decode_obs(obs).alpha == int(f >= th)


def test_front_swept_is_one_over_swept_cells_and_zero_over_fresh():
    env = open_env()
    _, info = env.reset(seed=0)
    assert info["front_swept"] == 0.0
    env.step(FORWARD)
    for _ in range(3):
        env.step(ROTATE_LEFT)
    obs, _, _, _, info = env.step(ROTATE_LEFT)  # facing west, back over the start footprint
    assert info["front_swept"] == 1.0 and decode_obs(obs).alpha == 1


def test_front_field_outside_working_area_counts_as_swept():
    env = open_env()
    for _ in range(8):
        env.step(FORWARD)
    obs, info = env._observe(0, False)  # facing the wall: the crescent beyond is partly wall
    assert 0.0 <= info["front_swept"] <= 1.0


def test_gym_make_passes_kwargs():
    env = gym.make("SweepField-v0", layout=field(["." * 20] * 20), theta=0.5)
    assert env.unwrapped.config.theta == 0.5 and env.unwrapped.config.field_size == 200
    assert env.spec.max_episode_steps == sweep_env.MAX_EPISODE_STEPS
