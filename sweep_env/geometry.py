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


def heading_vector(heading: int, length: float) -> tuple[float, float]:
    """Displacement (dx, dy) of a move of ``length`` px along ``heading``."""
    dx, dy = HEADING_DIRS[heading % 8]
    if dx and dy:
        s = length / SQRT2
        return dx * s, dy * s
    return float(dx * length), float(dy * length)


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


def nominal_shifts(step_length: float, heading: int) -> list[tuple[int, int]]:
    """Every cell shift a noise-free forward move along ``heading`` can produce.

    The robot's centre is continuous, so a move by ``(vx, vy)`` shifts the cell
    by ``floor(frac + v)``: one of at most two integers per axis.
    """
    vx, vy = heading_vector(heading, step_length)

    def options(v: float) -> set[int]:
        return {math.floor(v), math.floor(v + 1.0 - 1e-12)} if v != int(v) else {int(v)}

    return sorted((a, b) for a in options(vx) for b in options(vy))


def max_forward_gain(radius: int, step_length: float) -> int:
    """Delta S_max of eq. (3) in cells: the largest crescent of a noise-free forward move."""
    return max(len(crescent_offsets(radius, s)) for h in range(8) for s in nominal_shifts(step_length, h))


def dilate(mask: np.ndarray, radius: int) -> np.ndarray:
    """Cells whose disk of ``radius`` (footprint shape) meets ``mask``.

    Separable: a horizontal run test per row offset via prefix sums, then an OR
    over the row offsets. Cells within ``radius`` of the array edge stay False
    unless hit from inside; callers pad arrays so this never matters.
    """
    h, w = mask.shape
    cs = np.zeros((h, w + 1), dtype=np.int32)
    np.cumsum(mask, axis=1, out=cs[:, 1:])
    out = np.zeros((h, w), dtype=bool)
    for dy, hw in zip(range(-radius, radius + 1), disk_half_widths(radius), strict=True):
        # run[y, x] = any(mask[y, x - hw : x + hw + 1]) for hw <= x < w - hw
        run = np.zeros((h, w), dtype=bool)
        run[:, hw : w - hw] = (cs[:, 2 * hw + 1 :] - cs[:, : w - 2 * hw]) > 0
        # out[y, x] |= run[y + dy, x]
        if dy >= 0:
            out[: h - dy] |= run[dy:]
        else:
            out[-dy:] |= run[: h + dy]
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


def lattice_reach(free: np.ndarray, seed: tuple[int, int], shifts: list[tuple[int, int]]) -> np.ndarray:
    """Cells reachable from ``seed`` by repeated cell ``shifts`` through ``free`` cells."""
    reached = np.zeros_like(free)
    reached[seed] = True
    frontier = reached.copy()
    h, w = free.shape
    while frontier.any():
        grown = np.zeros_like(free)
        for dx, dy in shifts:
            ys, yd = (slice(0, h - dy), slice(dy, h)) if dy >= 0 else (slice(-dy, h), slice(0, h + dy))
            xs, xd = (slice(0, w - dx), slice(dx, w)) if dx >= 0 else (slice(-dx, w), slice(0, w + dx))
            grown[yd, xd] |= frontier[ys, xs]
        frontier = grown & free & ~reached
        reached |= frontier
    return reached


def ray_steps(blocked: np.ndarray) -> np.ndarray:
    """For each heading, lattice steps from each cell to the first blocked cell.

    Returns an int32 array of shape (8, H, W): ``k[h, y, x]`` is the smallest
    k >= 1 with ``blocked[y + k*dy, x + k*dx]``. Cells on the border get 1
    (rays there would leave the array; the padded border is all wall).
    """
    h, w = blocked.shape
    out = np.ones((8, h, w), dtype=np.int32)
    for hd, (dx, dy) in enumerate(HEADING_DIRS):
        k = out[hd]
        # Sweep against the ray direction so each cell's successor is already done.
        if dx != 0:
            cols = range(w - 2, 0, -1) if dx > 0 else range(1, w - 1)
            for x in cols:
                nb = blocked[:, x + dx]
                nk = k[:, x + dx]
                if dy == 0:
                    k[:, x] = np.where(nb, 1, nk + 1)
                elif dy > 0:
                    k[:-1, x] = np.where(nb[1:], 1, nk[1:] + 1)
                else:
                    k[1:, x] = np.where(nb[:-1], 1, nk[:-1] + 1)
        else:
            rows = range(h - 2, 0, -1) if dy > 0 else range(1, h - 1)
            for y in rows:
                k[y] = np.where(blocked[y + dy], 1, k[y + dy] + 1)
    return out


def ray_distances(steps: np.ndarray) -> np.ndarray:
    """Distance (px) to the first blocked cell, per heading, from ``ray_steps``.

    From a cell centre, an axis ray meets the k-th cell's edge after k - 1/2 px,
    a diagonal ray its corner after (k - 1/2) * sqrt(2) px.
    """
    scale = np.array([SQRT2 if dx and dy else 1.0 for dx, dy in HEADING_DIRS])
    return ((steps - 0.5) * scale[:, None, None]).astype(np.float32)
