"""Observation modes for deep RL (``obs_mode``): what each one shows and what it assumes the robot knows.

* ``"discrete"`` (default): the paper's ``Discrete(54)`` state (:func:`sweep_env.encode_obs`).
* ``"features"``: ``Box(7,)`` float32: the front, left and right distances divided by ``far_range`` and
  clipped to [0, 1], S'_t, sin and cos of the heading, and alpha (as observed, with ``swept_flip_prob``).
  It assumes what the paper's robot knows, with the distances unbucketed.
* ``"egocentric"``: ``Dict(maps=Box(0, 255, (9, 36, 36), uint8), features=...)``. The maps are crops of
  36 x 36 cells around the robot, at 1, 4 and 16 px per cell, turned so that the robot faces up (row 0 is
  ahead), each with three channels: the swept share, the share of obstacles the robot has sensed, and the
  share it knows nothing of (0 to 255). They assume the robot knows where it has been (its swept map) and
  what its sensors have shown: free cells along each sensor's band up to the obstacle or the far range, and
  the obstacle cells the band runs into (from noise-free readings). Beyond the field's padding a cell reads
  as obstacle.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from gymnasium import spaces

from sweep_env import geometry, sensors
from sweep_env.config import SweepConfig

EGO_SIZE = 36  # cells a side: the smallest image Stable-Baselines3's NatureCNN takes
EGO_SCALES = (1, 4, 16)  # px per cell
EGO_CHANNELS = ("swept", "obstacle", "unknown")
FEATURES = ("front", "left", "right", "front_swept", "sin_heading", "cos_heading", "alpha")
UNKNOWN, FREE, OBSTACLE = 0, 1, 2

_ANGLES = [math.radians(45.0 * h) for h in range(8)]
_SIN = np.array([math.sin(a) for a in _ANGLES], dtype=np.float32)
_COS = np.array([math.cos(a) for a in _ANGLES], dtype=np.float32)
_SIN[[0, 4]] = 0.0  # exact zeros, not 1e-16
_COS[[2, 6]] = 0.0


def features_space() -> spaces.Box:
    low = np.array([0, 0, 0, 0, -1, -1, 0], dtype=np.float32)
    return spaces.Box(low, np.ones(7, dtype=np.float32), dtype=np.float32)


def observation_space(cfg: SweepConfig) -> spaces.Space:
    """The observation space of ``cfg.obs_mode``."""
    if cfg.obs_mode == "discrete":
        return spaces.Discrete(sensors.N_STATES)
    if cfg.obs_mode == "features":
        return features_space()
    maps = spaces.Box(0, 255, shape=(3 * len(EGO_SCALES), EGO_SIZE, EGO_SIZE), dtype=np.uint8)
    return spaces.Dict({"maps": maps, "features": features_space()})


def features(distances: Any, front_swept: Any, heading: Any, alpha: Any, far_range: float) -> np.ndarray:
    """The ``features`` vector (see the module docstring): (7,) for one robot, or (n, 7) from (n, 3) distances
    and (n,) arrays of the rest (the vector env)."""
    d = np.asarray(distances)
    out = np.empty((*d.shape[:-1], 7), dtype=np.float32)
    out[..., :3] = np.clip(d / far_range, 0.0, 1.0)
    out[..., 3] = front_swept
    out[..., 4] = _SIN[heading]
    out[..., 5] = _COS[heading]
    out[..., 6] = alpha
    return out


def _crop_offsets(scale: int, heading: int) -> tuple[np.ndarray, np.ndarray]:
    """Pixel offsets (dy, dx) of the crop cells' centres for a robot facing ``heading``, row 0 ahead."""
    k = EGO_SIZE
    fx, fy = math.cos(_ANGLES[heading]), -math.sin(_ANGLES[heading])  # forward, y down
    rx, ry = -fy, fx  # right of forward
    ahead = (k / 2 - 0.5 - np.arange(k))[:, None] * scale
    right = (np.arange(k) - k / 2 + 0.5)[None, :] * scale
    dx = np.rint(ahead * fx + right * rx).astype(np.int64).ravel()
    dy = np.rint(ahead * fy + right * ry).astype(np.int64).ravel()
    return dy, dx


_OFFSETS = {(s, h): _crop_offsets(s, h) for s in EGO_SCALES for h in range(8)}


class EgoMaps:
    """The egocentric maps of one robot: what it has sensed, counted per block of each scale, and its crops.

    ``known`` holds per padded cell UNKNOWN, FREE or OBSTACLE; swept cells come from the field's state.
    Block counts of swept, free and obstacle cells per scale (> 1) are kept up to date, so a crop reads
    one value per cell at any scale.
    """

    def __init__(self, cfg: SweepConfig) -> None:
        self.cfg = cfg

    def reset(self, layout, state: np.ndarray, body) -> None:
        """Forget everything for a new episode on ``layout``, whose swept map is ``state`` (flat, read here)."""
        lay = self.layout = layout
        self.state, self.body = state, body
        self.known = np.zeros(lay.shape[0] * lay.shape[1], dtype=np.int8)
        self.counts = {}
        for s in EGO_SCALES[1:]:
            shape = (-(-lay.shape[0] // s), -(-lay.shape[1] // s))
            self.counts[s] = {c: np.zeros(shape, dtype=np.int32) for c in EGO_CHANNELS[:2] + ("free",)}

    def _count(self, cells: np.ndarray, channel: str) -> None:
        rows, cols = np.divmod(cells, self.layout.stride)
        for s, c in self.counts.items():
            np.add.at(c[channel], (rows // s, cols // s), 1)

    def _mark(self, cells: np.ndarray, value: int) -> None:
        new = cells[self.known[cells] == UNKNOWN]
        if len(new):
            self.known[new] = value
            self._count(new, "free" if value == FREE else "obstacle")

    def swept(self, cells: np.ndarray) -> None:
        """Cells the robot has just swept (flat indices): swept, and free."""
        self._count(cells, "swept")
        self._mark(cells, FREE)

    def sense(self, cell: int, heading: int, steps: tuple[int, int, int]) -> None:
        """What the three sensors at ``cell`` show: free cells along each band, the obstacle cells it meets."""
        lay, body, cfg = self.layout, self.body, self.cfg
        for d, k in zip((heading, (heading + 2) % 8, (heading - 2) % 8), steps, strict=True):
            depth = body.strip_depth[d]
            dx, dy = geometry.HEADING_DIRS[d]
            step = dy * lay.stride + dx
            if cfg.sensor_model == "band":
                offsets, upto = body.band(d)
                self._mark(cell + offsets[: upto[min(k - 1, depth)]], FREE)
                if k <= depth + 1:  # the band runs into an obstacle within the far range
                    touched = cell + k * step + body.footprint[0] + body.footprint[1]
                    self._mark(touched[lay.blocked.ravel()[touched]], OBSTACLE)
            else:
                self._mark(cell + step * np.arange(1, min(k, depth + 1)), FREE)
                if k <= depth + 1:
                    self._mark(np.array([cell + k * step]), OBSTACLE)

    def crops(self, cell: int, heading: int) -> np.ndarray:
        """The (9, 36, 36) uint8 maps around a robot at ``cell`` facing ``heading``."""
        lay, k = self.layout, EGO_SIZE
        h, w = lay.shape
        row, col = divmod(cell, lay.stride)
        out = np.empty((3 * len(EGO_SCALES), k * k), dtype=np.uint8)
        state = self.state
        for i, s in enumerate(EGO_SCALES):
            dy, dx = _OFFSETS[(s, heading)]
            y, x = row + dy, col + dx
            if s == 1:
                inside = (y >= 0) & (y < h) & (x >= 0) & (x < w)
                flat = np.where(inside, y * lay.stride + x, 0)
                known = self.known[flat]
                swept = state[flat] == 2
                obstacle, unknown = known == OBSTACLE, known == UNKNOWN
                scale = 255
            else:
                c = self.counts[s]
                by, bx = y // s, x // s
                inside = (by >= 0) & (by < c["swept"].shape[0]) & (bx >= 0) & (bx < c["swept"].shape[1])
                by, bx = np.where(inside, by, 0), np.where(inside, bx, 0)
                swept, obstacle = c["swept"][by, bx], c["obstacle"][by, bx]
                unknown = s * s - c["free"][by, bx] - obstacle
                scale = 255 / (s * s)
            out[3 * i] = np.where(inside, swept * scale, 0)
            out[3 * i + 1] = np.where(inside, obstacle * scale, 255)
            out[3 * i + 2] = np.where(inside, unknown * scale, 0)
        return out.reshape(3 * len(EGO_SCALES), k, k)


def encode(cfg: SweepConfig, field, i: int, code: int, distances: list[float], front_swept: float, ego) -> object:
    """Robot ``i``'s observation in ``cfg.obs_mode``, from the discrete ``code`` and the readings behind it."""
    if cfg.obs_mode == "discrete":
        return code
    feats = features(distances, front_swept, field.heading[i], code % 2, cfg.far_range)
    if cfg.obs_mode == "features":
        return feats
    ego.sense(field.cell[i], field.heading[i], field.sensor_steps(i))
    return {"maps": ego.crops(field.cell[i], field.heading[i]), "features": feats}
