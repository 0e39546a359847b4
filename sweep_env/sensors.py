"""Sensor readings and the 54-state observation code (paper, section IV)."""

from __future__ import annotations

from typing import NamedTuple

NONE, FAR, CLOSE = 0, 1, 2
READING_NAMES = ("none", "far", "close")
N_READINGS = 3
N_STATES = N_READINGS**3 * 2  # 54
N_STATES_NO_ALPHA = N_READINGS**3  # 27

# Sensor directions relative to the heading, in 45-degree steps: front, left (+90), right (-90).
SENSOR_OFFSETS = (0, 2, -2)


class Observation(NamedTuple):
    """A decoded observation: three readings (0 none, 1 far, 2 close) and alpha."""

    front: int
    left: int
    right: int
    alpha: int


def reading(distance: float, close_range: float, far_range: float) -> int:
    """Bucket a distance: ``close`` below close_range, ``far`` below far_range, else ``none``."""
    return CLOSE if distance < close_range else FAR if distance < far_range else NONE


def encode_obs(front: int, left: int, right: int, alpha: int) -> int:
    """The observation index: ``((front * 3 + left) * 3 + right) * 2 + alpha`` in [0, 54)."""
    for name, v, hi in (("front", front, 2), ("left", left, 2), ("right", right, 2), ("alpha", alpha, 1)):
        if not (isinstance(v, int) and 0 <= v <= hi):
            raise ValueError(f"{name} must be an integer in [0, {hi}], got {v!r}")
    return ((front * 3 + left) * 3 + right) * 2 + alpha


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
