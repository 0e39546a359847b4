"""The vector env's compiled kernels (sweep_env.kernels, the ``fast`` extra) against its NumPy path."""

from __future__ import annotations

import numpy as np
import pytest

from sweep_env import kernels, noise, observations
from sweep_env.vector import SweepFieldVectorEnv

needs_numba = pytest.mark.skipif(not kernels.AVAILABLE, reason="numba (the fast extra) is not installed")


FRONTIER = ("swept", "obstacle", "unknown", "frontier")


def _trajectory(backend: str, steps: int = 300, **kwargs):
    envs = SweepFieldVectorEnv(6, backend=backend, **kwargs)
    out = [envs.reset(seed=3)]
    acts = np.random.default_rng(5).integers(0, 3, size=(steps, 6))
    for a in acts:
        out.append(envs.step(a))
    return out


def _same(a, b) -> None:
    if isinstance(a, dict):
        assert a.keys() == b.keys()
        for k in a:
            _same(a[k], b[k])
    elif isinstance(a, tuple | list):
        assert len(a) == len(b)
        for x, y in zip(a, b, strict=True):
            _same(x, y)
    else:
        a, b = np.asarray(a), np.asarray(b)
        assert a.dtype == b.dtype and a.shape == b.shape
        if a.dtype == object:  # final observations: one per env (a dict in the egocentric mode), or None
            for x, y in zip(a.ravel(), b.ravel(), strict=True):
                assert (x is None) == (y is None)
                if x is not None:
                    _same(x, y)
        else:
            assert np.array_equal(a, b), (a, b)


CASES = {
    "discrete, new layouts, autoresets": {"max_episode_steps": 120},
    "features, pinned": {"obs_mode": "features", "layout_seed": 4},
    "egocentric": {"obs_mode": "egocentric", "max_episode_steps": 150},
    "egocentric, sensor noise and misreads": {"obs_mode": "egocentric", "sensor_noise": 4.0, "swept_flip_prob": 0.3},
    "egocentric, ray sensors, motion noise": {"obs_mode": "egocentric", "sensor_model": "ray", "motion_noise": 1.0},
    "egocentric, rooms, new layouts": {"obs_mode": "egocentric", "layout_family": "rooms", "max_episode_steps": 90},
    "egocentric, frontier, autoresets": {"obs_mode": "egocentric", "ego_channels": FRONTIER, "max_episode_steps": 110},
    "egocentric, frontier, noise and misreads": {
        "obs_mode": "egocentric",
        "ego_channels": FRONTIER,
        "sensor_noise": 4.0,
        "swept_flip_prob": 0.3,
        "motion_noise": 1.0,
    },
    "egocentric, frontier, ray sensors, same-step autoreset": {
        "obs_mode": "egocentric",
        "ego_channels": FRONTIER,
        "sensor_model": "ray",
        "max_episode_steps": 100,
        "autoreset_mode": "SameStep",
    },
    "noise in every mode": {"motion_noise": 1.0, "sensor_noise": 3.0, "swept_flip_prob": 0.2},
    "rooms, same-step autoreset": {"layout_family": "rooms", "max_episode_steps": 100, "autoreset_mode": "SameStep"},
    "a large field": {"field_size": 800, "max_episode_steps": 200},
    "ray sensors, footprint front field": {"sensor_model": "ray", "front_field": "footprint"},
    "strip front field (the NumPy path)": {"front_field": "strip"},
}


@needs_numba
@pytest.mark.parametrize("case", CASES)
def test_kernels_give_the_numpy_paths_trajectories_bit_for_bit(case):
    kw = CASES[case]
    _same(_trajectory("numba", **kw), _trajectory("numpy", **kw))


@needs_numba
def test_a_repeated_sensing_is_skipped_and_a_reset_forgets_it():
    # kernels.ego_sense skips a sensor whose (cell, steps) along its direction repeats the env's last: on one
    # pinned layout every episode starts at the same pose with the same readings, which must be sensed again.
    kw = {"obs_mode": "egocentric", "layout_seed": 6, "max_episode_steps": 25}
    fast = SweepFieldVectorEnv(3, backend="numba", **kw)
    fast.reset(seed=0)
    start = fast.ego_batch.sensed.copy()
    assert (start[:, :, 0] == fast.cell[:, None]).sum(axis=1).tolist() == [3, 3, 3]  # one sensing per sensor
    sensed_free = (fast.ego_batch.known[0] == 1) & (fast.state[0] == 1)  # marked by the start's sensors alone
    fast.step(np.array([1, 1, 1]))  # turn left: three new directions
    cell = np.flatnonzero(sensed_free)[0]
    fast.ego_batch.known[0, cell] = 0  # forgotten by hand: only a sensing along the first directions marks it again
    fast.step(np.array([2, 2, 2]))  # and back: the three first ones repeat, so they are skipped
    assert fast.ego_batch.known[0, cell] == 0
    assert np.array_equal(fast.ego_batch.sensed[:, [0, 2, 6]], start[:, [0, 2, 6]])
    _same(_trajectory("numba", 120, **kw), _trajectory("numpy", 120, **kw))


@needs_numba
def test_kernels_on_a_subset_of_envs_in_any_order():
    # The observations of a few envs (an autoreset of some): the kernels index them as the NumPy path does.
    fast, slow = (SweepFieldVectorEnv(6, backend=b, layout_seed=2) for b in ("numba", "numpy"))
    acts = np.random.default_rng(1).integers(0, 3, size=(200, 6))
    for envs in (fast, slow):
        envs.reset(seed=0)
        for a in acts:
            envs.step(a)
    ids = np.array([4, 1, 5])
    _same(fast._front_swept(ids), slow._front_swept(ids))
    assert not np.array_equal(fast._front_swept(ids), fast._front_swept(np.array([1, 4, 5])))
    _same(
        fast._observe(np.zeros(3, np.int64), fast.gain_max[fast.heading[ids]], None, ids),
        slow._observe(np.zeros(3, np.int64), slow.gain_max[slow.heading[ids]], None, ids),
    )


@needs_numba
@pytest.mark.parametrize("kw", [{"max_episode_steps": 90}, {"motion_noise": 1.0, "layout_seed": 1}])
def test_the_fused_step_keeps_the_planes_and_rebuilds_the_swept_map_from_them(kw):
    # The fused noise-free (and noisy) step writes only the bit planes; `state` is rebuilt from them when read,
    # equal to the NumPy path's bytes, in a sub-env's view and through a copy, which then steps on identically.
    import pickle

    fast, slow = (SweepFieldVectorEnv(4, backend=b, **kw) for b in ("numba", "numpy"))
    acts = np.random.default_rng(2).integers(0, 3, size=(250, 4))
    for envs in (fast, slow):
        envs.reset(seed=1)
        for a in acts[:200]:
            envs.step(a)
    assert fast._fused and not fast.tables.keep_state
    assert fast._stale  # the bytes lag behind the planes until read
    assert (fast.flat_state == 2).sum() < (slow.state == 2).sum()
    assert np.array_equal(fast.state, slow.state) and not fast._stale
    fast.step(acts[200])
    slow.step(acts[200])
    assert np.array_equal(fast.sub_env(3).field.state, slow.sub_env(3).field.state)
    copy = pickle.loads(pickle.dumps(fast))
    for a in acts[201:]:
        _same(copy.step(a), slow.step(a))
    assert np.array_equal(copy.state, slow.state)


def test_a_copy_chooses_its_backend_where_it_is_loaded(monkeypatch):
    import pickle

    envs = SweepFieldVectorEnv(2)
    envs.reset(seed=0)
    monkeypatch.setattr(kernels, "AVAILABLE", False)  # loaded where numba is missing
    copy = pickle.loads(pickle.dumps(envs))
    assert copy._fast is False and copy.backend == "auto"
    copy.step(np.zeros(2, dtype=np.int64))


def test_backend_is_checked():
    with pytest.raises(ValueError, match="backend must be one of 'auto', 'numpy', 'numba', got 'c'"):
        SweepFieldVectorEnv(2, backend="c")
    assert SweepFieldVectorEnv(2, backend="numpy")._fast is False
    assert SweepFieldVectorEnv(2)._fast is kernels.AVAILABLE


@needs_numba
def test_kernels_count_by_hand():
    # One env on a strip of 8 cells; its front field, facing east (heading 0), is the 4 cells from its own.
    state = np.array([0, 1, 2, 1, 2, 2, 1, 0], dtype=np.int8)
    planes = np.stack([kernels.words(state == 1), kernels.words(state != 0)], axis=2)  # unswept, working

    def set_state(values):  # the kernels find unswept cells as bits, kept with the state
        state[:] = values
        planes[:, :, 0] = kernels.words(state == 1)

    zero, ones = np.zeros(1, dtype=np.int64), np.ones(8, dtype=np.int64)
    front = np.zeros((8, 4), dtype=np.int64)
    front[0] = [0, 1, 2, 3]
    band = np.full((1, 8, 8), 5, dtype=np.uint8)  # (slot, cell, heading)
    band[0, 3, 0] = 1  # facing east from cell 3 the body touches an obstacle within one step
    reach = np.packbits(np.ones(8, dtype=bool), bitorder="little")[None]  # every cell reachable, as bits
    counts = observations.COUNT_DTYPES  # the vector env's types: the kernels compiled for them, not others
    known, b4, b16 = np.zeros((1, 8), np.int8), np.zeros((1, 3, 1, 2), counts[4]), np.zeros((1, 3, 1, 1), counts[16])
    footprint = np.array([0, 1])  # the robot's cell and the next; a 1-cell move adds the next one
    t = kernels.Tables(
        *(state, zero, band, band, reach, zero, 8, ones, ones, ones * 10.0, ones * 0.0),
        *(footprint, front, np.array([4, 0, 0, 0, 0, 0, 0, 0])),
        *(8, 1, 0, ones * 1.0, ones * 2, False, known, b4, b16),  # one row of 8 cells, no padding, a 1 px move
        *kernels.cell_runs([front[0], *[[]] * 7]),
        *(planes, *kernels.cell_runs([[1], *[[]] * 7, footprint])),
    )
    runs, nruns = kernels.cell_runs([[]] * 8 + [[1, 2, 3]])
    wide = t._replace(ego=True, sweep_runs=runs, sweep_nruns=nruns)
    gain = kernels.sweep(wide, np.array([0, 0]), np.array([0, 4]))  # a footprint of 3, with egocentric maps
    assert gain.tolist() == [2, 1] and state.tolist() == [0, 2, 2, 2, 2, 2, 2, 0]
    assert planes[0, 0, 0] == 0  # no cell is unswept now
    # The maps: cells 1, 3 and 6 were swept now, so swept and (unknown before) free, in blocks of 4 and 16 cells.
    assert known.tolist() == [[0, 1, 0, 1, 0, 0, 1, 0]]
    assert b4[0, :, 0].tolist() == [[2, 1], [0, 0], [2, 1]] and b16[0, :, 0, 0].tolist() == [3, 0, 3]
    set_state([0, 1, 2, 1, 2, 2, 1, 0])
    heading = np.zeros(1, dtype=np.int64)
    counts = [kernels.front_counts(t, zero, heading, np.array([c])) for c in (0, 3)]
    assert [(int(a[0]), int(b[0]), bool(k[0])) for a, b, k in counts] == [(3, 2, False), (4, 2, True)]
    cell, x, y, swept = np.array([1]), np.array([0.5]), np.array([0.5]), np.zeros(1, dtype=np.int64)
    moved, gain = kernels.forward(t, np.ones(1, dtype=bool), heading, cell, x, y, swept)
    # The move to cell 2 sweeps what it adds to the footprint, cell 3 (the footprint's cell 2 is swept already).
    assert moved.tolist() == [True] and gain.tolist() == [1] and (cell[0], x[0], swept[0]) == (2, 10.5, 1)
    assert state.tolist() == [0, 1, 2, 2, 2, 2, 1, 0]
    # A noisy move (the move rule): from x = 1.5 a step of 1 + 0.5 * 1 px ends at x = 3.0, cell 3, two cells on.
    raw = np.array([[1.0, 0, 0, 0, 0, 0]])
    draws = noise.Deviates(raw[:, 0], raw[:, 1], raw[:, 2:5], raw[:, 5], raw)
    cell, x, y = np.array([1]), np.array([1.5]), np.array([0.5])
    set_state([0, 1, 2, 1, 1, 2, 1, 0])  # cells 3 and 4 unswept: the whole footprint at cell 3 gains both
    moved, gain = kernels.forward_noisy(t, np.ones(1, dtype=bool), draws, (0.5, 0.0), heading, cell, x, y, swept)
    assert moved.tolist() == [True] and (cell[0], x[0], y[0]) == (3, 3.0, 0.5) and gain.tolist() == [2]
    # From cell 3 the band reads 1 step: a move that spans 2 cells is blocked, and the robot stays.
    x[0] = 3.5
    moved, gain = kernels.forward_noisy(t, np.ones(1, dtype=bool), draws, (0.5, 0.0), heading, cell, x, y, swept)
    assert moved.tolist() == [False] and (cell[0], x[0]) == (3, 3.5)


def test_bit_runs_read_what_the_bytes_hold():
    # cell_runs splits rows into runs of at most RUN cells; _take reads any of them from two words.
    rng = np.random.default_rng(0)
    bits = rng.random((2, 300)) < 0.5
    w = kernels.words(bits)
    assert w.shape == (2, 300 // 64 + 2) and w.dtype == np.uint64
    runs, nruns = kernels.cell_runs([np.arange(3, 130), np.array([0, 1, 5, 7, 8, 299])])
    assert nruns.tolist() == [3, 4]
    assert runs[0, :3].tolist() == [[3, 56], [59, 56], [115, 15]]
    assert runs[1, :4].tolist() == [[0, 2], [5, 1], [7, 2], [299, 1]]
    if kernels.AVAILABLE:
        for g in range(2):
            for a, n in runs[g, : nruns[g]]:
                for row in range(2):
                    v = int(kernels._take.py_func(w[row, a >> 6], w[row, (a >> 6) + 1], a, n))
                    assert [(v >> b) & 1 for b in range(n)] == bits[row, a : a + n].astype(int).tolist()


@needs_numba
def test_the_compiled_noise_is_the_scalar_noise():
    assert kernels.libm_agrees()
    rng = np.random.default_rng(7)
    seeds, steps = rng.integers(0, 2**63, size=300).astype(np.uint64), rng.integers(0, 10**9, size=300)
    for a, b in zip(kernels.deviates(seeds, steps), noise.deviates(seeds, steps), strict=True):
        assert np.array_equal(a, b)


@needs_numba
def test_the_first_env_step_leaves_torch_on_its_threads_and_a_features_env_can_still_fork():
    # numba's OpenMP pool binds to the runtime torch loaded first, and its launch set that runtime to one thread
    # per core: torch.set_num_threads(1) was undone by the first egocentric step (in a fresh process: the pool
    # launches once). The launch waits for a parallel kernel: after a features env, a forked child can still run
    # one (a launched GNU OpenMP pool kills a forked child that uses it).
    pytest.importorskip("torch")
    if kernels.max_threads() < 2:
        pytest.skip("one core: the launch's count and torch's are the same")
    import subprocess
    import sys

    code = (
        "import os, torch; torch.set_num_threads(1); torch.ones(4).sum(); assert torch.get_num_threads() == 1\n"
        "import numpy as np, gymnasium as gym, sweep_env\n"
        "gym.make_vec('SweepField-Small-v0', num_envs=2).reset(seed=0)\n"
        "def ego():\n"
        "    envs = gym.make_vec('SweepField-Small-v0', num_envs=2, obs_mode='egocentric')\n"
        "    envs.reset(seed=0); envs.step(np.zeros(2, dtype=np.int64))\n"
        "child = os.fork()\n"
        "if child == 0:\n"
        "    ego(); os._exit(0)\n"
        "print(os.waitpid(child, 0)[1])\n"
        "ego(); print(torch.get_num_threads())\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["0", "1"]  # the child's exit status, then torch's count after the parent's step
