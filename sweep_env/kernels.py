"""Compiled kernels for the vector env's hot loops (numba, the ``fast`` extra).

Two loops take most of a vector step, and NumPy pays for each with index arrays it builds and throws away:
the forward moves (the blocked test, the move, sweeping the footprint) and the counts of swept and sweepable
cells in every front field (S'_t of eq. 2). These kernels count and sweep the same cells and return the same
integers, so either path gives the same trajectories bit for bit (``tests/test_kernels.py``). Two things make
them fast: each env's unswept and working cells are also kept as bit planes (``Tables.planes``), so a front
field's count is a popcount per row and a sweep visits only the set bits; and a noise-free move sweeps only
the crescent it adds to the footprint (the footprint it leaves is swept already). The noise deviates and the
position's one addition per move use the same IEEE operations as NumPy.

Which path a vector env takes is its ``backend`` keyword (:func:`resolve`): ``"auto"`` (the default) takes the
kernels when numba is installed, ``"numpy"`` never, ``"numba"`` insists. Compiled functions are cached on disk
by numba (the first call in a new environment compiles them, about a second each).
"""

from __future__ import annotations

import functools
import math
import sys
import warnings
from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np

from sweep_env import noise
from sweep_env.config import check_int
from sweep_env.dynamics import RAD

try:
    import numba
except ImportError:  # the fast extra is not installed: the NumPy path only
    numba = None
numba_prange = range  # numba.prange where numba compiles the loops

BACKENDS = ("auto", "numpy", "numba")


class Tables(NamedTuple):
    """What the kernels read of a vector env: its flat state and layout tables, and the robot's geometry."""

    flat_state: np.ndarray
    base: np.ndarray
    band: np.ndarray
    """(slots, cells, 8) uint8: the band steps of each slot's layout, cell-major."""
    sense: np.ndarray
    """(slots, cells, 8) uint8: the sensor steps (the band's, unless sensor_model="ray")."""
    reach: np.ndarray
    """(slots, cells / 8) uint8: the reachable cells as bits (np.packbits, little-endian)."""
    slot: np.ndarray
    """(n,) int64: the slot each env reads."""
    ncells: int
    move_flat: np.ndarray
    move_cells: np.ndarray
    move_dx: np.ndarray
    move_dy: np.ndarray
    footprint: np.ndarray
    front: np.ndarray
    front_len: np.ndarray
    stride: int
    nrows: int
    pad: int
    move_length: np.ndarray
    gain_max: np.ndarray
    """(8,): Delta S_max of eq. (3) per heading."""
    ego: bool
    """Whether the envs keep egocentric maps: a sweep then also marks them (``known``, ``blocks4``, ``blocks16``)."""
    known: np.ndarray
    """(n, cells) int8: each env's sensed map (observations.EgoBatch.known); a dummy without maps."""
    blocks4: np.ndarray
    """(n, channels, rows, columns) int8: the block counts at 4 px per cell (EgoBatch.blocks[4]: 3 channels, 4 with
    the frontier); a dummy without."""
    blocks16: np.ndarray
    """The same at 16 px per cell, int16 (EgoBatch.blocks[16])."""
    runs: np.ndarray
    """(8, R, 2): per heading the front field's runs of row-contiguous cells (start offset, length): cell_runs."""
    nruns: np.ndarray
    planes: np.ndarray
    """(n, words, 2) uint64: each env's bit planes (:func:`words`), word by word so that a cache line holds both:
    [:, :, 0] its unswept cells (state 1), the swept map's truth (``flat_state`` follows it where ``keep_state``);
    [:, :, 1] its working cells (state 1 or 2)."""
    sweep_runs: np.ndarray
    """(9, R, 2): the runs a sweep marks (cell_runs): per heading the cells its noise-free move adds to the
    footprint (Body.crescents, from the new cell), and in row 8 the whole footprint."""
    sweep_nruns: np.ndarray
    frontier: np.ndarray = np.zeros((1, 1), dtype=np.int8)
    """(n, cells) int8: each env's frontier flags (EgoBatch.frontier), kept up to date as cells are swept and
    sensed, their counts in channel 3 of the blocks; a dummy without the frontier channel."""
    has_frontier: bool = False
    keep_state: bool = True
    """Whether a sweep also writes ``flat_state`` (2: swept). Without it only the bit planes change: the fused
    noise-free step reads nothing else, and the vector env rebuilds the bytes from the planes when read."""


class Observing(NamedTuple):
    """What the readings of a step need besides the tables: the config's ranges, theta and noise levels."""

    dirs: np.ndarray
    """(8, 3): sensors.SENSOR_DIRS."""
    dir_scale: np.ndarray
    """(8, 3): px per cell step of each sensor's direction."""
    offset: float
    close: float
    far: float
    theta: float
    sensor_std: float
    flip: float
    len_std: float
    ang_std: float


class Readings(NamedTuple):
    """Per env: the readings of a step (:func:`observe`, :func:`step`)."""

    steps: np.ndarray
    distances: np.ndarray
    front_swept: np.ndarray
    alpha: np.ndarray
    misread: np.ndarray
    code: np.ndarray


class Moves(NamedTuple):
    """Per env: what a step's move did (:func:`step`)."""

    gain: np.ndarray
    gain_max: np.ndarray
    collided: np.ndarray
    reward: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    coverage: np.ndarray
    """The swept share of the working area after the step (info["coverage"])."""
    coverage_gain: np.ndarray


def readings(n: int) -> Readings:
    """Empty :class:`Readings` for n envs."""
    return Readings(
        np.empty((n, 3), dtype=np.int64),
        np.empty((n, 3)),
        np.empty(n),
        np.empty(n, dtype=np.int64),
        np.empty(n, dtype=bool),
        np.empty(n, dtype=np.int64),
    )


AVAILABLE = numba is not None and sys.byteorder == "little"  # the bit planes are read as little-endian words
FOOTPRINT = 8
"""The row of ``Tables.sweep_runs`` that holds the whole footprint."""
RUN = 56
"""The longest run of :func:`cell_runs`: from any bit of a word, two words hold it."""


def words(bits: np.ndarray) -> np.ndarray:
    """Boolean rows (rows, cells) as uint64 words of bits: cell c is bit c % 64 of word c // 64, and one spare
    word ends each row, so that a run read from its last word stays in the row (``Tables.planes``)."""
    rows = np.atleast_2d(np.asarray(bits, dtype=bool))
    packed = np.packbits(rows, axis=1, bitorder="little")
    out = np.zeros((rows.shape[0], rows.shape[1] // 64 + 2), dtype=np.uint64)
    out.view(np.uint8)[:, : packed.shape[1]] = packed
    return out


def resolve(backend: str) -> bool:
    """Whether a vector env with ``backend`` uses the kernels; a clear error for a bad or unmet choice.

    The kernels are used only where their noise agrees bit for bit with :mod:`sweep_env.noise` (the same C
    library ``log``, ``cos`` and ``sin``; :func:`libm_agrees`): with "auto" the NumPy path is taken otherwise,
    with a warning, and "numba" raises.
    """
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {', '.join(map(repr, BACKENDS))}, got {backend!r}")
    if backend == "numba" and numba is None:
        raise ImportError("backend='numba' needs numba: pip install 'sweepfield[fast]' (or backend='numpy')")
    if backend == "numba" and not AVAILABLE:
        raise RuntimeError("backend='numba' reads its bit planes as little-endian words; use backend='numpy' here")
    if not AVAILABLE or backend == "numpy":
        return False
    if not libm_agrees():
        message = (
            "numba's log/cos/sin differ from Python's math here (SVML?): the noise would differ from the single env's"
        )
        if backend == "numba":
            raise RuntimeError(f"backend='numba': {message}; use backend='numpy'")
        warnings.warn(f"{message}; the vector env takes the NumPy path", RuntimeWarning, stacklevel=3)
        return False
    return True


@functools.cache
def _launch_pool() -> None:
    """Start numba's thread pool, leaving torch's thread count as it was.

    numba's OpenMP layer binds to the OpenMP runtime torch loaded before it, and the pool's launch sets that
    runtime's thread count to numba's: a process that had called ``torch.set_num_threads(1)`` found torch on
    one thread per core after its first egocentric step. Called by the parallel kernels' wrappers and the thread
    functions, not earlier: a process whose pool has launched cannot fork a child that runs a parallel kernel
    (GNU OpenMP), so a process that never needs the pool keeps that freedom.
    """
    torch = sys.modules.get("torch")
    before = torch.get_num_threads() if torch is not None else None
    numba.get_num_threads()  # launches the pool
    if before is not None and torch.get_num_threads() != before:
        torch.set_num_threads(before)


@functools.cache
def libm_agrees() -> bool:
    """Whether the compiled noise equals :func:`sweep_env.noise.deviates` and the compiled destination equals
    :func:`sweep_env.dynamics.noisy_destination` on a fixed sample (checked once per process)."""
    rng = np.random.default_rng(12345)
    seeds = rng.integers(0, 2**63, size=512).astype(np.uint64)
    steps = rng.integers(0, 10**6, size=512)
    a, b = deviates(seeds, steps), noise.deviates(seeds, steps)
    if not all(np.array_equal(u, v) for u, v in zip(a, b, strict=True)):
        return False
    z = rng.normal(size=(2, 512)) * 3
    angles = (45.0 * (np.arange(512) % 8) + 5.0 * z[1]) * RAD
    out = np.empty((2, 512))
    _destinations(angles, out)
    return np.array_equal(out[0], [math.cos(v) for v in angles]) and np.array_equal(
        out[1], [math.sin(v) for v in angles]
    )


def _sweep(tables: tuple, envs: np.ndarray, cells: np.ndarray, gain: np.ndarray) -> None:
    """Sweep the footprint of env envs[k] at its cell cells[k]; gain[k]: its cells that were unswept."""
    t = Tables(*tables)
    for k in range(envs.shape[0]):
        gain[k] = _sweep_one(t, envs[k], cells[k], FOOTPRINT)


def _sweep_one(t: Tables, i: int, cell: int, row: int) -> int:
    """Mark the cells of ``t.sweep_runs[row]`` at ``cell`` of env i swept (state 2): a noise-free move's
    (``row`` its heading: the footprint before it is swept already, so only the crescent can gain) or the whole
    footprint (``row`` FOOTPRINT). Returns the cells that were unswept (state 1), found as the set bits of the
    unswept plane. With egocentric maps each of those is counted swept in its blocks and, if still unknown,
    marked free (EgoMaps.swept); with neither the maps nor the bytes (``keep_state``) whole words are cleared."""
    # The step's helpers bind the members they read before any branch: a member read inside a branch makes
    # numba count references to every array of the tuple there (about 0.2 us per call). Not _ego_mark and
    # _ego_count: inside the compiled _ego_sense_one the bound form measured 5x slower (docs/design.md).
    state, runs, ego, has_frontier, keep = t.flat_state, t.sweep_runs, t.ego, t.has_frontier, t.keep_state
    bits, origin, nruns = t.planes[i], t.base[i], t.sweep_nruns[row]
    g = 0
    if not (keep or ego):  # only the plane changes: each run's bits counted and cleared a word at a time
        for r in range(nruns):
            a, n = cell + runs[row, r, 0], runs[row, r, 1]
            w, s = a >> 6, np.uint64(a & 63)
            v = _take(bits[w, 0], bits[w + 1, 0], a, n)
            g += np.int64(_popcount(v))
            bits[w, 0] &= ~(v << s)
            if (a & 63) + n > 64:  # the run reaches into the next word (then s > 0: no shift by 64)
                bits[w + 1, 0] &= ~(v >> (np.uint64(64) - s))
        return g
    for r in range(nruns):
        a = cell + runs[row, r, 0]
        v = _take(bits[a >> 6, 0], bits[(a >> 6) + 1, 0], a, runs[row, r, 1])
        while v:
            c = a + np.int64(_lowest(v))
            v &= v - np.uint64(1)
            bits[c >> 6, 0] &= ~(np.uint64(1) << np.uint64(c & 63))
            g += 1
            if ego:
                _ego_count(t, i, c, 0)
                _ego_mark(t, i, c, 1)
            if keep:
                state[origin + c] = 2
            if has_frontier:
                _frontier_swept(t, i, c)
    return g


def _take(low: np.uint64, high: np.uint64, a: int, length: int) -> np.uint64:
    """``length`` (at most RUN) bits from bit a % 64 of the words ``low`` and ``high`` (words a // 64 and the next
    of a row), as the low bits of one word. Branch-free: ``high`` shifted in two steps, so that a shift by 64 never
    occurs."""
    s = np.uint64(a & 63)
    v = (low >> s) | ((high << np.uint64(1)) << (np.uint64(63) - s))
    return v & ((np.uint64(1) << np.uint64(length)) - np.uint64(1))


def _ego_count(t: Tables, i: int, c: int, channel: int) -> None:
    """One more cell of ``channel`` (0 swept, 1 obstacle, 2 free: EGO_COUNTS) in env i's blocks holding cell c."""
    r, col = c // t.stride, c % t.stride
    t.blocks4[i, channel, r // 4, col // 4] += 1
    t.blocks16[i, channel, r // 16, col // 16] += 1


def _ego_mark(t: Tables, i: int, c: int, value: int) -> bool:
    """Mark cell c of env i's map ``value`` (1 free, 2 obstacle) if it is unknown, and count it (EgoMaps._mark);
    whether it was unknown."""
    if t.known[i, c] == 0:
        t.known[i, c] = value
        _ego_count(t, i, c, 2 if value == 1 else 1)
        return True
    return False


def _frontier_at(t: Tables, i: int, c: int) -> None:
    """Bring cell c's frontier flag of env i up to date, and its block counts (observations.refresh_frontier's
    rule: known free, unswept, a swept 4-neighbour)."""
    w, origin, state, known, nrows = t.stride, t.base[i], t.flat_state, t.known, t.nrows
    frontier, b4, b16 = t.frontier, t.blocks4, t.blocks16
    r, col = c // w, c % w
    new = 0
    if (
        known[i, c] == 1
        and state[origin + c] != 2
        and (
            (col > 0 and state[origin + c - 1] == 2)
            or (col < w - 1 and state[origin + c + 1] == 2)
            or (r > 0 and state[origin + c - w] == 2)
            or (r < nrows - 1 and state[origin + c + w] == 2)
        )
    ):
        new = 1
    if new != frontier[i, c]:
        frontier[i, c] = new
        delta = 1 if new == 1 else -1
        b4[i, 3, r // 4, col // 4] += delta
        b16[i, 3, r // 16, col // 16] += delta


def _frontier_swept(t: Tables, i: int, c: int) -> None:
    """Cell c of env i was just swept: its flag and its 4-neighbours' may change."""
    w, ncells = t.stride, t.ncells
    _frontier_at(t, i, c)
    if c % w > 0:
        _frontier_at(t, i, c - 1)
    if c % w < w - 1:
        _frontier_at(t, i, c + 1)
    if c >= w:
        _frontier_at(t, i, c - w)
    if c + w < ncells:
        _frontier_at(t, i, c + w)


def _bit(bits: np.ndarray, row: int, c: int) -> bool:
    """Bit c of row ``row`` of ``bits`` (np.packbits, little-endian): the vector env's bit_at, one cell."""
    return (bits[row, c >> 3] >> (c & 7)) & 1 == 1


def _blocked(t: Tables, i: int, h: int, c: int) -> bool:
    """Field.blocked: the body would touch an obstacle along the move (vector env's _blocked, one env)."""
    band, reach, move_cells, move_flat, slot = t.band, t.reach, t.move_cells, t.move_flat, t.slot[i]
    return band[slot, c, h] <= move_cells[h] or not _bit(reach, slot, c + move_flat[h])


def _move_one(t: Tables, i: int, heading: np.ndarray, cell: np.ndarray, x: np.ndarray, y: np.ndarray) -> int:
    """Env i's noise-free forward move: -1 if blocked, else the cells it newly swept (cell, x, y updated)."""
    move_flat, move_dx, move_dy = t.move_flat, t.move_dx, t.move_dy
    h, c = heading[i], cell[i]
    if _blocked(t, i, h, c):
        return -1
    c += move_flat[h]
    cell[i] = c
    x[i] += move_dx[h]
    y[i] += move_dy[h]
    return _sweep_one(t, i, c, h)


def _move_noisy_one(
    t: Tables,
    i: int,
    z_len: float,
    z_ang: float,
    len_std: float,
    ang_std: float,
    heading: np.ndarray,
    cell: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
) -> int:
    """Env i's forward move under motion noise: dynamics.noisy_destination's operations, then the move rule
    (Field.move_blocked): blocked (-1) when the band reading is at most the lattice cell steps spanned, or the
    end cell is not free; else the cells it newly swept."""
    band, reach, slot, pad, w, nrows = t.band, t.reach, t.slot[i], t.pad, t.stride, t.nrows
    h, c = heading[i], cell[i]
    step = t.move_length[h] + len_std * z_len
    angle = (45.0 * h + ang_std * z_ang) * RAD
    nx, ny = x[i] + step * math.cos(angle), y[i] - step * math.sin(angle)
    col, row = np.int64(math.floor(nx)) + pad, np.int64(math.floor(ny)) + pad
    span = max(abs(col - c % w), abs(row - c // w))
    if not (0 <= row < nrows and 0 <= col < w):
        return -1
    end = row * w + col
    if band[slot, c, h] <= span or not _bit(reach, slot, end):
        return -1
    cell[i] = end
    x[i], y[i] = nx, ny
    return _sweep_one(t, i, end, FOOTPRINT)


def _front_one(t: Tables, i: int, h: int, c: int) -> tuple[int, int, bool]:
    """(working, unswept, blocked) of env i's front field facing ``h`` at ``c``: its cells of state 1 or 2, of
    state 1, and whether the forward move is blocked. Counted run by run (``t.runs``) in the bit planes."""
    bits, runs, nruns = t.planes[i], t.runs, t.nruns[h]
    blocked = _blocked(t, i, h, c)
    working = 0
    unswept = 0
    for r in range(nruns):
        a, n = c + runs[h, r, 0], runs[h, r, 1]
        w = a >> 6
        unswept += np.int64(_popcount(_take(bits[w, 0], bits[w + 1, 0], a, n)))
        working += np.int64(_popcount(_take(bits[w, 1], bits[w + 1, 1], a, n)))
    return working, unswept, blocked


def _observe_one(
    t: Tables, i: int, j: int, heading: np.ndarray, cell: np.ndarray, obs: Observing, draws: np.ndarray, out: Readings
) -> None:
    """Env i's readings into row j of ``out``: sensor steps and distances (sensor noise added), S'_t of eq. (2),
    alpha (misread with the flip probability) and the 54-state code; ``draws`` row j: three sensor deviates and
    the flip's uniform (columns 2-5 of noise.Deviates.raw; the vector env's _readings, element for element)."""
    sense, dirs, dir_scale, offset, sensor_std = t.sense, obs.dirs, obs.dir_scale, obs.offset, obs.sensor_std
    close, far, theta, flip = obs.close, obs.far, obs.theta, obs.flip
    steps, distances = out.steps, out.distances
    h, c = heading[i], cell[i]
    slot = t.slot[i]
    code = 0
    for q in range(3):
        k = sense[slot, c, dirs[h, q]]
        dist = (k - 0.5) * dir_scale[h, q] - offset
        if sensor_std:
            dist = dist + sensor_std * draws[j, 2 + q]
        steps[j, q] = k
        distances[j, q] = dist
        code = code * 3 + (1 if dist < close else 0) + (1 if dist < far else 0)
    working, unswept, blocked = _front_one(t, i, h, c)
    fs = 1.0 if blocked or working == 0 else (working - unswept) / working
    alpha = 1 if fs >= theta else 0  # eq. (2)
    misread = flip > 0.0 and draws[j, 5] < flip
    if misread:
        alpha = 1 - alpha
    out.front_swept[j] = fs
    out.alpha[j] = alpha
    out.misread[j] = misread
    out.code[j] = code * 2 + alpha


def _observe(
    tables: tuple,
    envs: np.ndarray,
    heading: np.ndarray,
    cell: np.ndarray,
    observing: tuple,
    draws: np.ndarray,
    readings_: tuple,
) -> None:
    t, obs, out = Tables(*tables), Observing(*observing), Readings(*readings_)
    for j in range(envs.shape[0]):
        _observe_one(t, envs[j], j, heading, cell, obs, draws, out)


def _step(s: Any, act: np.ndarray, reset: np.ndarray, max_steps: int, blocks: tuple) -> int:
    """One step of every env of ``s`` (:func:`step_state`): its step count, its noise (:func:`_deviates_one` into
    ``draws`` row i, with any noise on), its move (noise-free, or with the motion deviates), its turn, eq. (3)'s
    reward, terminated, truncated, coverage, then its readings (:func:`_observe_one`). Envs ``reset`` this step
    (NEXT_STEP) ignore their action: reward 0, not done. Returns how many envs ended their episode, or -1
    (nothing changed) if an action is not in {0, 1, 2}."""
    if not _valid(act, 3):
        return -1
    # The arrays bound once here: the step's only reads of the StructRef (a call passing them on would count
    # references to each of them, about 2 us a step).
    t, obs = Tables(*s.tables), Observing(*s.observing)
    heading, cell, x, y, swept, steps = s.heading, s.cell, s.x, s.y, s.swept, s.steps
    target, area, seeds, draws = s.target, s.area, s.seeds, s.draws
    ints, floats, flags, sensed, distances = blocks
    moves, out = _outputs(ints, floats, flags, sensed, distances)
    len_std, ang_std, gain_max = obs.len_std, obs.ang_std, t.gain_max
    terminated, truncated, coverage, coverage_gain = (
        moves.terminated,
        moves.truncated,
        moves.coverage,
        moves.coverage_gain,
    )
    noisy = len_std != 0.0 or ang_std != 0.0
    drawn = noisy or obs.sensor_std != 0.0 or obs.flip != 0.0  # SweepConfig.noisy
    ended = 0
    for i in range(act.shape[0]):
        live = not reset[i]
        if live:
            steps[i] += 1
        if drawn:
            _deviates_one(seeds[i], steps[i], draws, i)
        h0 = heading[i]
        gmax = gain_max[h0]
        gain, collided = 0, False
        if live:
            if act[i] == 0:
                g = (
                    _move_noisy_one(t, i, draws[i, 0], draws[i, 1], len_std, ang_std, heading, cell, x, y)
                    if noisy
                    else _move_one(t, i, heading, cell, x, y)
                )
                if g < 0:
                    collided = True
                else:
                    gain = g
                    swept[i] += g
            else:
                heading[i] = (h0 + 1) % 8 if act[i] == 1 else (h0 + 7) % 8
            reward = 2.0 * gain / gmax - 1.0  # eq. (3)
            if noisy and reward > 1.0:
                reward = 1.0
            terminated[i] = swept[i] >= target[i]
            truncated[i] = max_steps > 0 and steps[i] >= max_steps
        else:
            reward = 0.0
            terminated[i] = truncated[i] = False
        moves.gain[i], moves.gain_max[i], moves.collided[i], moves.reward[i] = gain, gmax, collided, reward
        coverage[i], coverage_gain[i] = swept[i] / area[i], gain / area[i]
        ended += terminated[i] or truncated[i]
        _observe_one(t, i, i, heading, cell, obs, draws, out)
    return ended


STEP_FIELDS = ("tables", "heading", "cell", "x", "y", "swept", "steps", "target", "area", "seeds", "observing")
STEP_FIELDS += ("draws",)
"""What :func:`step` reads of a vector env besides the actions (:func:`step_state`)."""


def _outputs(
    ints: np.ndarray, floats: np.ndarray, flags: np.ndarray, sensed: np.ndarray, distances: np.ndarray
) -> tuple[Moves, Readings]:
    """A step's :class:`Moves` and :class:`Readings` as rows of five blocks (:func:`step` allocates them)."""
    moves = Moves(ints[0], ints[1], flags[0], floats[0], flags[1], flags[2], floats[2], floats[3])
    return moves, Readings(sensed, distances, floats[1], ints[2], flags[3], ints[3])


def _valid(act: np.ndarray, n: int) -> bool:
    """Whether every action is an integer in [0, n)."""
    return act.shape[0] == 0 or (act.min() >= 0 and act.max() < n)


def _forward(
    tables: tuple,
    fwd: np.ndarray,
    heading: np.ndarray,
    cell: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    swept: np.ndarray,
    moved: np.ndarray,
    gain: np.ndarray,
) -> None:
    """The noise-free forward moves of the envs ``fwd``: move those not blocked, sweep, count the gain."""
    t = Tables(*tables)
    for i in range(fwd.shape[0]):
        if fwd[i]:
            g = _move_one(t, i, heading, cell, x, y)
            if g >= 0:
                moved[i], gain[i] = True, g
                swept[i] += g


def _front_counts(
    tables: tuple,
    envs: np.ndarray,
    heading: np.ndarray,
    cell: np.ndarray,
    sweepable: np.ndarray,
    unswept: np.ndarray,
    blocked: np.ndarray,
) -> None:
    """Per env: the working (state 1 or 2) and the unswept (state 1) cells of its front field, and whether
    its forward move is blocked (:func:`_front_one`)."""
    t = Tables(*tables)
    for j in range(envs.shape[0]):
        i = envs[j]
        sweepable[j], unswept[j], blocked[j] = _front_one(t, i, heading[i], cell[i])


def cell_runs(groups: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Groups of flat cell offsets as runs of cells contiguous in a row, at most RUN long: (runs (G, R, 2): start
    offset and length; the runs per group (G,)). A group's cells are counted or swept in any order."""
    per = []
    for group in groups:
        offs = np.sort(np.asarray(group, dtype=np.int64))
        p: list[tuple[int, int]] = []
        if len(offs):
            cut = np.flatnonzero(np.diff(offs) != 1) + 1  # a new run wherever the next cell is not adjacent
            for a, b in zip(np.concatenate([[0], cut]), np.concatenate([cut, [len(offs)]]), strict=True):
                p += [(int(offs[k]), int(min(RUN, b - k))) for k in range(a, b, RUN)]
        per.append(p)
    width = max(1, *(len(p) for p in per))
    runs = np.zeros((len(per), width, 2), dtype=np.int64)
    for g, p in enumerate(per):
        if p:
            runs[g, : len(p)] = p
    return runs, np.array([len(p) for p in per], dtype=np.int64)


def _forward_noisy(
    tables: tuple,
    fwd: np.ndarray,
    z_len: np.ndarray,
    z_ang: np.ndarray,
    len_std: float,
    ang_std: float,
    heading: np.ndarray,
    cell: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    swept: np.ndarray,
    moved: np.ndarray,
    gain: np.ndarray,
) -> None:
    """Noisy forward moves of the envs ``fwd`` (:func:`_move_noisy_one`)."""
    t = Tables(*tables)
    for i in range(fwd.shape[0]):
        if fwd[i]:
            g = _move_noisy_one(t, i, z_len[i], z_ang[i], len_std, ang_std, heading, cell, x, y)
            if g >= 0:
                moved[i], gain[i] = True, g
                swept[i] += g


def _ego_sense(
    t: Tables,
    envs: np.ndarray,
    cells: np.ndarray,
    headings: np.ndarray,
    steps: np.ndarray,
    dirs: np.ndarray,
    bands: np.ndarray,
    upto: np.ndarray,
    depth: np.ndarray,
    dstep: np.ndarray,
    dx: np.ndarray,
    dy: np.ndarray,
    band_model: bool,
    margin: int,
    blocked: np.ndarray,
    sensed: np.ndarray,
) -> None:
    """EgoMaps.sense for env envs[j] at cells[j] facing headings[j], its three readings steps[j] (cell steps):
    free cells along each sensor's band (or centre line) up to the reading, and the obstacle cells it meets.
    The envs in parallel: each writes only its own map and counts, so the order does not matter.

    ``sensed[i, d]``: the (cell, steps) env i last sensed along direction d. A sensing that repeats it marks
    nothing (a map only gains marks until its reset, which forgets ``sensed``), so it is skipped."""
    for j in numba_prange(envs.shape[0]):
        i, c = envs[j], cells[j]
        for q in range(3):
            d, k = dirs[headings[j], q], steps[j, q]
            if sensed[i, d, 0] == c and sensed[i, d, 1] == k:
                continue
            sensed[i, d, 0], sensed[i, d, 1] = c, k
            _ego_sense_one(t, i, c, d, k, bands, upto, depth, dstep, dx, dy, band_model, margin, blocked)


def _ego_sense_one(
    t: Tables,
    i: int,
    c: int,
    d: int,
    k: int,
    bands: np.ndarray,
    upto: np.ndarray,
    depth: np.ndarray,
    dstep: np.ndarray,
    dx: np.ndarray,
    dy: np.ndarray,
    band_model: bool,
    margin: int,
    blocked: np.ndarray,
) -> None:
    """One sensor of env i at cell c, looking along d, that read k cell steps (:func:`_ego_sense`)."""
    h, w = t.nrows, t.stride
    row, col = c // w, c % w
    room = 1 << 30
    if dx[d] > 0:
        room = min(room, w - 1 - margin - col)
    elif dx[d] < 0:
        room = min(room, col - margin)
    if dy[d] > 0:
        room = min(room, h - 1 - margin - row)
    elif dy[d] < 0:
        room = min(room, row - margin)
    free_to = min(k - 1, depth[d], room)
    seen = k <= min(depth[d] + 1, room)
    if band_model:
        n_free = upto[d, free_to if free_to >= 0 else upto.shape[1] + free_to]  # Python's index -1
        for m in range(n_free):
            if _ego_mark(t, i, c + bands[d, m], 1) and t.has_frontier:  # it may be a frontier cell now
                _frontier_at(t, i, c + bands[d, m])
        if seen:
            at = c + k * dstep[d]
            for f in t.footprint:
                if _bit(blocked, t.slot[i], at + f):
                    _ego_mark(t, i, at + f, 2)
    else:
        for m in range(1, free_to + 1):
            if _ego_mark(t, i, c + m * dstep[d], 1) and t.has_frontier:
                _frontier_at(t, i, c + m * dstep[d])
        at = c + k * dstep[d]
        if seen and _bit(blocked, t.slot[i], at):
            _ego_mark(t, i, at, 2)


def _ego_crops(
    t: Tables,
    envs: np.ndarray,
    cells: np.ndarray,
    headings: np.ndarray,
    offsets: np.ndarray,
    out: np.ndarray,
) -> None:
    """observations._crop_all, compiled: out[j] the (9, 36 * 36) uint8 maps of env envs[j]; ``offsets``
    (3 scales, 2, 8 headings, 36 * 36) the crop cells' (dy, dx) per scale and heading (observations.crop_offsets)."""
    h, w = t.nrows, t.stride
    state, known, b4, b16, fr = t.flat_state, t.known, t.blocks4, t.blocks16, t.frontier
    size = offsets.shape[3]
    nch = 4 if t.has_frontier else 3  # channels per scale: swept, obstacle, unknown (, frontier)
    for j in numba_prange(envs.shape[0]):
        i, hd = envs[j], headings[j]
        row, col = cells[j] // w, cells[j] % w
        base = t.base[i]
        o = out[j]
        for m in range(size):
            y, x = row + offsets[0, 0, hd, m], col + offsets[0, 1, hd, m]
            if 0 <= y < h and 0 <= x < w:
                v = y * w + x
                kn = known[i, v]
                o[0, m] = 255 if state[base + v] == 2 else 0
                o[1, m] = 255 if kn == 2 else 0
                o[2, m] = 255 if kn == 0 else 0
                if nch == 4:
                    o[3, m] = 255 if fr[i, v] == 1 else 0
            else:
                o[0, m], o[1, m], o[2, m] = 0, 255, 0
                if nch == 4:
                    o[3, m] = 0
        _crop_blocks(o, b4, i, row, col, offsets[1, :, hd], 2, nch, nch)  # scale 4: one block per 4 x 4 cells
        _crop_blocks(o, b16, i, row, col, offsets[2, :, hd], 4, 2 * nch, nch)


def _crop_blocks(
    o: np.ndarray, blocks: np.ndarray, i: int, row: int, col: int, off: np.ndarray, shift: int, ch: int, nch: int
) -> None:
    """One block scale of :func:`_ego_crops` into channels ch.. of o: ``off`` (2, 36 * 36) its pixels' cell
    offsets, blocks of 2**shift cells a side (its own function, so that each scale's counts keep their type)."""
    area = 1 << (2 * shift)
    bh, bw = blocks.shape[2], blocks.shape[3]
    for m in range(off.shape[1]):
        by = (row + off[0, m]) >> shift  # y >> shift is y // 4 or y // 16, negative y included
        bx = (col + off[1, m]) >> shift
        if 0 <= by < bh and 0 <= bx < bw:
            # uint8(count * 255 / area) in integers: 255 / 16 and 255 / 256 are exact binary fractions
            ob = np.int64(blocks[i, 1, by, bx])
            o[ch, m] = (np.int64(blocks[i, 0, by, bx]) * 255) >> (2 * shift)
            o[ch + 1, m] = (ob * 255) >> (2 * shift)
            o[ch + 2, m] = ((area - np.int64(blocks[i, 2, by, bx]) - ob) * 255) >> (2 * shift)
            if nch == 4:
                o[ch + 3, m] = (np.int64(blocks[i, 3, by, bx]) * 255) >> (2 * shift)
        else:
            o[ch, m], o[ch + 1, m], o[ch + 2, m] = 0, 255, 0
            if nch == 4:
                o[ch + 3, m] = 0


# SplitMix64's constants, as sweep_env.noise has them.
_GOLDEN, _M1, _M2 = np.uint64(noise._GOLDEN), np.uint64(noise._M1), np.uint64(noise._M2)
_PER_STEP, _UNIT, _TWO_PI = np.uint64(noise.LANES * noise.MAX_ROBOTS), noise._UNIT, noise._TWO_PI


def _uniform(seed: np.uint64, counter: np.uint64) -> float:
    """noise.uniform at a counter (t * MAX_ROBOTS + robot) * LANES + lane."""
    z = seed + (counter + np.uint64(1)) * _GOLDEN
    z = (z ^ (z >> np.uint64(30))) * _M1
    z = (z ^ (z >> np.uint64(27))) * _M2
    z = z ^ (z >> np.uint64(31))
    return (np.float64(z >> np.uint64(11)) + 0.5) * _UNIT


def _pair(seed: np.uint64, counter: np.uint64) -> tuple[float, float]:
    """noise.normal_pair at a counter."""
    r = math.sqrt(-2.0 * math.log(_uniform(seed, counter)))
    angle = _TWO_PI * _uniform(seed, counter + np.uint64(1))
    return r * math.cos(angle), r * math.sin(angle)


def _destinations(angles: np.ndarray, out: np.ndarray) -> None:
    """The compiled cosines and sines of ``angles`` (the self-check of :func:`libm_agrees`)."""
    for j in range(angles.shape[0]):
        out[0, j], out[1, j] = math.cos(angles[j]), math.sin(angles[j])


def _deviates(seeds: np.ndarray, steps: np.ndarray, out: np.ndarray) -> None:
    """out[j]: env j's motion pair, three sensor deviates and flip uniform (noise.deviates, robot 0)."""
    for j in range(seeds.shape[0]):
        _deviates_one(seeds[j], steps[j], out, j)


def _deviates_one(seed: np.uint64, step: int, out: np.ndarray, j: int) -> None:
    """out[j]: the deviates of step ``step`` of the episode with noise seed ``seed`` (:func:`_deviates`)."""
    base = np.uint64(step) * _PER_STEP  # robot 0
    seed = np.uint64(seed)
    out[j, 0], out[j, 1] = _pair(seed, base + np.uint64(noise.MOTION))
    out[j, 2], out[j, 3] = _pair(seed, base + np.uint64(noise.SENSOR))
    out[j, 4] = _pair(seed, base + np.uint64(noise.SENSOR + 2))[0]
    out[j, 5] = _uniform(seed, base + np.uint64(noise.FLIP))


_views = _outputs  # the Python function, for the wrapper: the kernels call the compiled one

if numba is not None:
    from llvmlite import ir
    from numba.core import types
    from numba.experimental import structref
    from numba.extending import intrinsic

    @intrinsic
    def _popcount(typingctx: Any, v: Any) -> Any:
        """The set bits of a uint64 (LLVM's ctpop: one instruction where the CPU has it)."""
        return types.uint64(types.uint64), lambda context, builder, sig, args: builder.ctpop(args[0])

    @intrinsic
    def _lowest(typingctx: Any, v: Any) -> Any:
        """The index of the lowest set bit of a non-zero uint64 (LLVM's cttz)."""
        return types.uint64(types.uint64), lambda context, builder, sig, args: builder.cttz(
            args[0], ir.Constant(ir.IntType(1), 1)
        )

    _jit = numba.njit(cache=True, nogil=True)
    numba_prange = numba.prange
    # Helpers that take the Tables inlined: a call would copy the whole tuple of arrays by value.
    _inline = numba.njit(cache=True, nogil=True, inline="always")
    _sweep_one, _blocked, _bit, _take = _inline(_sweep_one), _inline(_blocked), _inline(_bit), _inline(_take)
    _ego_count, _ego_mark = _inline(_ego_count), _inline(_ego_mark)
    _crop_blocks = _inline(_crop_blocks)
    _frontier_at, _frontier_swept = _inline(_frontier_at), _inline(_frontier_swept)
    _sweep, _forward, _front_counts = _jit(_sweep), _jit(_forward), _jit(_front_counts)
    _uniform, _pair = _jit(_uniform), _jit(_pair)
    _move_one, _move_noisy_one, _front_one, _observe_one = (
        _inline(_move_one),
        _inline(_move_noisy_one),
        _inline(_front_one),
        _inline(_observe_one),
    )
    _observe, _step, _valid = _jit(_observe), _jit(_step), _jit(_valid)
    _deviates_one, _outputs = _inline(_deviates_one), _inline(_outputs)
    _forward_noisy, _deviates, _destinations = _jit(_forward_noisy), _jit(_deviates), _jit(_destinations)
    _ego_sense_one = _jit(_ego_sense_one)
    _ego_sense = numba.njit(cache=True, nogil=True, parallel=True)(_ego_sense)
    _ego_crops = numba.njit(cache=True, nogil=True, parallel=True)(_ego_crops)

    @structref.register
    class StepStateType(types.StructRef):
        """numba's type of :class:`StepState` (the fields' types as given, literals widened)."""

        def preprocess_fields(self, fields: Any) -> Any:
            return tuple((name, types.unliteral(typ)) for name, typ in fields)

    class StepState(structref.StructRefProxy):
        """The arrays of :func:`step_state` as one object numba unboxes at once."""

    structref.define_proxy(StepState, StepStateType, list(STEP_FIELDS))


def sweep(t: Tables, envs: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """The cells each env's footprint newly swept (int64), the footprints marked swept (and the egocentric maps
    told)."""
    gain = np.empty(len(envs), dtype=np.int64)
    _sweep(tuple(t), envs, cells, gain)
    return gain


def forward(
    t: Tables, fwd: np.ndarray, heading: np.ndarray, cell: np.ndarray, x: np.ndarray, y: np.ndarray, swept: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(moved, gain) of the noise-free forward moves of the envs ``fwd``; ``cell``, ``x``, ``y``, ``swept`` and
    the state are updated in place. A move sweeps only its crescent: the footprint at each env's cell must be
    swept already, and ``t.planes`` must match ``t.flat_state`` (the vector env keeps both so)."""
    moved, gain = np.zeros(len(fwd), dtype=bool), np.zeros(len(fwd), dtype=np.int64)
    _forward(tuple(t), fwd, heading, cell, x, y, swept, moved, gain)
    return moved, gain


def front_counts(
    t: Tables, envs: np.ndarray, heading: np.ndarray, cell: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(sweepable, unswept, blocked) of the front fields of the envs ``envs`` (``heading``, ``cell``: all envs)."""
    n = len(envs)
    sweepable, unswept = np.empty(n, dtype=np.int64), np.empty(n, dtype=np.int64)
    blocked = np.empty(n, dtype=bool)
    _front_counts(tuple(t), envs, heading, cell, sweepable, unswept, blocked)
    return sweepable, unswept, blocked


def forward_noisy(
    t: Tables,
    fwd: np.ndarray,
    draws: noise.Deviates,
    motion_noise: tuple[float, float],
    heading: np.ndarray,
    cell: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    swept: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """(moved, gain) of the noisy forward moves of the envs ``fwd``; ``cell``, ``x``, ``y``, ``swept`` and the
    state updated in place."""
    n = len(cell)
    moved, gain = np.zeros(n, dtype=bool), np.zeros(n, dtype=np.int64)
    len_std, ang_std = motion_noise
    _forward_noisy(tuple(t), fwd, draws.z_len, draws.z_ang, len_std, ang_std, heading, cell, x, y, swept, moved, gain)
    return moved, gain


def observe(
    t: Tables, envs: np.ndarray, heading: np.ndarray, cell: np.ndarray, obs: Observing, draws: np.ndarray
) -> Readings:
    """The :class:`Readings` of the envs ``envs`` (``heading``, ``cell``: all envs'); ``draws`` (len(envs), 4):
    each env's three sensor deviates and flip uniform (zeros without noise)."""
    out = readings(len(envs))
    _observe(tuple(t), envs, heading, cell, tuple(obs), draws, tuple(out))
    return out


def step_state(
    t: Tables,
    heading: np.ndarray,
    cell: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    swept: np.ndarray,
    steps: np.ndarray,
    target: np.ndarray,
    area: np.ndarray,
    seeds: np.ndarray,
    obs: Observing,
    draws: np.ndarray,
) -> Any:
    """The arrays :func:`step` reads and updates, bound once (the arrays themselves, not copies): a numba
    StructRef, so that a step unboxes one object instead of some 45 arrays (about 5 us a call at N = 64, a
    tenth of the step). ``heading``, ``cell``, ``x``, ``y``, ``swept``, ``steps``, ``draws`` (n, 6) and the
    state are updated in place by each step; an array rebound after this call is not seen."""
    if numba is None:
        raise ImportError("kernels.step_state needs numba: pip install 'sweepfield[fast]'")
    return StepState(tuple(t), heading, cell, x, y, swept, steps, target, area, seeds, tuple(obs), draws)


def step(state: Any, act: np.ndarray, reset: np.ndarray, max_steps: int) -> tuple[Moves, Readings, int]:
    """One step of every env of ``state`` (:func:`step_state`) in one compiled pass (:func:`_step`): the moves
    and their rewards, the readings, and how many envs ended (-1, nothing done, if an action is not in
    {0, 1, 2}); envs ``reset`` this step ignore their action."""
    n = len(act)
    blocks = (np.empty((4, n), dtype=np.int64), np.empty((4, n)), np.empty((4, n), dtype=bool))
    blocks += (np.empty((n, 3), dtype=np.int64), np.empty((n, 3)))
    ended = _step(state, act, reset, max_steps, blocks)
    return (*_views(*blocks), ended)


def valid_actions(act: np.ndarray, n: int) -> bool:
    """Whether every entry of the int64 array ``act`` is in [0, n) (one compiled pass, no temporaries)."""
    return _valid(act, n)


def deviates(seeds: np.ndarray, steps: np.ndarray) -> noise.Deviates:
    """:func:`sweep_env.noise.deviates`, compiled: the same deviates bit for bit."""
    out = np.empty((len(seeds), 6))
    _deviates(seeds, steps, out)
    return noise.Deviates(out[:, 0], out[:, 1], out[:, 2:5], out[:, 5], out)


def ego_sense(
    t: Tables,
    envs: np.ndarray,
    cells: np.ndarray,
    headings: np.ndarray,
    steps: np.ndarray,
    body: Any,
    band_model: bool,
    blocked: np.ndarray,
    sensed: np.ndarray,
) -> None:
    """EgoMaps.sense of the envs ``envs`` at ``cells`` facing ``headings`` with readings ``steps`` (n, 3) in cell
    steps, into the maps of ``t`` (band or centre-line sensors; ``blocked``: each slot's obstacles as bits;
    ``sensed``: EgoBatch.sensed, each env's last sensing per direction, updated here)."""
    from sweep_env.observations import band_tables
    from sweep_env.sensors import SENSOR_DIRS

    bands, upto, depth, dstep, dx, dy = band_tables(body)
    margin = body.radius if band_model else 0
    _launch_pool()
    _ego_sense(
        *(t, envs, cells, headings, steps.astype(np.int64), SENSOR_DIRS, bands, upto, depth, dstep, dx, dy),
        *(band_model, margin, blocked, sensed),
    )


def ego_crops(t: Tables, envs: np.ndarray, cells: np.ndarray, headings: np.ndarray) -> np.ndarray:
    """The (n, 9, 36, 36) uint8 egocentric maps of the envs ``envs`` (n, 12, 36, 36 with the frontier;
    observations._crop_all's values)."""
    from sweep_env.observations import EGO_SIZE, crop_offsets

    nch = 12 if t.has_frontier else 9
    out = np.empty((len(envs), nch, EGO_SIZE * EGO_SIZE), dtype=np.uint8)
    _launch_pool()
    _ego_crops(t, envs, cells, headings, crop_offsets(), out)
    return out.reshape(len(envs), nch, EGO_SIZE, EGO_SIZE)


def threads() -> int:
    """The threads the parallel kernels use (numba's; 1 without numba)."""
    if numba is None:
        return 1
    _launch_pool()
    return numba.get_num_threads()


def max_threads() -> int:
    """The most threads the parallel kernels can use: numba's launch count (the cores, or
    ``NUMBA_NUM_THREADS``); 1 without numba."""
    return numba.config.NUMBA_NUM_THREADS if numba is not None else 1


def set_threads(n: int) -> None:
    """Run the parallel kernels on ``n`` threads (1 to :func:`max_threads`) from now on, in the calling thread."""
    check_int("n", n, 1, max_threads())
    if numba is not None:
        _launch_pool()
        numba.set_num_threads(n)
