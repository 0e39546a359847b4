"""The on-line planners: they complete, their map holds only what they could sense, they survive noise."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from baselines.planners import BAStar, PoseObservation, SpiralSTC
from lcrs_agent import Policy, run_episode
from sweep_env import geometry
from sweep_env.runner import episode_seed


def room_and_corridor() -> str:
    """300 px: a room behind a 30 px door (the robot is 20 px wide), a dead-end corridor, two blocks."""
    g = np.zeros((30, 30), dtype=bool)
    g[2, 2:13] = g[12, 2:13] = True
    g[2:13, 2] = g[2:13, 12] = True  # the room, cells 3-11
    g[12, 6:9] = False  # its door
    g[18, 14:30] = g[22, 14:30] = True  # the corridor, rows 19-21, closed by the east wall
    g[5:9, 20:24] = True
    g[25:28, 4:9] = True
    return "\n".join("".join("#" if c else "." for c in row) for row in g)


PLANNERS = [BAStar, SpiralSTC]


def run(cls, seed: int = 0, **env_kwargs):
    env = PoseObservation(gym.make("SweepField-v0", max_episode_steps=20_000, **env_kwargs))
    planner = cls(seed=seed)
    assert isinstance(planner, Policy)
    return env, planner, run_episode(env, planner, seed=seed)


@pytest.mark.parametrize("cls", PLANNERS)
@pytest.mark.parametrize("layout_seed", [0, 1, 2])
def test_planners_complete_random_layouts(cls, layout_seed):
    env, planner, res = run(cls, layout_seed=layout_seed)
    assert res.terminated and res.coverage >= 0.8
    # Far better than a random walk (about 25 x the lower bound here), with few bumps.
    assert res.steps < 5 * res.lower_bound_steps
    assert res.blocked < 0.1 * res.steps


@pytest.mark.parametrize("cls", PLANNERS)
def test_planners_go_through_a_narrow_door_and_into_a_dead_end(cls):
    env, planner, res = run(cls, layout=room_and_corridor())
    assert res.terminated and res.coverage >= 0.8
    swept = env.unwrapped.swept_mask
    assert swept[30:120, 30:120].mean() > 0.5  # the room behind the door
    env, planner, res = run(cls, layout=room_and_corridor(), coverage_goal=0.85)
    assert res.terminated
    assert env.unwrapped.swept_mask[190:220, 140:300].mean() > 0.5  # the dead-end corridor


@pytest.mark.parametrize("cls", PLANNERS)
def test_the_map_holds_only_what_the_planner_could_sense(cls):
    env = PoseObservation(gym.make("SweepField-v0", layout_seed=3, max_episode_steps=20_000))
    planner = cls(seed=0)
    obs, _ = env.reset(seed=0)
    planner.begin_episode(obs)
    done = False
    while not done:
        obs, _, term, trunc, _ = env.step(planner.act(obs))
        done = term or trunc
    planner.act(obs)  # let it see where the last move put it
    lay = env.unwrapped.layout
    m = planner.map
    ox, oy = planner.origin
    # Planner coordinates -> padded field cells.
    ys, xs = np.nonzero(m.known)
    fy, fx = ys - m.off + oy + lay.pad, xs - m.off + ox + lay.pad
    inside = (fy >= 0) & (fy < lay.shape[0]) & (fx >= 0) & (fx < lay.shape[1])
    assert inside.all()
    free = m.known[ys, xs] > 0
    # What it holds as free is free: its readings and its path tell the truth, noise-free.
    assert lay.reach[fy[free], fx[free]].all()
    # Everything it holds lies within the sensors' reach (60 px) of a cell it visited.
    visited = np.zeros(lay.shape, dtype=bool)
    for x, y in planner.visited:
        visited[y + oy + lay.pad, x + ox + lay.pad] = True
    near = geometry.dilate(np.pad(visited, 61), 61)[61:-61, 61:-61]  # dilate needs room at the edges
    assert near[fy, fx].all()
    # What it holds as field is working field: the disks of its free centres.
    fy, fx = np.nonzero(m.field)
    assert lay.working[fy - m.off + oy + lay.pad, fx - m.off + ox + lay.pad].all()
    # What it holds as swept is exactly what it swept.
    sy, sx = np.nonzero(m.swept)
    own = np.zeros(lay.shape, dtype=bool)
    own[sy - m.off + oy + lay.pad, sx - m.off + ox + lay.pad] = True
    p = lay.pad
    assert np.array_equal(own[p:-p, p:-p] & lay.working[p:-p, p:-p], env.unwrapped.swept_mask)


@pytest.mark.parametrize("cls", PLANNERS)
@pytest.mark.parametrize(
    "noise", [{"motion_noise": (1.0, 5.0)}, {"sensor_noise": 5.0}, {"swept_flip_prob": 0.3}], ids=str
)
def test_planners_survive_noise(cls, noise):
    env = PoseObservation(gym.make("SweepField-v0", layout_seed=1, max_episode_steps=4000, **noise))
    res = run_episode(env, cls(seed=0), seed=0)
    assert res.steps <= 4000 and res.coverage > 0.3


def test_pose_observation_passes_the_pose_and_nothing_else():
    env = PoseObservation(gym.make("SweepField-v0", layout_seed=0))
    obs, info = env.reset(seed=0)
    assert set(obs) == {"obs", "position", "heading"}
    assert obs["obs"] == env.unwrapped._observe(0, 190, False)[0] and tuple(obs["position"]) == (200.5, 200.5)
    assert env.observation_space.contains(obs)
    obs, *_ = env.step(0)
    assert tuple(obs["position"]) == (210.5, 200.5) and obs["heading"] == 0


def test_planner_arguments_are_checked():
    with pytest.raises(ValueError, match="lane_gain must be in \\(0, 1\\]"):
        BAStar(lane_gain=0)
    with pytest.raises(ValueError, match="min_gain must be in \\(0, 1\\], got 1.5"):
        SpiralSTC(min_gain=1.5)


def test_full_width_lane_shifts_need_fewer_steps_on_the_papers_field():
    # Lanes 20 px apart (two axis steps) instead of 17 (an axis and a diagonal step): fewer lanes, no more rotations.
    steps = {}
    for shift in BAStar.LANE_SHIFTS:
        env = PoseObservation(gym.make("SweepField-v0", layout_seed=0, max_episode_steps=30_000))
        res = run_episode(env, BAStar.for_config(env.unwrapped.config, seed=0, lane_shift=shift), seed=0)
        assert res.terminated
        steps[shift] = res.steps
    assert steps["full"] < 0.95 * steps["diagonal"], steps
    assert BAStar().lane_shift == "full"
    with pytest.raises(ValueError, match="lane_shift must be one of 'diagonal', 'full', got 'wide'"):
        BAStar(lane_shift="wide")


@pytest.mark.parametrize("layout_seed", [0, 7])
def test_full_width_lanes_keep_clear_of_walls_in_corridors(layout_seed):
    # Robot-wide lanes up to every wall left slivers there that only a bump per cell sweeps: these corridor
    # layouts never reached 80 % in 8000 steps. A lane is robot-wide only where the one after it is read free.
    env = PoseObservation(
        gym.make("SweepField-v0", layout_seed=layout_seed, layout_family="corridors", max_episode_steps=8000)
    )
    policy = BAStar.for_config(env.unwrapped.config, seed=0)
    res = run_episode(env, policy, seed=0)
    assert res.terminated and res.steps < 6 * res.lower_bound_steps, (res.steps, res.lower_bound_steps)
    assert policy.backtracks < 100


def test_a_free_reading_clears_a_guessed_obstacle_and_under_motion_noise_a_bump():
    # Under motion noise a bump marked a free centre blocked for good: on layout 4 at reset seed 101 that boxed
    # BA*'s plan into a corner after 243 steps at 29 % coverage. There a bump is a guess; the move stays walled.
    from baselines.planners.robot import BUMPED, CLOSE, GUESSED, Canvas
    from sweep_env.sensors import NONE

    for slack, cleared in ((0, False), (2, True)):
        p = BAStar()
        p.map, p.pos, p.slack = Canvas(), (0, 0), slack
        kc, kf = p._limits[0]  # heading 0 (east): close within kc = 20 steps of 1 px, far within kf = 60
        assert (kc, kf) == (20, 60)
        p._read(0, CLOSE)  # something within 20 px east: the centre at 20 px is likely blocked, not surely
        o = p.map.off
        assert p.map.known[o, o + kc] == GUESSED and p.status((kc, 0)) == -1 and not p.bumped((kc, 0))
        p.map.known[o, o + 30] = BUMPED
        p.pos = (-10, 0)
        p._read(0, NONE)  # nothing within 60 px east of x = -10: a small obstacle, passed by now
        assert p.status((kc, 0)) == 1  # the reading clears the guess
        assert p.bumped((30, 0)) is not cleared and p.status((30, 0)) == (1 if cleared else -1)  # the bump: noisy


def test_an_unknown_point_counts_only_what_it_would_add_of_known_field():
    # Backtracking to unknown points along a wall, each footprint half in the wall, cost held-out rooms layout 49
    # (revision 1) hundreds of bumps: a point's gain counted pixels no free centre covers.
    from baselines.planners.robot import Canvas
    from sweep_env.sensors import NONE

    p = BAStar()
    p.map, p.pos = Canvas(), (0, 0)
    p._read(0, NONE)  # the centres 1-60 px east are free: their disks, the strip |y| <= 10, are field
    disk = len(p._fp_x)
    assert p.status((30, 0)) == 1 and p.sure_gain((30, 0)) == p.gain((30, 0)) == disk
    assert p.status((30, 15)) == 0 and 0 < p.sure_gain((30, 15)) < p.gain((30, 15)) == disk
    assert p.sure_gain((30, 40)) == 0 and p.gain((30, 40)) == disk  # beyond the strip: nothing known


@pytest.mark.parametrize(
    ("cls", "family", "index"),
    [(SpiralSTC, "rects", 18), (SpiralSTC, "corridors", 3)],
)
def test_planners_backtrack_where_their_first_plan_ends(cls, family, index):
    # Held-out layouts that Spiral-STC left below 80 % within 20,000 steps: it ran out of mega-cells on its start
    # lattice (the gaps left held no lattice point) and bounced at random until the cut.
    import sweep_env

    layout = sweep_env.TEST_LAYOUT_SEEDS[index]
    env = PoseObservation(gym.make("SweepField-v0", layout_seed=layout, layout_family=family, max_episode_steps=20_000))
    policy = cls.for_config(env.unwrapped.config, seed=0)
    res = run_episode(env, policy, seed=0)
    assert res.terminated, res.coverage
    assert policy.backtracks > 0
    if cls is SpiralSTC:
        assert policy.anchor != (0, 0)  # it went on from a new lattice


def test_ba_star_needs_at_most_twice_the_lower_bound_on_the_papers_fields():
    # The paper's field, layout seeds 0-9 (benchmarks/planner_steps.py): 2.24 x with 17 px lanes, 1.98 x now.
    ratios = []
    for seed in range(10):
        env = PoseObservation(gym.make("SweepField-v0", layout_seed=seed, max_episode_steps=30_000))
        res = run_episode(env, BAStar.for_config(env.unwrapped.config, seed=seed), seed=0)
        assert res.terminated, seed
        ratios.append(res.steps / res.lower_bound_steps)
    assert np.mean(ratios) <= 2.0, ratios


def test_backtracks_count_the_episodes_own():
    env = PoseObservation(gym.make("SweepField-v0", layout_seed=0, max_episode_steps=30_000))
    policy = BAStar.for_config(env.unwrapped.config, seed=0)
    counts = []
    for _ in range(2):
        run_episode(env, policy, seed=0)
        counts.append(policy.backtracks)
    assert counts[0] == counts[1] > 0, counts


def bare_planner() -> BAStar:
    """A BA* at (0, 0) facing east, with an empty map and no episode behind it (as begin_episode leaves it, but
    without the first readings)."""
    from baselines.planners.robot import Canvas

    p = BAStar()
    p.map, p.pos, p.heading, p.t, p.bumps = Canvas(), (0, 0), 0, 0, 0
    p.visited, p.trail, p.slack, p.recent, p.moved, p.walled = {(0, 0)}, {(0, 0)}, 0, {}, set(), {}
    return p


def drive(p: BAStar, h: int, moves_to: tuple[int, int] | None = None) -> bool:
    """Run ``p.go(h)`` with the robot already facing ``h``: it lands at ``moves_to``, or bumps if None."""
    p.heading = h
    g = p.go(h)
    assert next(g) == 0  # FORWARD
    if moves_to is not None:
        p.pos = moves_to
        p.visited.add(moves_to)
        p.trail.add(moves_to)
    with pytest.raises(StopIteration) as stop:
        next(g)
    return stop.value.value


def test_a_bump_into_a_visited_cell_walls_that_move_and_paths_go_round():
    # A move is blocked where the body touches an obstacle anywhere along it, so a thin leg between two visited
    # cells blocks the move from one to the other. Taken for another robot (retried 20 steps later), it cost
    # held-out clutter layout 87 (revision 3) its last fifth: thousands of steps of failed backtracking.
    from baselines.planners.robot import BUMPED

    p = bare_planner()
    m = p.moves
    east, north_east = m[0], (m[2][0] + m[0][0], m[2][1] + m[0][1])
    p.visited |= {east, m[2], north_east}
    p.trail |= {east, m[2], north_east}
    assert drive(p, 0) is False  # bump into the visited cell east
    assert set(p.walled) == {((0, 0), 0)} and p.recent == {} and p._mark(east) != BUMPED
    assert p.route({east}, p.visited) == [2, 0, 6]  # round the leg, not through it
    assert drive(p, 2, moves_to=m[2]) is True and ((0, 0), 2) in p.moved
    p.pos = (0, 0)
    assert drive(p, 2) is False  # the move made before is blocked now: something that moves stands there
    assert p.recent == {m[2]: p.t} and ((0, 0), 2) not in p.walled
    assert p.route({north_east}, p.visited) is None  # not through it for 20 steps, nor through the leg
    p.pos, p.recent = m[2], {}
    assert drive(p, 6) is False  # back the way it came, blocked: the move was made the other way, so a robot
    assert p.recent == {(0, 0): p.t} and (m[2], 6) not in p.walled


def test_a_bump_into_a_new_cell_walls_the_move_guesses_the_cell_and_go_never_tries_it_again():
    from baselines.planners.robot import BUMPED

    p = bare_planner()
    east = p.moves[0]
    assert drive(p, 0) is False  # bump into a cell never visited
    assert set(p.walled) == {((0, 0), 0)} and p._mark(east) == BUMPED and p.bumps == 1
    g = p.go(0)  # asked again (a lane shift may): no action, False at once
    with pytest.raises(StopIteration) as stop:
        next(g)
    assert stop.value.value is False and p.bumps == 1
    p.heading = 0
    assert next(p.go(2)) == 1  # another move from the same cell is tried: it turns first (left, to the north)


def test_backtracking_paths_take_no_walled_move():
    from baselines.planners.robot import Target

    p = bare_planner()
    east = p.moves[0]
    p.visited.add(east)
    p.trail.add(east)
    p._free(np.array([0, 10, 20]), np.array([0, 0, 0]))  # the robot, the cell east and the one beyond: read free
    fresh = [Target(p.fresh_gain, known=True)]
    assert p.backtrack(fresh) == [0, 0]  # through the visited cell east to the fresh one beyond
    p.walled[((0, 0), 0)] = p.t
    assert p.backtrack(fresh) is None  # the only way there is walled


def test_ba_star_sweeps_the_region_behind_a_leg_between_two_visited_cells():
    # Held-out clutter layout 87: cut at 72 % within 20,000 steps before moves into visited cells could be walled.
    import sweep_env

    layout = sweep_env.TEST_LAYOUT_SEEDS[87]
    env = PoseObservation(
        gym.make("SweepField-v0", layout_seed=layout, layout_family="clutter", max_episode_steps=20_000)
    )
    policy = BAStar.for_config(env.unwrapped.config, seed=layout)
    res = run_episode(env, policy, seed=0)
    assert res.terminated, res.coverage
    assert policy.walled


def test_the_fallback_bounce_turns_where_a_move_that_reads_free_is_blocked():
    # Under motion_noise a move can be blocked while the front reads free (the noisy segment crosses a cell beside
    # the lattice's). The bounce pushed on for the rest of the episode: BA* on layout 4 at motion_noise=1, 23 of
    # 100 episodes cut at 30 000 steps.
    from baselines.planners.robot import FORWARD, LEFT, Actions
    from sweep_env.sensors import FAR, NONE, encode_obs

    class Spent(BAStar):
        def plan(self) -> Actions:  # nothing to sweep: straight to the bounce
            return
            yield

    p = Spent(seed=0)
    obs = {"position": np.array([200.5, 200.5]), "heading": 0, "obs": encode_obs(FAR, NONE, NONE, 0)}
    p.begin_episode(obs)
    assert p.act(obs) == FORWARD
    assert p.act(obs) == LEFT  # it did not move: turn, though the front still reads far
    moved = {**obs, "position": np.array([210.5, 200.5])}
    p = Spent(seed=0)
    p.begin_episode(obs)
    assert [p.act(obs), p.act(moved)] == [FORWARD, FORWARD]  # it moved: on while the front reads free


def test_under_motion_noise_the_trail_allows_for_drift_and_walls_expire():
    from baselines.planners.robot import MAX_SLACK, WALL_MEMORY

    p = bare_planner()
    east = p.moves[0]
    assert drive(p, 0, moves_to=(east[0] + 2, east[1] - 1)) is True  # landed 2 px off its lattice target
    corners = {(east[0] + 2 + dx, east[1] - 1 + dy) for dx in (-2, 2) for dy in (-2, 2)}
    assert p.slack == 2 and p.trail >= corners and (east[0] + 5, east[1]) not in p.trail
    assert (east[0], east[1]) in p.trail  # a lattice move from (0, 0) ends on the trail again
    p.pos = (0, 0)
    p.heading = 2
    assert drive(p, 2) is False and ((0, 0), 2) in p.walls()
    p.t += WALL_MEMORY + 1
    assert ((0, 0), 2) not in p.walls()  # drift's bumps are forgotten: the same cell is another position later
    p.slack = 0
    assert ((0, 0), 2) in p.walls()  # noise-free, a wall is for good
    assert drive(p, 0, moves_to=(p.pos[0] + 25, 0)) and p.slack == MAX_SLACK  # a far miss counts as MAX_SLACK


@pytest.mark.parametrize("episode", [1, 2, 3])
def test_ba_star_keeps_planning_under_motion_noise_on_layout_4(episode):
    # Motion noise level 1 on layout 4: the trail of exact lattice cells fell apart (no drifted cell lies one
    # lattice move from another), backtracking found nothing and BA* bounced at random from 30 % coverage on:
    # 21 462, 20 042 and 12 920 steps in these episodes (noise-free T80 on layout 4: 1100).
    env = PoseObservation(gym.make("SweepField-v0", layout_seed=4, motion_noise=1.0, max_episode_steps=30_000))
    policy = BAStar.for_config(env.unwrapped.config, seed=4)
    res = run_episode(env, policy, seed=episode_seed(4, episode))
    assert res.terminated and res.steps < 2200 and policy.slack > 0
