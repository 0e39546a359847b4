"""Continuous steering (``action_mode="continuous"``): turns, moves and range readings at any heading.

The lattice modes move the robot by one of eight integer cell vectors and read the sensors from tables built
per lattice heading. With continuous steering the heading is a real angle, so the same rules are applied to
the segment itself, cell by cell (a grid traversal, Amanatides and Woo 1987):

* **Moves** (the move rule of docs/paper-notes.md): a move is blocked exactly when some cell that the centre
  passes through on its way, or ends in, is not one where the body fits (``Layout.reach``); through a cell
  corner it passes into the diagonal cell. Every lattice move obeys the same rule at its lattice cell steps.
* **Band readings**: the distance the centre travels along the sensor's direction before it enters a cell
  where the body would not fit. **Ray readings**: the distance before the centre line enters an obstacle
  cell, less the radius (from the robot's edge).
* Readings beyond ``far_range`` read ``far_range`` (the bucket "none").

Every function is plain Python on floats, one copy for the single env and the vector env, so both give the
same trajectories bit for bit. Field coordinates: x to the right, y down, a heading in degrees
counter-clockwise from east (``45 * h`` for lattice heading ``h``).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import Any

import numpy as np
from gymnasium import spaces

RAD = math.pi / 180.0


def action_space(cfg: Any) -> spaces.Space:
    """``Discrete(3)``, or ``Box(-1, 1, (2,), float32)`` under ``action_mode="continuous"`` (forward, turn)."""
    if cfg.continuous:
        return spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
    return spaces.Discrete(3)


def steering_action(action: Any) -> tuple[float, float]:
    """A continuous action as (forward, turn) floats, checked: two finite numbers in [-1, 1]."""
    try:
        a = None if isinstance(action, str | bytes) else np.asarray(action, dtype=np.float64)
    except (TypeError, ValueError):
        a = None
    if a is None or a.shape != (2,) or not np.isfinite(a).all() or (np.abs(a) > 1.0).any():
        raise ValueError(f"action must be two numbers in [-1, 1] (forward, turn), got {action!r}")
    return float(a[0]), float(a[1])


def turned(angle: float, turn: float, max_turn: float) -> float:
    """The heading after a turn of ``turn`` (in [-1, 1]) times ``max_turn`` degrees, in [0, 360)."""
    a = (angle + turn * max_turn) % 360.0
    return a if a < 360.0 else 0.0  # a tiny negative angle rounds to 360.0


def distance_of(forward: float, step_length: int) -> float:
    """The forward distance in px of an action's first component ``forward`` in [-1, 1]: (forward + 1) / 2 of one
    ``step_length`` (-1 turns in place, 1 moves a whole step)."""
    return (forward + 1.0) * 0.5 * step_length


def lattice_heading(angle: float) -> int:
    """The lattice heading (0-7) nearest ``angle`` degrees (a tie goes counter-clockwise): the one the front field
    of S'_t and the egocentric maps' orientation use."""
    return math.floor(angle / 45.0 + 0.5) % 8


TIE = 1e-9
"""Entries into a column and a row closer than this (px along the segment) are one entry through the corner."""


def cells_along(x: float, y: float, dx: float, dy: float, length: float) -> Iterator[tuple[int, int, float]]:
    """The cells (col, row, t) that the segment from (x, y) along the unit vector (dx, dy) enters, in order, ``t``
    its length at the entry, up to ``length`` (the start cell is not included). A segment through a cell corner
    goes into the diagonal cell; the two cells it only touches at that point are not entered."""
    col, row = math.floor(x), math.floor(y)
    inf = math.inf
    step_c = 1 if dx > 0 else -1
    step_r = 1 if dy > 0 else -1
    next_c = ((col + 1 - x) / dx if dx > 0 else (x - col) / -dx) if dx != 0.0 else inf
    next_r = ((row + 1 - y) / dy if dy > 0 else (y - row) / -dy) if dy != 0.0 else inf
    delta_c = 1.0 / abs(dx) if dx != 0.0 else inf
    delta_r = 1.0 / abs(dy) if dy != 0.0 else inf
    while True:
        if abs(next_c - next_r) <= TIE:  # through a corner: into the diagonal cell, as a lattice diagonal step
            t = next_c if next_c > next_r else next_r
            col += step_c
            row += step_r
            next_c += delta_c
            next_r += delta_r
        elif next_c < next_r:
            t = next_c
            col += step_c
            next_c += delta_c
        else:
            t = next_r
            row += step_r
            next_r += delta_r
        if t > length:
            return
        yield col, row, t


def move(reach: np.ndarray, stride: int, pad: int, x: float, y: float, nx: float, ny: float) -> tuple[int, bool]:
    """A move of the centre from (x, y) to (nx, ny): the padded flat cell it ends in and whether it is blocked
    (some cell it enters is not in ``reach``, the flat padded mask of cells where the body fits)."""
    ex, ey = nx - x, ny - y
    length = math.hypot(ex, ey)
    end = (math.floor(ny) + pad) * stride + math.floor(nx) + pad
    if length == 0.0:
        return end, False
    ux, uy = ex / length, ey / length
    for col, row, _ in cells_along(x, y, ux, uy, length):
        if not reach[(row + pad) * stride + col + pad]:
            return end, True
    return end, False


def reading(
    mask: np.ndarray,
    stop: bool,
    stride: int,
    pad: int,
    x: float,
    y: float,
    angle: float,
    offset: float,
    far_range: float,
) -> float:
    """One range sensor at (x, y) pointing ``angle`` degrees: the distance in px at which its centre line enters a
    cell where the flat padded ``mask`` is ``stop``, less ``offset``; ``far_range`` if none is that near (a ray:
    ``mask`` the obstacles, ``stop`` True; a band: ``mask`` the cells where the body fits, ``stop`` False)."""
    a = angle * RAD
    dx, dy = math.cos(a), -math.sin(a)
    for col, row, t in cells_along(x, y, dx, dy, far_range + offset):
        if mask[(row + pad) * stride + col + pad] == stop:
            return min(t - offset, far_range)
    return far_range


def readings(
    mask: np.ndarray, stop: bool, stride: int, pad: int, x: float, y: float, angle: float, offset: float, far: float
) -> list[float]:
    """The front, left (+90 degrees) and right (-90 degrees) sensors' :func:`reading`."""
    return [reading(mask, stop, stride, pad, x, y, angle + turn, offset, far) for turn in SENSOR_TURNS]


SENSOR_TURNS = (0.0, 90.0, -90.0)
"""The front, left and right sensors' directions relative to the heading, degrees."""


def seen_cells(
    shape: tuple[int, int], pad: int, x: float, y: float, angle: float, dist: float, offset: float, far_range: float
) -> tuple[list[int], int]:
    """What a sensor that reported ``dist`` px shows the egocentric maps: the robot's own cell and the cells its
    centre line enters before that distance (at most ``far_range``, and inside the padded ``shape``), and the
    cell it enters there (-1 at or beyond ``far_range``: nothing met)."""
    a = angle * RAD
    dx, dy = math.cos(a), -math.sin(a)
    rows, stride = shape
    entered = []
    for col, row, _ in cells_along(x, y, dx, dy, min(max(dist, 0.0), far_range) + offset):
        if not (0 <= row + pad < rows and 0 <= col + pad < stride):
            break
        entered.append((row + pad) * stride + col + pad)
    hit = entered.pop() if dist < far_range and entered else -1
    return [(math.floor(y) + pad) * stride + math.floor(x) + pad, *entered], hit
