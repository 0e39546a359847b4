"""Compiled kernels for the vector env's noise-free hot loops (numba, the ``fast`` extra).

Two loops take most of a noise-free vector step, and NumPy pays for each with index arrays it builds and
throws away: the forward moves (the blocked test, the move, sweeping the footprint) and the counts of swept
and sweepable cells in every front field (S'_t of eq. 2). These kernels walk the same cells of the same flat
arrays as the NumPy path and return the same integers; the floating-point work stays in NumPy (only the
position's one addition per move is done here, the same IEEE addition), so either path gives the same
trajectories bit for bit (``tests/test_kernels.py``).

Which path a vector env takes is its ``backend`` keyword (:func:`resolve`): ``"auto"`` (the default) takes the
kernels when numba is installed, ``"numpy"`` never, ``"numba"`` insists. Compiled functions are cached on disk
by numba (the first call in a new environment compiles them, about a second each).
"""

from __future__ import annotations

import functools
import math
import warnings
from typing import Any, NamedTuple

import numpy as np

from sweep_env import noise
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
    """(n, 3, rows, columns) int32: the block counts at 4 px per cell (EgoBatch.blocks[4]); a dummy without."""
    blocks16: np.ndarray
    runs: np.ndarray
    """(8, R, 2): per heading the front field's runs of row-contiguous cells (start offset, length): front_runs."""
    nruns: np.ndarray
    frontier: np.ndarray = np.zeros((1, 1), dtype=np.int8)
    """(n, cells) int8: each env's frontier flags (EgoBatch.frontier), kept up to date as cells are swept and
    sensed, their counts in channel 3 of the blocks; a dummy without the frontier channel."""
    has_frontier: bool = False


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


AVAILABLE = numba is not None


def resolve(backend: str) -> bool:
    """Whether a vector env with ``backend`` uses the kernels; a clear error for a bad or unmet choice.

    The kernels are used only where their noise agrees bit for bit with :mod:`sweep_env.noise` (the same C
    library ``log``, ``cos`` and ``sin``; :func:`libm_agrees`): with "auto" the NumPy path is taken otherwise,
    with a warning, and "numba" raises.
    """
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {', '.join(map(repr, BACKENDS))}, got {backend!r}")
    if backend == "numba" and not AVAILABLE:
        raise ImportError("backend='numba' needs numba: pip install 'sweepfield[fast]' (or backend='numpy')")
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


def _sweep(t: Tables, envs: np.ndarray, cells: np.ndarray, gain: np.ndarray) -> None:
    """Sweep the footprint of env envs[k] at its cell cells[k]; gain[k]: its cells that were unswept."""
    for k in range(envs.shape[0]):
        gain[k] = _sweep_one(t, envs[k], cells[k])


def _sweep_one(t: Tables, i: int, cell: int) -> int:
    """Mark env i's footprint at ``cell`` swept (state 2); return its cells that were unswept (state 1). With
    egocentric maps each of those is counted swept in its blocks and, if still unknown, marked free
    (EgoMaps.swept)."""
    g = 0
    origin = t.base[i] + cell
    for f in t.footprint:
        j = origin + f
        if t.flat_state[j] == 1:
            g += 1
            if t.ego:
                _ego_count(t, i, cell + f, 0)
                _ego_mark(t, i, cell + f, 1)
            t.flat_state[j] = 2
            if t.has_frontier:
                _frontier_swept(t, i, cell + f)
        t.flat_state[j] = 2
    return g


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
    w, origin, state = t.stride, t.base[i], t.flat_state
    r, col = c // w, c % w
    new = 0
    if (
        t.known[i, c] == 1
        and state[origin + c] != 2
        and (
            (col > 0 and state[origin + c - 1] == 2)
            or (col < w - 1 and state[origin + c + 1] == 2)
            or (r > 0 and state[origin + c - w] == 2)
            or (r < t.nrows - 1 and state[origin + c + w] == 2)
        )
    ):
        new = 1
    if new != t.frontier[i, c]:
        t.frontier[i, c] = new
        delta = 1 if new == 1 else -1
        t.blocks4[i, 3, r // 4, col // 4] += delta
        t.blocks16[i, 3, r // 16, col // 16] += delta


def _frontier_swept(t: Tables, i: int, c: int) -> None:
    """Cell c of env i was just swept: its flag and its 4-neighbours' may change."""
    w = t.stride
    _frontier_at(t, i, c)
    if c % w > 0:
        _frontier_at(t, i, c - 1)
    if c % w < w - 1:
        _frontier_at(t, i, c + 1)
    if c >= w:
        _frontier_at(t, i, c - w)
    if c + w < t.ncells:
        _frontier_at(t, i, c + w)


def _bit(bits: np.ndarray, row: int, c: int) -> bool:
    """Bit c of row ``row`` of ``bits`` (np.packbits, little-endian): the vector env's bit_at, one cell."""
    return (bits[row, c >> 3] >> (c & 7)) & 1 == 1


def _blocked(t: Tables, i: int, h: int, c: int) -> bool:
    """Field.blocked: the body would touch an obstacle along the move (vector env's _blocked, one env)."""
    return t.band[t.slot[i], c, h] <= t.move_cells[h] or not _bit(t.reach, t.slot[i], c + t.move_flat[h])


def _move_one(t: Tables, i: int, heading: np.ndarray, cell: np.ndarray, x: np.ndarray, y: np.ndarray) -> int:
    """Env i's noise-free forward move: -1 if blocked, else the cells it newly swept (cell, x, y updated)."""
    h, c = heading[i], cell[i]
    if _blocked(t, i, h, c):
        return -1
    c += t.move_flat[h]
    cell[i] = c
    x[i] += t.move_dx[h]
    y[i] += t.move_dy[h]
    return _sweep_one(t, i, c)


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
    h, c = heading[i], cell[i]
    step = t.move_length[h] + len_std * z_len
    angle = (45.0 * h + ang_std * z_ang) * RAD
    nx, ny = x[i] + step * math.cos(angle), y[i] - step * math.sin(angle)
    col, row = np.int64(math.floor(nx)) + t.pad, np.int64(math.floor(ny)) + t.pad
    span = max(abs(col - c % t.stride), abs(row - c // t.stride))
    if not (0 <= row < t.nrows and 0 <= col < t.stride):
        return -1
    end = row * t.stride + col
    if t.band[t.slot[i], c, h] <= span or not _bit(t.reach, t.slot[i], end):
        return -1
    cell[i] = end
    x[i], y[i] = nx, ny
    return _sweep_one(t, i, end)


def _front_one(t: Tables, i: int, h: int, c: int) -> tuple[int, int, bool]:
    """(working, unswept, blocked) of env i's front field facing ``h`` at ``c``: its cells of state 1 or 2, of
    state 1, and whether the forward move is blocked. Read row by row (``t.runs``), each row one loop."""
    blocked = _blocked(t, i, h, c)
    o = t.base[i] + c
    total = 0
    odd = 0
    for r in range(t.nruns[h]):
        a = o + t.runs[h, r, 0]
        for v in t.flat_state[a : a + t.runs[h, r, 1]]:
            total += v
            odd += v & 1
    return (total + odd) // 2, odd, blocked


def _observe_one(
    t: Tables, i: int, j: int, heading: np.ndarray, cell: np.ndarray, obs: Observing, draws: np.ndarray, out: Readings
) -> None:
    """Env i's readings into row j of ``out``: sensor steps and distances (sensor noise added), S'_t of eq. (2),
    alpha (misread with the flip probability) and the 54-state code; ``draws`` row j: three sensor deviates and
    the flip's uniform (columns 2-5 of noise.Deviates.raw; the vector env's _readings, element for element)."""
    h, c = heading[i], cell[i]
    slot = t.slot[i]
    code = 0
    for q in range(3):
        k = t.sense[slot, c, obs.dirs[h, q]]
        dist = (k - 0.5) * obs.dir_scale[h, q] - obs.offset
        if obs.sensor_std:
            dist = dist + obs.sensor_std * draws[j, 2 + q]
        out.steps[j, q] = k
        out.distances[j, q] = dist
        code = code * 3 + (1 if dist < obs.close else 0) + (1 if dist < obs.far else 0)
    working, unswept, blocked = _front_one(t, i, h, c)
    fs = 1.0 if blocked or working == 0 else (working - unswept) / working
    alpha = 1 if fs >= obs.theta else 0  # eq. (2)
    misread = obs.flip > 0.0 and draws[j, 5] < obs.flip
    if misread:
        alpha = 1 - alpha
    out.front_swept[j] = fs
    out.alpha[j] = alpha
    out.misread[j] = misread
    out.code[j] = code * 2 + alpha


def _observe(
    t: Tables,
    envs: np.ndarray,
    heading: np.ndarray,
    cell: np.ndarray,
    obs: Observing,
    draws: np.ndarray,
    out: Readings,
) -> None:
    for j in range(envs.shape[0]):
        _observe_one(t, envs[j], j, heading, cell, obs, draws, out)


def _step(
    t: Tables,
    act: np.ndarray,
    live: np.ndarray,
    heading: np.ndarray,
    cell: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    swept: np.ndarray,
    steps: np.ndarray,
    target: np.ndarray,
    max_steps: int,
    obs: Observing,
    draws: np.ndarray,
    out: Readings,
    moves: Moves,
) -> None:
    """One step of every env: its move (noise-free, or with the motion deviates in columns 0-1 of ``draws``
    under motion noise), its turn, eq. (3)'s reward, terminated, truncated, then its readings
    (:func:`_observe_one`). Envs not ``live`` (a NEXT_STEP reset) ignore their action: reward 0, not done."""
    noisy = obs.len_std != 0.0 or obs.ang_std != 0.0
    for i in range(act.shape[0]):
        h0 = heading[i]
        gmax = t.gain_max[h0]
        gain, collided = 0, False
        if live[i]:
            if act[i] == 0:
                g = (
                    _move_noisy_one(t, i, draws[i, 0], draws[i, 1], obs.len_std, obs.ang_std, heading, cell, x, y)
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
            moves.terminated[i] = swept[i] >= target[i]
            moves.truncated[i] = max_steps > 0 and steps[i] >= max_steps
        else:
            reward = 0.0
            moves.terminated[i] = moves.truncated[i] = False
        moves.gain[i], moves.gain_max[i], moves.collided[i], moves.reward[i] = gain, gmax, collided, reward
        _observe_one(t, i, i, heading, cell, obs, draws, out)


def _forward(
    t: Tables,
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
    for i in range(fwd.shape[0]):
        if fwd[i]:
            g = _move_one(t, i, heading, cell, x, y)
            if g >= 0:
                moved[i], gain[i] = True, g
                swept[i] += g


def _front_counts(
    t: Tables,
    envs: np.ndarray,
    heading: np.ndarray,
    cell: np.ndarray,
    sweepable: np.ndarray,
    unswept: np.ndarray,
    blocked: np.ndarray,
) -> None:
    """Per env: the working (state 1 or 2) and the unswept (state 1) cells of its front field, and whether
    its forward move is blocked (:func:`_front_one`)."""
    for j in range(envs.shape[0]):
        i = envs[j]
        sweepable[j], unswept[j], blocked[j] = _front_one(t, i, heading[i], cell[i])


def front_runs(front: np.ndarray, front_len: np.ndarray, stride: int) -> tuple[np.ndarray, np.ndarray]:
    """The front fields as runs of cells contiguous in a row: (runs (8, R, 2): start offset and length; the runs
    per heading (8,)), from ``front[h, :front_len[h]]`` flat offsets."""
    per = []
    for h in range(8):
        offs = np.sort(front[h, : front_len[h]])
        if not len(offs):
            per.append([])
            continue
        cut = np.flatnonzero(np.diff(offs) != 1) + 1  # a new run wherever the next cell is not adjacent
        starts = np.concatenate([[0], cut])
        ends = np.concatenate([cut, [len(offs)]])
        per.append([(int(offs[a]), int(b - a)) for a, b in zip(starts, ends, strict=True)])
    width = max(len(p) for p in per)
    runs = np.zeros((8, width, 2), dtype=np.int64)
    for h, p in enumerate(per):
        if p:
            runs[h, : len(p)] = p
    return runs, np.array([len(p) for p in per], dtype=np.int64)


def _forward_noisy(
    t: Tables,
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
) -> None:
    """EgoMaps.sense for env envs[j] at cells[j] facing headings[j], its three readings steps[j] (cell steps):
    free cells along each sensor's band (or centre line) up to the reading, and the obstacle cells it meets.
    The envs in parallel: each writes only its own map and counts, so the order does not matter."""
    for j in numba_prange(envs.shape[0]):
        for q in range(3):
            d = dirs[headings[j], q]
            _ego_sense_one(
                t, envs[j], cells[j], d, steps[j, q], bands, upto, depth, dstep, dx, dy, band_model, margin, blocked
            )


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
    (3 scales, 2, 8 headings, 36 * 36) the crop cells' (dy, dx) per scale and heading."""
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
        for si in range(2):
            blocks = b4 if si == 0 else b16
            shift = 2 if si == 0 else 4  # y >> shift is y // 4 or y // 16, negative y included
            area = 1 << (2 * shift)
            scale = 255.0 / area
            bh, bw = blocks.shape[2], blocks.shape[3]
            ch = nch * (si + 1)
            for m in range(size):
                by = (row + offsets[si + 1, 0, hd, m]) >> shift
                bx = (col + offsets[si + 1, 1, hd, m]) >> shift
                if 0 <= by < bh and 0 <= bx < bw:
                    ob = blocks[i, 1, by, bx]
                    o[ch, m] = np.uint8(blocks[i, 0, by, bx] * scale)
                    o[ch + 1, m] = np.uint8(ob * scale)
                    o[ch + 2, m] = np.uint8((area - blocks[i, 2, by, bx] - ob) * scale)
                    if nch == 4:
                        o[ch + 3, m] = np.uint8(blocks[i, 3, by, bx] * scale)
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
        base = np.uint64(steps[j]) * _PER_STEP  # robot 0
        seed = np.uint64(seeds[j])
        out[j, 0], out[j, 1] = _pair(seed, base + np.uint64(noise.MOTION))
        out[j, 2], out[j, 3] = _pair(seed, base + np.uint64(noise.SENSOR))
        out[j, 4] = _pair(seed, base + np.uint64(noise.SENSOR + 2))[0]
        out[j, 5] = _uniform(seed, base + np.uint64(noise.FLIP))


if numba is not None:
    _jit = numba.njit(cache=True, nogil=True)
    numba_prange = numba.prange
    # Helpers that take the Tables inlined: a call would copy the whole tuple of arrays by value.
    _inline = numba.njit(cache=True, nogil=True, inline="always")
    _sweep_one, _blocked, _bit = _inline(_sweep_one), _inline(_blocked), _inline(_bit)
    _ego_count, _ego_mark = _inline(_ego_count), _inline(_ego_mark)
    _frontier_at, _frontier_swept = _inline(_frontier_at), _inline(_frontier_swept)
    _sweep, _forward, _front_counts = _jit(_sweep), _jit(_forward), _jit(_front_counts)
    _uniform, _pair = _jit(_uniform), _jit(_pair)
    _move_one, _move_noisy_one, _front_one, _observe_one = (
        _inline(_move_one),
        _inline(_move_noisy_one),
        _inline(_front_one),
        _inline(_observe_one),
    )
    _observe, _step = _jit(_observe), _jit(_step)
    _forward_noisy, _deviates, _destinations = _jit(_forward_noisy), _jit(_deviates), _jit(_destinations)
    _ego_sense_one = _jit(_ego_sense_one)
    _ego_sense = numba.njit(cache=True, nogil=True, parallel=True)(_ego_sense)
    _ego_crops = numba.njit(cache=True, nogil=True, parallel=True)(_ego_crops)


def sweep(t: Tables, envs: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """The cells each env's footprint newly swept (int64), the footprints marked swept (and the egocentric maps
    told)."""
    gain = np.empty(len(envs), dtype=np.int64)
    _sweep(t, envs, cells, gain)
    return gain


def forward(
    t: Tables, fwd: np.ndarray, heading: np.ndarray, cell: np.ndarray, x: np.ndarray, y: np.ndarray, swept: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(moved, gain) of the noise-free forward moves of the envs ``fwd``; ``cell``, ``x``, ``y``, ``swept`` and
    the state are updated in place."""
    moved, gain = np.zeros(len(fwd), dtype=bool), np.zeros(len(fwd), dtype=np.int64)
    _forward(t, fwd, heading, cell, x, y, swept, moved, gain)
    return moved, gain


def front_counts(
    t: Tables, envs: np.ndarray, heading: np.ndarray, cell: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(sweepable, unswept, blocked) of the front fields of the envs ``envs`` (``heading``, ``cell``: all envs)."""
    n = len(envs)
    sweepable, unswept = np.empty(n, dtype=np.int64), np.empty(n, dtype=np.int64)
    blocked = np.empty(n, dtype=bool)
    _front_counts(t, envs, heading, cell, sweepable, unswept, blocked)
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
    _forward_noisy(t, fwd, draws.z_len, draws.z_ang, len_std, ang_std, heading, cell, x, y, swept, moved, gain)
    return moved, gain


def observe(
    t: Tables, envs: np.ndarray, heading: np.ndarray, cell: np.ndarray, obs: Observing, draws: np.ndarray
) -> Readings:
    """The :class:`Readings` of the envs ``envs`` (``heading``, ``cell``: all envs'); ``draws`` (len(envs), 4):
    each env's three sensor deviates and flip uniform (zeros without noise)."""
    out = readings(len(envs))
    _observe(t, envs, heading, cell, obs, draws, out)
    return out


def step(
    t: Tables,
    act: np.ndarray,
    live: np.ndarray,
    heading: np.ndarray,
    cell: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    swept: np.ndarray,
    steps: np.ndarray,
    target: np.ndarray,
    max_steps: int,
    obs: Observing,
    draws: np.ndarray,
) -> tuple[Moves, Readings]:
    """One step of every env in one compiled pass (:func:`_step`): the moves and their rewards, then the readings.
    ``heading``, ``cell``, ``x``, ``y``, ``swept`` and the state are updated in place."""
    n = len(act)
    moves = Moves(
        np.empty(n, dtype=np.int64),
        np.empty(n, dtype=np.int64),
        np.empty(n, dtype=bool),
        np.empty(n),
        np.empty(n, dtype=bool),
        np.empty(n, dtype=bool),
    )
    out = readings(n)
    _step(t, act, live, heading, cell, x, y, swept, steps, target, max_steps, obs, draws, out, moves)
    return moves, out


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
) -> None:
    """EgoMaps.sense of the envs ``envs`` at ``cells`` facing ``headings`` with readings ``steps`` (n, 3) in cell
    steps, into the maps of ``t`` (band or centre-line sensors; ``blocked``: each slot's obstacles as bits)."""
    from sweep_env.observations import band_tables
    from sweep_env.sensors import SENSOR_DIRS

    bands, upto, depth, dstep, dx, dy = band_tables(body)
    margin = body.radius if band_model else 0
    _ego_sense(
        *(t, envs, cells, headings, steps.astype(np.int64), SENSOR_DIRS, bands, upto, depth, dstep, dx, dy),
        *(band_model, margin, blocked),
    )


def ego_crops(t: Tables, envs: np.ndarray, cells: np.ndarray, headings: np.ndarray) -> np.ndarray:
    """The (n, 9, 36, 36) uint8 egocentric maps of the envs ``envs`` (n, 12, 36, 36 with the frontier;
    observations._crop_all's values)."""
    from sweep_env.observations import EGO_SIZE, crop_offsets

    nch = 12 if t.has_frontier else 9
    out = np.empty((len(envs), nch, EGO_SIZE * EGO_SIZE), dtype=np.uint8)
    _ego_crops(t, envs, cells, headings, crop_offsets(), out)
    return out.reshape(len(envs), nch, EGO_SIZE, EGO_SIZE)


def threads() -> int:
    """The threads the parallel kernels use (numba's; 1 without numba)."""
    return numba.get_num_threads() if numba is not None else 1
