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

from typing import NamedTuple

import numpy as np

try:
    import numba
except ImportError:  # the fast extra is not installed: the NumPy path only
    numba = None

BACKENDS = ("auto", "numpy", "numba")


class Tables(NamedTuple):
    """What the kernels read of a vector env: its flat state and layout tables, and the robot's geometry."""

    flat_state: np.ndarray
    base: np.ndarray
    band: np.ndarray
    reach: np.ndarray
    table_base: np.ndarray
    reach_base: np.ndarray
    ncells: int
    move_flat: np.ndarray
    move_cells: np.ndarray
    move_dx: np.ndarray
    move_dy: np.ndarray
    footprint: np.ndarray
    front: np.ndarray
    front_len: np.ndarray


AVAILABLE = numba is not None


def resolve(backend: str) -> bool:
    """Whether a vector env with ``backend`` uses the kernels; a clear error for a bad or unmet choice."""
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {', '.join(map(repr, BACKENDS))}, got {backend!r}")
    if backend == "numba" and not AVAILABLE:
        raise ImportError("backend='numba' needs numba: pip install 'sweepfield[fast]' (or backend='numpy')")
    return AVAILABLE and backend != "numpy"


def _sweep(flat_state: np.ndarray, origins: np.ndarray, footprint: np.ndarray, gain: np.ndarray) -> None:
    """Mark the footprint at each origin swept (state 2); gain[k]: its cells that were unswept (state 1)."""
    for k in range(origins.shape[0]):
        gain[k] = _sweep_one(flat_state, origins[k], footprint)


def _sweep_one(flat_state: np.ndarray, origin: int, footprint: np.ndarray) -> int:
    g = 0
    for f in footprint:
        j = origin + f
        if flat_state[j] == 1:
            g += 1
        flat_state[j] = 2
    return g


def _blocked(t: Tables, i: int, h: int, c: int) -> bool:
    """Field.blocked: the body would touch an obstacle along the move (vector env's _blocked, one env)."""
    return (
        t.band[t.table_base[i] + h * t.ncells + c] <= t.move_cells[h]
        or not t.reach[t.reach_base[i] + c + t.move_flat[h]]
    )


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
        if not fwd[i]:
            continue
        h, c = heading[i], cell[i]
        if _blocked(t, i, h, c):
            continue
        c += t.move_flat[h]
        cell[i] = c
        x[i] += t.move_dx[h]
        y[i] += t.move_dy[h]
        moved[i] = True
        gain[i] = _sweep_one(t.flat_state, t.base[i] + c, t.footprint)
        swept[i] += gain[i]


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
    its forward move is blocked."""
    state, front = t.flat_state, t.front
    for j in range(envs.shape[0]):
        i = envs[j]
        h, c = heading[i], cell[i]
        blocked[j] = _blocked(t, i, h, c)
        o = t.base[i] + c
        total = 0
        odd = 0
        for k in range(t.front_len[h]):
            v = state[o + front[h, k]]
            total += v
            odd += v & 1
        sweepable[j] = (total + odd) // 2
        unswept[j] = odd


if numba is not None:
    _jit = numba.njit(cache=True, nogil=True)
    _sweep_one, _blocked = _jit(_sweep_one), _jit(_blocked)
    _sweep, _forward, _front_counts = _jit(_sweep), _jit(_forward), _jit(_front_counts)


def sweep(flat_state: np.ndarray, origins: np.ndarray, footprint: np.ndarray) -> np.ndarray:
    """The cells each footprint newly swept (int64), the footprints marked swept in ``flat_state``."""
    gain = np.empty(len(origins), dtype=np.int64)
    _sweep(flat_state, origins, footprint, gain)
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
