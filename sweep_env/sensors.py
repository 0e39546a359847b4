"""Sensor readings and the 54-state observation code (paper, section IV).

One copy of each sensing rule, for the single, vector and multi-robot envs (scalars or NumPy arrays):
the sensor directions (:data:`SENSOR_DIRS`), the distance of a reading (:func:`distance`), its bucket
(:func:`reading`) and the state code (:func:`state_code`).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

NONE, FAR, CLOSE = 0, 1, 2
READING_NAMES = ("none", "far", "close")
N_READINGS = 3
N_STATES = N_READINGS**3 * 2  # 54
N_STATES_NO_ALPHA = N_READINGS**3  # 27


def directions(heading: int) -> tuple[int, int, int]:
    """Headings of the front, left (+90 degrees) and right (-90 degrees) sensors of a robot facing ``heading``."""
    return heading, (heading + 2) % 8, (heading - 2) % 8


SENSOR_DIRS = np.array([directions(h) for h in range(8)], dtype=np.int64)
"""``SENSOR_DIRS[h]``: :func:`directions` of heading ``h`` as an (8, 3) array, for batched look-ups."""
SENSOR_DIRS.flags.writeable = False


class Observation(NamedTuple):
    """A decoded observation: three readings (0 none, 1 far, 2 close) and alpha."""

    front: int
    left: int
    right: int
    alpha: int


def distance(steps: Any, scale: Any, offset: float) -> Any:
    """Sensor distance in px of a reading of ``steps`` lattice cell steps of ``scale`` px each.

    Band model (``offset`` 0): the footprint meets the k-th cell's edge after k - 1/2 cell steps (axis: 1 px,
    diagonal: sqrt 2 px each). Ray model: the same on the centre line, less the radius (``offset``).
    """
    return (steps - 0.5) * scale - offset


def steps_of(dist: float, scale: float, offset: float) -> int:
    """The inverse of :func:`distance`, rounded to whole cell steps and at least 1 (a noisy reading's steps)."""
    return max(1, round((dist + offset) / scale + 0.5))


def reading(distance: float, close_range: float, far_range: float) -> int:
    """Bucket a distance: ``close`` below close_range, ``far`` below far_range, else ``none``."""
    return CLOSE if distance < close_range else FAR if distance < far_range else NONE


def state_code(front: Any, left: Any, right: Any, alpha: Any) -> Any:
    """The observation index ``((front * 3 + left) * 3 + right) * 2 + alpha`` (ints or integer arrays)."""
    return ((front * 3 + left) * 3 + right) * 2 + alpha


def encode_obs(front: int, left: int, right: int, alpha: int) -> int:
    """The observation index of three readings and alpha, in [0, 54) (:func:`state_code`, checked)."""
    for name, v, hi in (("front", front, 2), ("left", left, 2), ("right", right, 2), ("alpha", alpha, 1)):
        if not (isinstance(v, int) and 0 <= v <= hi):
            raise ValueError(f"{name} must be an integer in [0, {hi}], got {v!r}")
    return state_code(front, left, right, alpha)


def decode_obs(obs: int) -> Observation:
    """Inverse of :func:`encode_obs`."""
    obs = int(obs)
    if not 0 <= obs < N_STATES:
        raise ValueError(f"obs must be in [0, {N_STATES}), got {obs}")
    alpha = obs % 2
    rest = obs // 2
    return Observation(rest // 9, (rest // 3) % 3, rest % 3, alpha)


def describe_obs(obs: int) -> str:
    """Human-readable form, e.g. ``'F=close L=none R=far swept=1'``."""
    o = decode_obs(obs)
    return f"F={READING_NAMES[o.front]} L={READING_NAMES[o.left]} R={READING_NAMES[o.right]} swept={o.alpha}"
