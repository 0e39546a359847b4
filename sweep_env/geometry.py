"""Raster geometry: disk footprints, crescents, dilation, flood fill, ray tables.

Conventions used everywhere in ``sweep_env``:

* The field is a raster of 1 px cells. Cell ``(row, col)`` covers
  ``[col, col + 1) x [row, row + 1)`` in field coordinates, ``x`` to the right,
  ``y`` downwards (image convention).
* Arrays are *padded* by ``pad`` wall cells on every side, so index arithmetic
  near the perimeter never leaves the array. A padded flat index is
  ``(row + pad) * stride + (col + pad)``.
* The robot's footprint is the set of cells whose centres lie within
  ``robot_radius`` of the centre of the cell holding the robot's centre.
* Headings are multiples of 45 degrees, counter-clockwise on screen:
  0 east, 1 north-east, 2 north, ..., 7 south-east.
"""

from __future__ import annotations

import math
from functools import cache
from typing import Any

import numpy as np

# Lattice direction (dx, dy) of each heading; y grows downwards, so "north" is -y.
HEADING_DIRS: tuple[tuple[int, int], ...] = (
    (1, 0),
    (1, -1),
    (0, -1),
    (-1, -1),
    (-1, 0),
    (-1, 1),
    (0, 1),
    (1, 1),
)
SQRT2 = math.sqrt(2.0)


def lattice_moves(step_length: int) -> tuple[tuple[int, int], ...]:
    """The cell shift of a noise-free forward move along each heading.

    The robot's centre stays on a cell centre: one integer move per heading,
    ``step_length`` cells along an axis and ``round(step_length / sqrt 2)``
    cells along both axes on a diagonal (7 for 10 px: a 9.9 px move).
    """
    diag = max(1, round(step_length / SQRT2))
    return tuple(
        (dx * (diag if dx and dy else step_length), dy * (diag if dx and dy else step_length))
        for dx, dy in HEADING_DIRS
    )


@cache
def disk_offsets(radius: int) -> tuple[tuple[int, int], ...]:
    """Cell offsets (dx, dy) of the footprint: centres within ``radius`` of the origin."""
    return tuple(
        (dx, dy)
        for dy in range(-radius, radius + 1)
        for dx in range(-radius, radius + 1)
        if dx * dx + dy * dy <= radius * radius
    )


def disk_half_widths(radius: int) -> list[int]:
    """Half-width of the footprint's run of cells in each row dy = -radius..radius."""
    return [math.isqrt(radius * radius - dy * dy) for dy in range(-radius, radius + 1)]


def flat_offsets(offsets: tuple[tuple[int, int], ...] | list[tuple[int, int]], stride: int) -> np.ndarray:
    """Flat index offsets of cell offsets in an array whose rows are ``stride`` long."""
    return np.array([dy * stride + dx for dx, dy in offsets], dtype=np.intp)


def crescent_offsets(radius: int, shift: tuple[int, int]) -> list[tuple[int, int]]:
    """Cells of the footprint at ``shift`` that the footprint at the origin lacks.

    Offsets are relative to the *shifted* centre: this is the "field in front"
    a move by ``shift`` would sweep (paper, section III-A).
    """
    sx, sy = shift
    r2 = radius * radius
    out = []
    for dx, dy in disk_offsets(radius):
        ox, oy = dx + sx, dy + sy  # the same cell seen from the old centre
        if ox * ox + oy * oy > r2:
            out.append((dx, dy))
    return out


def strip_offsets(radius: int, heading: int, depth: int) -> tuple[list[tuple[int, int]], list[int]]:
    """The band ahead of the footprint, ``depth`` cell steps along ``heading``, nearest cells first.

    Returns the cell offsets (from the robot's centre) that the footprint at
    1, 2, ..., ``depth`` cell steps covers and the footprint at 0 does not,
    ordered by the first step k that covers them, and ``upto[k]``: how many of
    them steps 1..k cover (``upto[0] = 0``).
    """
    dx, dy = HEADING_DIRS[heading]
    seen = set(disk_offsets(radius))
    out: list[tuple[int, int]] = []
    upto = [0]
    for k in range(1, depth + 1):
        for ox, oy in disk_offsets(radius):
            c = (ox + k * dx, oy + k * dy)
            if c not in seen:
                seen.add(c)
                out.append(c)
        upto.append(len(out))
    return out, upto


@cache
def disk_mask(radius: int) -> np.ndarray:
    """``m[dy + r, dx + r]``: whether cell offset (dx, dy) is in the footprint (:func:`disk_offsets`; read-only)."""
    m = np.zeros((2 * radius + 1, 2 * radius + 1), dtype=bool)
    for dx, dy in disk_offsets(radius):
        m[dy + radius, dx + radius] = True
    m.flags.writeable = False
    return m


@cache
def overlap_table(radius: int) -> np.ndarray:
    """``t[dy + 2r, dx + 2r]``: whether footprints whose centres are (dx, dy) cells apart share a cell (read-only)."""
    n = 4 * radius + 1
    t = np.zeros((n, n), dtype=bool)
    for ax, ay in disk_offsets(radius):
        for bx, by in disk_offsets(radius):
            t[ay - by + 2 * radius, ax - bx + 2 * radius] = True
    t.flags.writeable = False
    return t


def dilate(mask: np.ndarray, radius: int) -> np.ndarray:
    """Cells whose disk of ``radius`` (footprint shape) meets ``mask``.

    Separable: the mask dilated horizontally by each half-width the disk has
    (grown one cell at a time, 2 shifted ORs per cell), then, per row offset,
    the dilation of that row's half-width shifted into place. Cells beyond the
    array's edge count as not in ``mask``.
    """
    h, w = mask.shape
    widths = disk_half_widths(radius)
    runs = {}
    cur = mask
    for hw in range(max(widths) + 1):
        if hw:
            nxt = cur.copy()
            nxt[:, 1:] |= cur[:, :-1]
            nxt[:, :-1] |= cur[:, 1:]
            cur = nxt
        runs[hw] = cur  # any(mask[y, x - hw : x + hw + 1])
    out = np.zeros((h, w), dtype=bool)
    for dy, hw in zip(range(-radius, radius + 1), widths, strict=True):
        run = runs[hw]
        if dy >= 0:  # out[y, x] |= run[y + dy, x]
            out[: h - dy] |= run[dy:]
        else:
            out[-dy:] |= run[: h + dy]
    return out


def dilate_grid(
    points: np.ndarray, origin: tuple[int, int], spacing: int, shape: tuple[int, int], radius: int
) -> np.ndarray:
    """:func:`dilate` of a mask that is True only on a regular grid, at a tenth of the cost.

    ``points[i, j]`` stands for cell ``(origin[0] + spacing * i, origin[1] + spacing * j)``
    of an array of ``shape``; only the grid rows are dilated horizontally, then
    each is OR-ed into the ``2 * radius + 1`` rows its footprints cover.
    """
    h, w = shape
    oy, ox = origin
    nr, nc = points.shape
    rows = np.zeros((nr, w + 2 * radius + 1), dtype=np.int32)
    rows[:, radius + ox + spacing * np.arange(nc)] = points
    cs = np.zeros((nr, w + 2 * radius + 2), dtype=np.int32)
    np.cumsum(rows, axis=1, out=cs[:, 1:])  # cs[:, radius + x + 1]: points in columns up to x
    runs: dict[int, np.ndarray] = {}
    out = np.zeros(shape, dtype=bool)
    ys0 = oy + spacing * np.arange(nr)
    for dy, hw in zip(range(-radius, radius + 1), disk_half_widths(radius), strict=True):
        run = runs.get(hw)
        if run is None:  # any point in columns x - hw .. x + hw
            run = runs[hw] = (cs[:, radius + hw + 1 : radius + hw + 1 + w] - cs[:, radius - hw : radius - hw + w]) > 0
        ys = ys0 + dy
        ok = (ys >= 0) & (ys < h)
        out[ys[ok]] |= run[ok]
    return out


def _run_labels(free: np.ndarray) -> np.ndarray:
    """Label maximal horizontal runs of True cells (0 = not free). Rows must end in False."""
    start = free.copy()
    start[:, 1:] &= ~free[:, :-1]
    labels = np.cumsum(start.ravel(), dtype=np.int64).reshape(free.shape)
    labels *= free
    return labels


def flood_fill(free: np.ndarray, seed: tuple[int, int]) -> np.ndarray:
    """4-connected component of ``free`` containing ``seed`` = (row, col).

    Alternates whole-run propagation along rows and columns, so the number of
    passes is the number of turns of the longest shortest path, not its length.
    ``free`` must be False on its border.
    """
    if not free[seed]:
        return np.zeros_like(free)
    row_lab = _run_labels(free)
    col_lab = _run_labels(free.T).T
    n_row, n_col = int(row_lab.max()) + 1, int(col_lab.max()) + 1
    reached = np.zeros_like(free)
    reached[seed] = True
    count = 1
    while True:
        hit = np.bincount(row_lab[reached], minlength=n_row) > 0
        hit[0] = False
        reached = hit[row_lab]
        hit = np.bincount(col_lab[reached], minlength=n_col) > 0
        hit[0] = False
        reached = hit[col_lab]
        new_count = int(np.count_nonzero(reached))
        if new_count == count:
            return reached
        count = new_count


def euler4(free: np.ndarray) -> int:
    """Euler number of ``free`` (4-connected components minus holes), by Gray's 2 x 2 quad counts.

    ``free`` must be False on its border (the background is then one 8-connected set around it).
    """
    a, b, c, d = free[:-1, :-1], free[:-1, 1:], free[1:, :-1], free[1:, 1:]
    n = a.astype(np.int8) + b + c + d
    q1 = int(np.count_nonzero(n == 1))
    q3 = int(np.count_nonzero(n == 3))
    qd = int(np.count_nonzero((n == 2) & (a == d)))  # two on a diagonal
    return (q1 - q3 + 2 * qd) // 4


def lattice_reach(
    free: np.ndarray,
    seed: tuple[int, int],
    shifts: list[tuple[int, int]],
    allowed: list[np.ndarray] | None = None,
) -> np.ndarray:
    """Cells reachable from ``seed`` by repeated cell ``shifts`` through ``free`` cells; with ``allowed`` (one
    mask per shift), shift k only from the cells where ``allowed[k]`` holds (the move itself is clear)."""
    reached = np.zeros_like(free)
    reached[seed] = True
    frontier = reached.copy()
    h, w = free.shape
    while frontier.any():
        grown = np.zeros_like(free)
        for k, (dx, dy) in enumerate(shifts):
            ys, yd = (slice(0, h - dy), slice(dy, h)) if dy >= 0 else (slice(-dy, h), slice(0, h + dy))
            xs, xd = (slice(0, w - dx), slice(dx, w)) if dx >= 0 else (slice(-dx, w), slice(0, w + dx))
            grown[yd, xd] |= frontier[ys, xs] if allowed is None else frontier[ys, xs] & allowed[k][ys, xs]
        frontier = grown & free & ~reached
        reached |= frontier
    return reached


def _steps_down(grid: np.ndarray) -> np.ndarray:
    """``k[q, c]``: rows from row q down to the first True row below it in column c (int16).

    The first True row at or below each row is a suffix minimum down the columns, taken by doubling:
    log2(rows) elementwise minima between two buffers, several times faster than ``np.minimum.accumulate``.
    """
    rows = grid.shape[0]
    big = np.int16(np.iinfo(np.int16).max)
    a = np.multiply(grid, (np.arange(rows, dtype=np.int16) - big)[:, None], dtype=np.int16)
    a += big  # the row index where True, "never" elsewhere (np.where is 20 times slower here)
    b = np.empty_like(a)
    span = 1
    while span < rows:  # a[q] = min(first[q : q + span]) -> min(first[q : q + 2 span])
        np.minimum(a[:-span], a[span:], out=b[:-span])
        b[-span:] = a[-span:]
        a, b = b, a
        span *= 2
    k = b  # reuse the spare buffer
    np.subtract(a[1:], np.arange(rows - 1, dtype=np.int16)[:, None], out=k[:-1])
    k[-1] = 1
    return k


def ray_steps(blocked: np.ndarray) -> np.ndarray:
    """For each heading, lattice steps from each cell to the first blocked cell.

    Returns an int16 array of shape (8, H * W), heading-major over the flat
    cells: ``k[h, y * W + x]`` is the smallest k >= 1 with
    ``blocked[y + k*dy, x + k*dx]``. ``blocked`` must be True on its border, so
    that every ray of an inner cell ends inside the array (the values of border
    cells are meaningless), and H, W < 32768.

    Each heading is turned into "down the rows" of a 2-D view: a transpose for
    east and west, a flip for north, and for the diagonals the flat array
    reshaped to width W +- 1, where one row down is one diagonal step. The
    next blocked cell below is then a cumulative minimum down the columns.
    """
    h, w = blocked.shape
    if max(h, w) >= 2**15:
        raise ValueError(f"ray_steps needs arrays under 32768 cells a side, got {blocked.shape}")
    n = h * w
    flat = blocked.ravel()
    out = np.empty((8, n), dtype=np.int16)
    bt = np.ascontiguousarray(blocked.T)
    for hd, (dx, dy) in enumerate(HEADING_DIRS):
        if dy == 0:  # east / west: rows of the transposed array
            k = _steps_down(bt if dx > 0 else bt[::-1])
            out[hd].reshape(h, w)[...] = (k if dx > 0 else k[::-1]).T
            continue
        o = dy * w + dx
        src = flat if o > 0 else flat[::-1]
        o = abs(o)
        rows = -(-n // o)
        if rows * o == n:
            grid = src.reshape(rows, o)
        else:
            grid = np.ones(rows * o, dtype=bool)
            grid[:n] = src
            grid = grid.reshape(rows, o)
        k = _steps_down(grid).ravel()[:n]
        out[hd] = k if src is flat else k[::-1]
    return out


def bit_at(bits: np.ndarray, row: Any, cells: Any) -> Any:
    """Bit ``cells`` of row ``row`` of ``bits`` (rows packed little-endian by ``np.packbits``), as bools; scalars
    or arrays (``sweep_env.kernels._bit`` is its compiled twin)."""
    return (bits[row, cells >> 3] >> (cells & 7)) & 1 == 1


def step_scale(heading: int) -> float:
    """Length in px of one lattice cell step along ``heading``: 1 on the axes, sqrt 2 on diagonals."""
    dx, dy = HEADING_DIRS[heading % 8]
    return SQRT2 if dx and dy else 1.0
