"""Layouts as sets: the train and test splits, seed lists, a layout chosen per episode, its id in info, the cache."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import data_equivalence

import sweep_env
from sweep_env import TEST_LAYOUT_SEEDS, SweepFieldEnv, geometry
from sweep_env.config import TRAIN_SEEDS
from sweep_env.layout import CUSTOM_LAYOUT, LAYOUT_CACHE, _LayoutCache, seeded_layout
from sweep_env.vector import SweepFieldVectorEnv

TINY = {"field_size": 120, "n_obstacles": 2, "obstacle_size": (15, 25)}


def test_the_splits_never_meet_and_the_test_split_is_fixed():
    assert len(TEST_LAYOUT_SEEDS) >= 100 and len(set(TEST_LAYOUT_SEEDS)) == len(TEST_LAYOUT_SEEDS)
    assert min(TEST_LAYOUT_SEEDS) >= TRAIN_SEEDS  # the train split is [0, 2**31)
    assert TEST_LAYOUT_SEEDS[:3] == (2**31, 2**31 + 1, 2**31 + 2)
    train, test = SweepFieldEnv(**TINY), SweepFieldEnv(layout_split="test", **TINY)
    drawn_train = {train.reset(seed=s)[1]["layout_seed"] for s in range(60)}
    drawn_test = {test.reset(seed=s)[1]["layout_seed"] for s in range(60)}
    assert all(0 <= k < TRAIN_SEEDS for k in drawn_train) and len(drawn_train) == 60
    assert drawn_test <= set(TEST_LAYOUT_SEEDS) and len(drawn_test) > 30
    assert not set(range(10)) & drawn_train  # the trial fields 0-9 are not drawn by chance


def test_the_same_layout_seed_gives_the_same_layout_everywhere():
    pinned = SweepFieldEnv(layout_seed=42, **TINY)
    free = SweepFieldEnv(**TINY)
    _, info = free.reset(seed=0, options={"layout_seed": 42})
    _, pinfo = pinned.reset(seed=7)
    assert info["layout_seed"] == pinfo["layout_seed"] == 42 and info["layout_family"] == "rects"
    assert (free.layout.obstacles == pinned.layout.obstacles).all()
    assert free.layout is pinned.layout  # built once: the cache
    # And again after other layouts.
    free.reset(seed=1)
    free.reset(options={"layout_seed": 42})
    assert (free.layout.obstacles == pinned.layout.obstacles).all()


def test_reset_seeds_give_the_same_layouts_bit_for_bit():
    a, b = SweepFieldEnv(**TINY), SweepFieldEnv(**TINY)
    for s in range(5):
        assert data_equivalence(a.reset(seed=s), b.reset(seed=s), exact=True)
    assert data_equivalence(a.reset(), b.reset(), exact=True)  # the next draw of the same generator


def test_a_seed_list_and_procgen_ranges():
    env = SweepFieldEnv(layout_seeds=[5, 9, 11], **TINY)
    seen = [env.reset(seed=s)[1]["layout_seed"] for s in range(40)]
    assert set(seen) == {5, 9, 11}
    env = SweepFieldEnv(num_layouts=4, start_layout=100, **TINY)
    assert env.config.layout_pool == range(100, 104)
    assert {env.reset(seed=s)[1]["layout_seed"] for s in range(40)} == {100, 101, 102, 103}


def test_info_carries_the_layout_on_every_step_in_every_env():
    env = SweepFieldEnv(layout_seeds=[3, 4], **TINY)
    _, info = env.reset(seed=0)
    k = info["layout_seed"]
    for a in np.random.default_rng(0).integers(0, 3, 20):
        assert env.step(int(a))[-1]["layout_seed"] == k
    custom = SweepFieldEnv(layout="\n".join(["." * 12] * 12))
    _, info = custom.reset(seed=0)
    assert info["layout_seed"] == CUSTOM_LAYOUT and info["layout_family"] == "custom"
    envs = gym.make_vec("SweepField-v0", num_envs=3, **TINY)
    _, info = envs.reset(seed=0, options={"layout_seed": [7, 8, 7]})
    assert list(info["layout_seed"]) == [7, 8, 7] and list(info["layout_family"]) == ["rects"] * 3
    *_, info = envs.step(np.zeros(3, dtype=np.int64))
    assert list(info["layout_seed"]) == [7, 8, 7]
    pytest.importorskip("pettingzoo")
    team = sweep_env.parallel_env(2, **TINY)
    _, infos = team.reset(seed=0, options={"layout_seed": 13})
    assert all(i["layout_seed"] == 13 for i in infos.values())
    _, _, _, _, infos = team.step({a: 1 for a in team.agents})
    assert all(i["layout_seed"] == 13 for i in infos.values())


def test_a_vector_env_over_a_seed_list_equals_single_envs_and_copies_no_tables():
    kwargs = {**TINY, "layout_seeds": (3, 5, 7), "max_episode_steps": 40}
    sync = gym.make_vec("SweepField-v0", num_envs=4, vectorization_mode="sync", **kwargs)
    native = gym.make_vec("SweepField-v0", num_envs=4, **kwargs)
    assert data_equivalence(sync.reset(seed=0), native.reset(seed=0), exact=True)
    env = native.unwrapped
    rng = np.random.default_rng(0)
    for t in range(400):
        a = rng.integers(0, 3, 4)
        assert data_equivalence(sync.step(a), native.step(a), exact=True), t
        if t == 100:  # by now every layout of the set has been used and holds a slot
            held = dict(env.slot_of)
            assert len(held) == 3
    assert env.slot_of == held  # resets over the set found their tables in place


def test_reset_options_are_checked():
    with pytest.raises(ValueError, match="unknown key"):
        SweepFieldEnv(**TINY).reset(options={"layout": 3})
    with pytest.raises(ValueError, match="pinned"):
        SweepFieldEnv(layout_seed=1, **TINY).reset(options={"layout_seed": 3})
    with pytest.raises(ValueError, match="layout_seed must be an integer"):
        SweepFieldEnv(**TINY).reset(options={"layout_seed": -1})
    with pytest.raises(ValueError, match="a sequence of 2"):
        SweepFieldVectorEnv(num_envs=2, **TINY).reset(options={"layout_seed": [1, 2, 3]})
    for bad, msg in [
        ({"layout_seeds": []}, "non-empty"),
        ({"layout_seeds": [1, -2]}, r"layout_seeds\[1\]"),
        ({"num_layouts": 0}, "num_layouts"),
        ({"start_layout": 5}, "start_layout needs num_layouts"),
        ({"layout_split": "val"}, "layout_split"),
        ({"layout_seed": 1, "layout_seeds": [2]}, "cannot be combined"),
        ({"layout_seeds": [1], "layout_split": "test"}, r"layout_seeds\[0\]=1 lies in the train split"),
    ]:
        with pytest.raises(ValueError, match=msg):
            SweepFieldEnv(**TINY, **bad)


def test_an_env_with_a_split_refuses_the_other_splits_seeds_in_every_path():
    test_seed, train_seed = sweep_env.TEST_LAYOUT_SEEDS[0], 7
    for split, bad, good in (("test", train_seed, test_seed), ("train", test_seed, train_seed)):
        other = "train" if split == "test" else "test"
        msg = f"lies in the {other} split, but layout_split='{split}'"
        for kwargs in ({"layout_seed": bad}, {"layout_seeds": [good, bad]}):
            with pytest.raises(ValueError, match=msg):
                SweepFieldEnv(layout_split=split, **TINY, **kwargs)
        for env in (SweepFieldEnv(layout_split=split, **TINY), SweepFieldVectorEnv(2, layout_split=split, **TINY)):
            with pytest.raises(ValueError, match="reset options: layout_seed=.* " + msg):
                env.reset(options={"layout_seed": bad})
            env.reset(options={"layout_seed": good})  # its own split's seed is fine
        assert SweepFieldEnv(layout_split=split, layout_seed=good, **TINY).reset()[1]["layout_seed"] == good
    with pytest.raises(ValueError, match="lies in neither split"):
        SweepFieldEnv(layout_split="test", layout_seed=2**40, **TINY)
    with pytest.raises(ValueError, match="num_layouts takes the first seeds of the train split"):
        SweepFieldEnv(layout_split="test", num_layouts=10, **TINY)
    # Without a split an env may be pinned to any seed, as the protocols' evaluation envs are.
    assert SweepFieldEnv(layout_seed=test_seed, **TINY).reset()[1]["layout_seed"] == test_seed


def test_the_cache_is_bounded_and_least_recently_used_first_out():
    cfg = sweep_env.SweepConfig(**TINY)
    one = seeded_layout(cfg, 1).nbytes
    cache = _LayoutCache(int(2.5 * one))
    a, b = cache.get(cfg, 1), cache.get(cfg, 2)
    assert cache.get(cfg, 1) is a  # 1 is now the most recent
    cache.get(cfg, 3)  # over budget: 2 goes
    assert len(cache.items) == 2 and cache.bytes <= cache.max_bytes
    assert cache.get(cfg, 1) is a and cache.get(cfg, 2) is not b
    assert LAYOUT_CACHE.bytes <= LAYOUT_CACHE.max_bytes


FAMILIES = ("rooms", "corridors", "clutter", "floorplans")


@pytest.mark.parametrize("family", FAMILIES)
def test_each_family_is_seeded_reachable_and_in_the_working_range_of_rects(family):
    from sweep_env.layout import make_layout

    cfg = sweep_env.SweepConfig(layout_family=family)
    seeds = [*range(8), *TEST_LAYOUT_SEEDS[:4]]
    grids = []
    for s in seeds:
        lay = make_layout(cfg, np.random.default_rng(s))  # redrawn until reachable and the goal can be met
        again = make_layout(cfg, np.random.default_rng(s))
        assert (lay.obstacles == again.obstacles).all()  # the same seed, the same layout
        fs = cfg.field_size
        assert lay.cfree[lay.start] and 0.6 <= lay.working_area / fs**2 <= 0.95  # rects: 0.72-0.89
        grids.append(lay.obstacles)
    assert len({g.tobytes() for g in grids}) >= len(seeds) - 2  # seeds give different layouts


def test_no_room_is_behind_a_slot_the_robot_barely_fits():
    # Furniture one robot diameter in front of a door (held-out rooms layouts 7, 17 and 49 of revision 1) or cut
    # around the start (99) left the way on a slot a pixel or two wider than the robot, which only one offset
    # of its moves threads. With aprons two diameters deep and no box at the start, a robot 2 px wider on each
    # side still reaches nearly all of the field.
    import dataclasses

    from sweep_env.layout import Layout

    cfg = sweep_env.SweepConfig(layout_family="rooms")
    wider = dataclasses.replace(cfg, robot_radius=cfg.robot_radius + 2)
    for i in (7, 17, 49, 99, *range(8)):
        lay = seeded_layout(cfg, TEST_LAYOUT_SEEDS[i])
        assert Layout(lay.obstacles, wider).working_area > 0.9 * lay.working_area, i


def test_no_family_draws_a_region_behind_a_gap_the_robot_only_just_fits():
    # Revision 2's held-out clutter layouts 31 and 38 hid a sixth of the field behind a diagonal strip of free
    # centres 3-4 px wide between two chairs, which neither planner found in 20 000 steps; floorplans' 66 a room
    # behind a box; clutter's 13 boxed a robot 2 px wider in at the start. Such draws are now redrawn: a robot
    # 2 px wider sweeps 90 % of the working field.
    import dataclasses

    from sweep_env.families import family_obstacles
    from sweep_env.layout import Layout

    for family, i in (("clutter", 31), ("clutter", 38), ("clutter", 13), ("floorplans", 66)):
        cfg = sweep_env.SweepConfig(layout_family=family)
        first = Layout(family_obstacles(cfg, np.random.default_rng(TEST_LAYOUT_SEEDS[i])), cfg)
        assert first.wider_share(2) < 0.9, (family, i)  # the first draw, kept by revision 2
        lay = seeded_layout(cfg, TEST_LAYOUT_SEEDS[i])
        assert lay.wider_share(2) >= 0.9
        wider = dataclasses.replace(cfg, robot_radius=cfg.robot_radius + 2)  # the same share, measured apart
        assert Layout(lay.obstacles, wider).working_area >= 0.9 * lay.working_area
    # A slot 1 px wider than the robot into a room: the robot sweeps the room, a wider one does not.
    cfg = sweep_env.SweepConfig(field_size=120, n_obstacles=0)
    grid = np.zeros((120, 120), dtype=bool)
    grid[:, 80:84] = True
    grid[50:71, 80:84] = False  # 21 px: one more than the robot's diameter
    lay = Layout(grid, cfg)
    assert lay.working[:, 90 + lay.pad].any() and lay.wider_share(2) < 0.75
    assert lay.wider_share(0) == 1.0
    assert 0.99 < Layout(np.zeros((120, 120), dtype=bool), cfg).wider_share(2) < 1  # only the corners it misses
    with pytest.raises(ValueError, match=r"extra must be an integer \[0, 120\], got -1"):
        lay.wider_share(-1)
    # The rule is the generated families': a custom map and the paper's rects keep theirs (rects layout 30 has
    # the wider robot boxed in at the start).
    assert SweepFieldEnv(layout=grid, layout_cell_size=1).reset(seed=0)[1]["layout_seed"] == CUSTOM_LAYOUT
    assert seeded_layout(sweep_env.SweepConfig(), 30).wider_share(2) == 0.0


def test_the_goal_check_moves_as_the_robot_does():
    # Held-out clutter layout 41's first draw put chair legs between the start's free neighbours: every move
    # from the start was blocked, while the end points of each move were free. The check now takes the
    # dynamics' move rule, so that draw is refused and the seed gives a layout the robot can sweep.
    from sweep_env.families import family_obstacles
    from sweep_env.layout import Layout, LayoutError

    cfg = sweep_env.SweepConfig(layout_family="clutter")
    first = Layout(family_obstacles(cfg, np.random.default_rng(TEST_LAYOUT_SEEDS[41])), cfg)
    ends_free = geometry.lattice_reach(first.reach, first.start, list(geometry.lattice_moves(cfg.step_length)))
    assert ends_free.sum() > 1000  # the end points alone reach far
    with pytest.raises(LayoutError, match="out of reach"):
        first.check_goal(cfg)
    env = SweepFieldEnv(layout_seed=TEST_LAYOUT_SEEDS[41], layout_family="clutter")
    env.reset(seed=0)
    moved = 0
    for _ in range(8):  # a forward move along each heading, turning left between them
        moved += not env.step(0)[4]["collided"]
        env.step(1)
    assert moved > 0


@pytest.mark.parametrize("family", FAMILIES)
def test_each_family_works_in_every_mode_the_vector_env_and_a_team(family):
    for mode in ("discrete", "features", "egocentric"):
        kwargs = {"layout_family": family, "obs_mode": mode, "max_episode_steps": 30}
        sync = gym.make_vec("SweepField-v0", num_envs=2, vectorization_mode="sync", **kwargs)
        native = gym.make_vec("SweepField-v0", num_envs=2, **kwargs)
        out = sync.reset(seed=1)
        assert data_equivalence(out, native.reset(seed=1), exact=True)
        assert list(out[1]["layout_family"]) == [family] * 2
        for a in np.random.default_rng(0).integers(0, 3, (40, 2)):
            assert data_equivalence(sync.step(a), native.step(a), exact=True)
    pytest.importorskip("pettingzoo")
    team = sweep_env.parallel_env(3, layout_family=family)
    _, infos = team.reset(seed=0)
    assert all(i["layout_family"] == family for i in infos.values())
    for _ in range(30):
        team.step({a: 0 for a in team.agents})


def test_the_family_presets_and_the_floorplans():
    from sweep_env.floorplans import PLANS, plan_grid

    for family in FAMILIES:
        env = gym.make(f"SweepField-{family.capitalize()}-v0")
        assert env.unwrapped.config.layout_family == family
        assert env.reset(seed=0)[1]["layout_family"] == family
    assert len(PLANS) >= 4
    for name in PLANS:
        cells = plan_grid(name, 40)
        assert cells.shape == (40, 40) and not cells[18:23, 18:23].any()  # the start is free
    cfg = sweep_env.SweepConfig(layout_family="floorplans")
    from sweep_env.families import floorplans

    drawn = {floorplans(np.random.default_rng(s), cfg).tobytes() for s in range(80)}
    assert len(drawn) >= 4 * 4  # each plan reflected and rotated
    with pytest.raises(ValueError, match="layout_family must be one of"):
        SweepFieldEnv(layout_family="caves")
    with pytest.raises(ValueError, match="layout_family cannot be combined with layout"):
        SweepFieldEnv(layout_family="rooms", layout="\n".join(["." * 12] * 12))
    room = gym.make("SweepField-Rooms-v0", layout="\n".join(["." * 12] * 12))  # a custom map replaces the family
    assert room.unwrapped.config.layout_family == "rects" and room.reset(seed=0)[1]["layout_family"] == "custom"
