"""Geometry by hand: moves, Delta S_max, rewards, sensors, collisions, termination, S'_t and alpha."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from helpers import disk

import sweep_env
from sweep_env import FORWARD, ROTATE_LEFT, ROTATE_RIGHT, SweepFieldEnv, decode_obs
from sweep_env.geometry import HEADING_DIRS, lattice_moves
from sweep_env.sensors import CLOSE, FAR, NONE


def field(rows: list[str]) -> str:
    return "\n".join(rows)


OPEN = field(["." * 20] * 20)  # 200 x 200 px, no obstacles


def open_env(**kw) -> SweepFieldEnv:
    env = SweepFieldEnv(layout=OPEN, **kw)
    env.reset(seed=0)
    return env


def turn_to(env: SweepFieldEnv, heading: int) -> None:
    while env.field.heading[0] != heading:
        env.step(ROTATE_LEFT)


def test_moves_footprint_and_gain_max_match_brute_force():
    assert lattice_moves(10)[:2] == ((10, 0), (7, -7))
    assert lattice_moves(20)[:2] == ((20, 0), (14, -14))
    env = open_env()
    assert len(env.layout.footprint) == len(disk(0, 0)) == 317
    axis, diag = len(disk(10, 0) - disk(0, 0)), len(disk(7, 7) - disk(0, 0))
    assert (axis, diag) == (190, 193)
    assert env.gain_max == (axis, diag) * 4  # Delta S_max of eq. (3), per heading, in cells


@pytest.mark.parametrize("heading", range(8))
def test_a_fresh_forward_move_earns_one_in_every_heading_from_any_position(heading):
    """Eq. (3): a move that overlaps nothing swept earns 1, whatever the heading or position."""
    rng = np.random.default_rng(heading)
    for _ in range(6):
        env = SweepFieldEnv(layout=field(["." * 40] * 40), start_heading=heading)
        env.reset(seed=0)
        # Wander to a random reachable position (the moves keep the centre on the lattice), then
        # clear the swept map so the move ahead is on fresh ground.
        for a in rng.integers(0, 3, size=int(rng.integers(0, 60))):
            env.step(int(a))
        turn_to(env, heading)
        dx, dy = HEADING_DIRS[heading]
        x, y = env.field.x[0], env.field.y[0]
        assert x % 1 == 0.5 and y % 1 == 0.5  # on a cell centre
        env.field.state[env.field.state == 2] = 1
        env.field.sweep(env.field.cell[0])  # only the footprint where the robot stands is swept
        _, reward, _, _, info = env.step(FORWARD)
        if info["collided"]:
            assert reward == -1.0
            continue
        move = lattice_moves(10)[heading]
        assert tuple(info["position"]) == (x + move[0], y + move[1])
        assert info["gain_cells"] == info["gain_max"] == env.gain_max[heading]
        assert reward == 1.0


@pytest.mark.parametrize("seed", range(3))
def test_rewards_stay_in_range_without_clamping(seed):
    env = SweepFieldEnv(field_size=200, n_obstacles=4, obstacle_size=(15, 40))
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    for a in rng.integers(0, 3, size=3000):
        _, reward, term, _, info = env.step(int(a))
        assert info["gain_cells"] <= info["gain_max"]
        assert reward == 2 * info["gain_cells"] / info["gain_max"] - 1  # eq. (3) from info, exactly
        assert -1.0 <= reward <= 1.0
        if term:
            break


def test_distances_to_walls_in_open_field():
    env = open_env()
    obs, info = env.reset(seed=0)
    assert tuple(info["position"]) == (100.5, 100.5)
    # Start cell (100, 100); first wall cell east at column 200: (100 - 0.5) - radius 10.
    assert tuple(info["distances"]) == (89.5, 90.5, 89.5)  # front east, left north, right south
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
    assert info["distances"][0] == pytest.approx((k - 0.5) * math.sqrt(2))
    assert decode_obs(env._observe(0, 190, False)[0]).front == FAR


def test_obstacle_beside_the_centre_line_is_seen_in_front():
    rows = ["." * 20 for _ in range(20)]
    rows[9] = "." * 13 + "#" + "." * 6  # cells rows 90-99: off the centre line (row 100), in the body's band
    env = SweepFieldEnv(layout=field(rows))
    _, info = env.reset(seed=0)
    k = next(k for k in range(1, 60) if footprint_hits(100 + k, 100, 130, 139, 90, 99))
    assert info["distances"][0] == pytest.approx(k - 0.5)
    assert info["distances"][0] < 30


def test_centre_ray_sensor_misses_what_the_band_sees():
    rows = ["." * 20 for _ in range(20)]
    rows[9] = "." * 13 + "#" + "." * 6  # off the centre line
    band = SweepFieldEnv(layout=field(rows))
    ray = SweepFieldEnv(layout=field(rows), sensor_model="ray")
    _, ib = band.reset(seed=0)
    _, ir = ray.reset(seed=0)
    assert ib["distances"][0] < 30
    assert ir["distances"][0] == pytest.approx(89.5)  # the centre line reaches the east wall
    # On the centre line, the ray reading is the distance from the robot's edge to the obstacle cell.
    rows[10] = "." * 15 + "#" + "." * 4  # cells 150-159 on row 100: edge at 110.5, obstacle at 150
    _, ir = SweepFieldEnv(layout=field(rows), sensor_model="ray").reset(seed=0)
    assert ir["distances"][0] == pytest.approx(150 - 100.5 - 10)


def test_collision_with_wall_leaves_robot_in_place():
    env = open_env()
    for _ in range(8):  # columns 110 .. 180; column 189 is the last free centre
        _, reward, _, _, info = env.step(FORWARD)
        assert not info["collided"]
    assert tuple(info["position"]) == (180.5, 100.5)
    assert info["distances"][0] == 9.5
    assert decode_obs(env._observe(0, 190, False)[0]).front == CLOSE
    cov = info["coverage"]
    _, reward, _, _, info = env.step(FORWARD)
    assert info["collided"] and tuple(info["position"]) == (180.5, 100.5)
    assert reward == -1.0 and info["coverage"] == cov and info["coverage_gain"] == 0.0


def wall_or_obstacle_ahead(heading: int, obstacle: bool) -> SweepFieldEnv:
    """An env whose robot faces, ``heading``-wards, a wall or an obstacle its next forward move would hit."""
    grid = np.zeros((200, 200), dtype=bool)
    if obstacle:  # one pixel just inside the footprint after the move
        (mx, my), (dx, dy) = lattice_moves(10)[heading], HEADING_DIRS[heading]
        reach = 7 if dx and dy else 10
        grid[100 + my + reach * dy, 100 + mx + reach * dx] = True
    env = SweepFieldEnv(layout=grid, layout_cell_size=1, start_heading=heading)
    env.reset(seed=0)
    if not obstacle:  # drive to the wall
        while not env.step(FORWARD)[4]["collided"]:
            pass
    return env


@pytest.mark.parametrize("obstacle", [True, False], ids=["obstacle", "wall"])
@pytest.mark.parametrize("heading", range(8))
def test_alpha_is_one_facing_a_blocked_move(heading, obstacle):
    """A blocked forward move sweeps nothing: its front field counts as swept, S'_t = 1, alpha = 1."""
    env = wall_or_obstacle_ahead(heading, obstacle)
    obs, info = env._observe(0, 190, False)
    assert info["front_swept"] == 1.0 and decode_obs(obs).alpha == 1
    cov = info["coverage"]
    obs, reward, _, _, info = env.step(FORWARD)  # really blocked
    assert info["collided"] and reward == -1.0 and info["coverage"] == cov
    assert info["front_swept"] == 1.0 and decode_obs(obs).alpha == 1


def test_rewards_fresh_partial_and_fully_swept():
    env = open_env()
    w = env.layout.working_area
    _, r1, _, _, i1 = env.step(FORWARD)  # fresh field: the whole axis crescent
    assert r1 == 1.0 and i1["coverage_gain"] == pytest.approx(190 / w)
    env.step(ROTATE_LEFT)
    _, r_rot, _, _, _ = env.step(ROTATE_LEFT)
    assert r_rot == -1.0  # a rotation sweeps nothing
    _, r2, _, _, _ = env.step(FORWARD)  # north from (110, 100): partly over the start footprint
    gain = len(disk(110, 90) - disk(100, 100) - disk(110, 100))
    assert 0 < gain < 190
    assert r2 == pytest.approx(2 * gain / 190 - 1)
    env.step(ROTATE_RIGHT)  # north-east, from (110, 90) to (117, 83): partly fresh
    _, r3, _, _, _ = env.step(FORWARD)
    gain3 = len(disk(117, 83) - disk(100, 100) - disk(110, 100) - disk(110, 90))
    assert r3 == pytest.approx(2 * gain3 / 193 - 1)
    for _ in range(4):
        env.step(ROTATE_LEFT)  # face south-west
    _, r4, _, _, i4 = env.step(FORWARD)  # back onto swept cells
    assert r4 == -1.0 and i4["coverage_gain"] == 0.0


def test_coverage_starts_with_the_start_footprint():
    env = open_env()
    _, info = env.reset(seed=0)
    assert info["coverage"] == pytest.approx(317 / env.layout.working_area)
    target = math.ceil(0.8 * env.layout.working_area)
    assert info["lower_bound_steps"] == math.ceil((target - 317) / 193)


@pytest.mark.parametrize("extra", [0, 1])
def test_termination_exactly_at_goal(extra):
    base = SweepFieldEnv(layout=OPEN)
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


def test_front_field_readings_by_brute_force():
    """The three readings of 'the field where the agent would sweep when it moves forward'."""
    swept = disk(100, 100) | disk(110, 100)
    footprint = disk(110, 90)
    # 'strip': the band the footprint covers moving north 1..60 cells, beyond the current footprint.
    strip = set().union(*(disk(110, 100 - k) for k in range(1, 61))) - disk(110, 100)
    for mode, cells in (("crescent", footprint - disk(110, 100)), ("footprint", footprint), ("strip", strip)):
        env = open_env(front_field=mode)
        env.step(FORWARD)
        env.step(ROTATE_LEFT)
        _, _, _, _, info = env.step(ROTATE_LEFT)
        assert info["front_swept"] == pytest.approx(len(cells & swept) / len(cells)), mode


def test_strip_ends_at_the_first_obstacle():
    rows = ["." * 20 for _ in range(20)]
    rows[10] = "." * 13 + "#" + "." * 6  # cells 130-139 on the centre row: the band meets it after k = 20 steps
    env = SweepFieldEnv(layout=field(rows), front_field="strip")
    _, info = env.reset(seed=0)
    strip = set().union(*(disk(100 + k, 100) for k in range(1, 20))) - disk(100, 100)
    assert info["front_swept"] == 0.0
    env.field.state[env.field.state == 2] = 1  # nothing swept but: mark one strip cell swept
    x, y = max(strip)
    env.field.state[env.layout.flat(y + env.layout.pad, x + env.layout.pad)] = 2
    assert env.front_swept() == pytest.approx(1 / len(strip))


def test_front_swept_is_one_over_swept_cells_and_zero_over_fresh():
    env = open_env()
    _, info = env.reset(seed=0)
    assert info["front_swept"] == 0.0
    env.step(FORWARD)
    for _ in range(3):
        env.step(ROTATE_LEFT)
    obs, _, _, _, info = env.step(ROTATE_LEFT)  # facing west, back over the start footprint
    assert info["front_swept"] == 1.0 and decode_obs(obs).alpha == 1


def test_motion_noise_decides_alpha_on_the_noise_free_move():
    env = SweepFieldEnv(layout=OPEN, motion_noise=(2.0, 10.0))
    env.reset(seed=0)
    for _ in range(3):
        _, _, _, _, info = env.step(FORWARD)
    assert info["position"][0] % 1 != 0.5 or info["position"][1] % 1 != 0.5  # off the lattice now
    assert 0.0 <= info["front_swept"] <= 1.0


def test_gym_make_passes_kwargs():
    env = gym.make("SweepField-v0", layout=OPEN, theta=0.5)
    assert env.unwrapped.config.theta == 0.5 and env.unwrapped.config.field_size == 200
    assert env.spec.max_episode_steps == sweep_env.MAX_EPISODE_STEPS


def test_fast_layout_tables_equal_the_plain_computations():
    """The layout's shortcuts (painted grown rectangles, Euler-number reach, windowed rays) change no table."""
    from sweep_env import layout as L
    from sweep_env.config import SweepConfig
    from sweep_env.geometry import dilate, flood_fill, ray_steps

    rng = np.random.default_rng(0)
    configs = [SweepConfig(), SweepConfig(n_obstacles=30, obstacle_size=(10, 60)), SweepConfig(field_size=200)]
    for k in range(60):
        cfg = configs[k % 3]
        grid, rects = L.random_obstacles(rng, cfg)
        try:
            lay = L.Layout(grid, cfg, rects)
        except L.LayoutError:
            continue
        r = cfg.robot_radius
        cfree = ~dilate(lay.blocked, r)
        cfree[: r + 1] = cfree[-r - 1 :] = False
        cfree[:, : r + 1] = cfree[:, -r - 1 :] = False
        assert np.array_equal(cfree, lay.cfree)
        reach = flood_fill(cfree, lay.start)
        assert np.array_equal(reach, lay.reach)
        assert np.array_equal(dilate(np.pad(reach, r), r)[r:-r, r:-r], lay.working)
        steps = np.minimum(ray_steps(~cfree), L.STEP_CAP).reshape(8, *lay.shape)  # readings capped at 255 steps
        inside = reach  # the cells a robot can stand on
        assert all(np.array_equal(steps[h][inside], lay.band_steps.reshape(8, *lay.shape)[h][inside]) for h in range(8))
        assert lay.band_steps.dtype == np.uint8


def test_dilate_matches_brute_force():
    from sweep_env.geometry import dilate, disk_offsets

    rng = np.random.default_rng(1)
    m = rng.random((40, 50)) < 0.02
    got = dilate(m, 5)
    want = np.zeros_like(m)
    for y, x in zip(*np.nonzero(m), strict=True):
        for dx, dy in disk_offsets(5):
            if 0 <= y + dy < 40 and 0 <= x + dx < 50:
                want[y + dy, x + dx] = True
    assert np.array_equal(got, want)


def test_ray_steps_match_brute_force():
    from sweep_env.geometry import ray_steps

    rng = np.random.default_rng(2)
    b = rng.random((37, 45)) < 0.1
    b[:2] = b[-2:] = True
    b[:, :2] = b[:, -2:] = True
    k = ray_steps(b)
    for h, (dx, dy) in enumerate(HEADING_DIRS):
        for y in range(2, 35):
            for x in range(2, 43):
                n = 1
                while not b[y + n * dy, x + n * dx]:
                    n += 1
                assert k[h, y * 45 + x] == n
