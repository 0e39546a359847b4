"""Counter-based noise: every draw a pure function of (episode noise seed, step, robot, lane).

A noisy episode draws one 64-bit noise seed from the env's generator at reset (only when some noise is on, so a
noise-free env's generator is used exactly as before). Draw ``lane`` of robot ``robot`` at team step ``t`` is
SplitMix64's output at position ``counter = (t * MAX_ROBOTS + robot) * LANES + lane`` of the stream keyed by
that seed. No draw depends on which draws came before it, so the vector env computes every env's noise of a
step in one batched call and a single env computes the same numbers one by one; they agree bit for bit.

Lanes of one (step, robot):

* 0, 1: motion noise, one Box-Muller pair: the step length's deviate (cosine branch) and the heading drift's
  (sine branch);
* 2, 3 and 4, 5: sensor noise, two pairs: front (cosine of 2-3), left (sine of 2-3), right (cosine of 4-5);
* 6: the swept flag's misread, a uniform.

Uniforms are ``(bits >> 11) + 0.5`` times 2**-53, in (0, 1). Normal deviates are Box-Muller's
``sqrt(-2 log u1) * cos(2 pi u2)`` (and ``sin``), with the C library's ``log``, ``cos`` and ``sin`` (Python's
``math``), which the compiled kernels call too (``sweep_env.kernels`` checks that they agree before it is used).
NumPy's own ``log`` is a SIMD kernel that differs from the C library's in the last bit of about 0.3 % of values,
so it is not used for noise.

The step index ``t`` counts the episode's steps: 0 for the observation at reset, t for step t's move and the
observation after it.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

LANES = 8
MAX_ROBOTS = 16
"""Robots a counter leaves room for per step (the multi-robot env's limit)."""
MOTION, SENSOR, FLIP = 0, 2, 6
"""The first lane of each kind of draw."""

_MASK = (1 << 64) - 1
_GOLDEN = 0x9E3779B97F4A7C15
_M1, _M2 = 0xBF58476D1CE4E5B9, 0x94D049BB133111EB
_TWO_PI = 2.0 * math.pi
_UNIT = 2.0**-53


def draw_seed(rng: np.random.Generator) -> int:
    """A new episode's noise seed, drawn from the env's generator."""
    return int(rng.integers(0, 2**63))


def _bits(seed: int, counter: int) -> int:
    """SplitMix64's output at ``counter`` of the stream ``seed`` (Python ints, wrapped to 64 bits)."""
    z = (seed + (counter + 1) * _GOLDEN) & _MASK
    z = ((z ^ (z >> 30)) * _M1) & _MASK
    z = ((z ^ (z >> 27)) * _M2) & _MASK
    return z ^ (z >> 31)


def uniform(seed: int, t: int, robot: int, lane: int) -> float:
    """One uniform in (0, 1): lane ``lane`` of robot ``robot`` at step ``t``."""
    return ((_bits(seed, (t * MAX_ROBOTS + robot) * LANES + lane) >> 11) + 0.5) * _UNIT


def normal_pair(seed: int, t: int, robot: int, lane: int) -> tuple[float, float]:
    """Two standard normal deviates from lanes ``lane`` and ``lane + 1`` (Box-Muller: cosine, sine)."""
    u1, u2 = uniform(seed, t, robot, lane), uniform(seed, t, robot, lane + 1)
    r = math.sqrt(-2.0 * math.log(u1))
    angle = _TWO_PI * u2
    return r * math.cos(angle), r * math.sin(angle)


def sensor_normals(seed: int, t: int, robot: int) -> tuple[float, float, float]:
    """The front, left and right sensors' standard normal deviates."""
    front, left = normal_pair(seed, t, robot, SENSOR)
    right, _ = normal_pair(seed, t, robot, SENSOR + 2)
    return front, left, right


class Deviates(NamedTuple):
    """One step's noise of n envs (robot 0): each an (n,) array."""

    z_len: np.ndarray
    """The step length's standard normal deviate (lanes 0-1)."""
    z_ang: np.ndarray
    """The heading drift's (lanes 0-1)."""
    sensor: np.ndarray
    """(n, 3): the front, left and right sensors' (lanes 2-5)."""
    flip: np.ndarray
    """The swept flag's misread uniform (lane 6)."""
    raw: np.ndarray
    """(n, 6): the columns z_len, z_ang, the three sensor deviates and flip (the others are views of it)."""


def deviates(seeds: np.ndarray, steps: np.ndarray) -> Deviates:
    """This step's :class:`Deviates` of every env (seed ``seeds[j]``, step ``steps[j]``), env by env with the
    scalar functions above. ``sweep_env.kernels.deviates`` is its compiled twin."""
    n = len(seeds)
    out = np.empty((n, 6))
    for j in range(n):
        seed, t = int(seeds[j]), int(steps[j])
        out[j, 0:2] = normal_pair(seed, t, 0, MOTION)
        out[j, 2:5] = sensor_normals(seed, t, 0)
        out[j, 5] = uniform(seed, t, 0, FLIP)
    return Deviates(out[:, 0], out[:, 1], out[:, 2:5], out[:, 5], out)
