"""The rules of the task on one field: robots that move, sweep, sense and look ahead (paper, sections II-IV).

A :class:`Field` holds one swept map (an int8 per padded cell: not working,
unswept, swept) and any number of robots on it; ``SweepFieldEnv`` drives one
robot, the multi-robot env several, through the same methods. Every method
costs O(robot): index offsets are precomputed per robot geometry
(:class:`Body`) and per layout (:class:`~sweep_env.layout.Layout`).

A robot's centre sits on a cell centre; a noise-free forward move shifts it
by one integer cell vector per heading (:func:`~sweep_env.geometry.lattice_moves`).
Under ``motion_noise`` the centre is continuous and its cell is the one it
lies in. Other robots are obstacles: to moves and to the sensors.
"""

from __future__ import annotations

import math
from functools import cache

import numpy as np

from sweep_env import geometry
from sweep_env.config import SweepConfig
from sweep_env.layout import Layout, goal_cells

try:  # numpy's C function, without the Python wrapper's axis handling (2x faster on small arrays)
    from numpy._core.multiarray import count_nonzero as _count_nonzero
except ImportError:  # pragma: no cover - other numpy layouts
    _count_nonzero = np.count_nonzero

# Values of the per-cell sweep state array.
NOT_WORKING, UNSWEPT, SWEPT = 0, 1, 2


def _relative(flat: np.ndarray) -> tuple[np.ndarray, int]:
    """Offsets as (offsets - lo, lo): a ``take`` on ``state[cell + lo:]`` then needs no index array per call."""
    lo = int(flat.min()) if len(flat) else 0
    return flat - lo, lo


class Body:
    """A robot's geometry on a field of row length ``stride``, as flat index offsets.

    * ``moves[h]``, ``move_flat[h]``, ``move_length[h]``: the noise-free forward move;
    * ``gain_max[h]``: Delta S_max of eq. (3) for that move, the cells it adds to the
      footprint on fresh ground (190 on the axes, 193 on the diagonals for r = 10, step 10);
    * ``front[h]``: the front field of S'_t relative to the current cell, and for the
      strip ``strip_upto[h][k]``, how many of its cells the first k cell steps cover.
    """

    def __init__(self, cfg: SweepConfig, stride: int) -> None:
        r = cfg.robot_radius
        self._cfg = cfg
        self.radius = r
        self.stride = stride
        self.moves = geometry.lattice_moves(cfg.step_length)
        self.move_flat = tuple(dy * stride + dx for dx, dy in self.moves)
        self.move_length = tuple(math.hypot(dx, dy) for dx, dy in self.moves)
        self.footprint = _relative(geometry.flat_offsets(geometry.disk_offsets(r), stride))
        self.gain_max = tuple(len(geometry.crescent_offsets(r, m)) for m in self.moves)
        self.scale = tuple(geometry.step_scale(h) for h in range(8))
        self.sensor_offset = float(r) if cfg.sensor_model == "ray" else 0.0  # ray: from the centre to the edge
        self.front_field = cfg.front_field
        self.strip_depth = tuple(int(cfg.far_range // s) for s in self.scale)
        front, upto = [], []
        for h, (m, mf) in enumerate(zip(self.moves, self.move_flat, strict=True)):
            if cfg.front_field == "crescent":  # what the move adds to the current footprint
                offs = geometry.flat_offsets(geometry.crescent_offsets(r, m), stride) + mf
            elif cfg.front_field == "footprint":  # the whole footprint after the move
                offs = geometry.flat_offsets(geometry.disk_offsets(r), stride) + mf
            else:  # the band ahead as deep as the far range, nearest first
                cells, counts = geometry.strip_offsets(r, h, self.strip_depth[h])
                offs = geometry.flat_offsets(cells, stride)
                upto.append(counts)
            front.append(_relative(offs))
        self.front = tuple(front)
        self.strip_upto = tuple(upto)
        # Other robots, seen by the sensors out to the far range and one step beyond.
        self.sight = tuple(math.ceil(cfg.far_range / s) + 1 for s in self.scale)
        self._robot_steps: tuple[np.ndarray, ...] | None = None
        self._bands: dict[int, tuple[np.ndarray, list[int]]] = {}

    def band(self, h: int) -> tuple[np.ndarray, list[int]]:
        """The band ahead along ``h`` out to the far range as flat offsets, nearest first, and the counts per
        step (:func:`~sweep_env.geometry.strip_offsets`); built on first use."""
        if h not in self._bands:
            cells, upto = geometry.strip_offsets(self.radius, h, self.strip_depth[h])
            self._bands[h] = (geometry.flat_offsets(cells, self.stride), upto)
        return self._bands[h]

    def __reduce__(self) -> tuple:
        return body_for, (self._cfg, self.stride)  # one per configuration: rebuilt, not pickled

    @property
    def max_gain(self) -> int:
        """The largest Delta S_max over the headings (the zero-overlap lower bound's divisor)."""
        return max(self.gain_max)

    def robot_steps(self) -> tuple[np.ndarray, ...]:
        """Per heading, ``t[dy + R, dx + R]``: cell steps until the footprint touches a robot (dx, dy) away; 0: not
        within sight. Built on first use (only fields with several robots need it)."""
        if self._robot_steps is None:
            r = self.radius
            overlap = geometry.overlap_table(r)
            tables = []
            for h, (dx, dy) in enumerate(geometry.HEADING_DIRS):
                big = self.sight[h] + 2 * r
                t = np.zeros((2 * big + 1, 2 * big + 1), dtype=np.int16)
                for k in range(self.sight[h], 0, -1):  # nearest k written last
                    # robot at delta; after k steps the offset is delta - k * d, overlapping if within `overlap`
                    cy, cx = big + k * dy, big + k * dx
                    t[cy - 2 * r : cy + 2 * r + 1, cx - 2 * r : cx + 2 * r + 1][overlap] = k
                tables.append(t)
            self._robot_steps = tuple(tables)
        return self._robot_steps


@cache
def body_for(cfg: SweepConfig, stride: int) -> Body:
    """One :class:`Body` per configuration and row length, shared by every env that uses it."""
    return Body(cfg, stride)


class Field:
    """One layout's swept map and the ``n_robots`` robots sweeping it.

    Robot ``i`` has ``cell[i]`` (flat padded index), ``x[i]``, ``y[i]``
    (field coordinates in px) and ``heading[i]``. ``swept`` counts swept
    working cells, ``target`` the cells that make the coverage goal.
    """

    def __init__(self, cfg: SweepConfig, n_robots: int = 1) -> None:
        self.config = cfg
        self.n = n_robots
        self.layout: Layout | None = None
        self.state: np.ndarray | None = None
        self.cell = [0] * n_robots
        self.x = [0.0] * n_robots
        self.y = [0.0] * n_robots
        self.heading = [cfg.start_heading] * n_robots
        self.swept = 0
        self.shared_cells = 0
        self.listeners: list = []
        """Objects with ``swept(cells)``, told of every cell swept (the egocentric maps)."""

    def set_layout(self, lay: Layout) -> None:
        self.layout = lay
        self._derive()
        if self.state is None or self.state.shape != self.template.shape:
            self.state = self.template.copy()
        if self.n > 1:
            self.owner = np.full(self.ncells, -1, dtype=np.int8)
            self.shared = np.zeros(self.ncells, dtype=bool)

    def _derive(self) -> None:
        """What follows from the layout and the configuration (rebuilt, not pickled)."""
        lay = self.layout
        self.template = np.where(lay.working, UNSWEPT, NOT_WORKING).astype(np.int8).ravel()
        self.body = body_for(self.config, lay.stride)
        self.ncells = self.template.shape[0]
        self.reach = lay.reach.ravel()
        self.sensor = lay.sensor_steps.ravel()  # [h * ncells + cell]
        self.band = lay.band_steps.ravel()
        self.working_area = lay.working_area
        self.target = goal_cells(self.config.coverage_goal, lay.working_area)

    def __getstate__(self) -> dict:
        derived = ("template", "body", "ncells", "reach", "sensor", "band", "working_area", "target")
        return {k: v for k, v in self.__dict__.items() if k not in derived}

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        if self.layout is not None:
            self._derive()

    def reset(self, poses: list[tuple[int, int, int]]) -> list[int]:
        """Unsweep the field, place robot i at padded (row, col) with a heading, sweep the start footprints.

        Returns the cells each robot's start footprint swept (in robot order).
        """
        lay = self.layout
        np.copyto(self.state, self.template)
        self.swept = self.shared_cells = 0
        if self.n > 1:
            self.owner.fill(-1)
            self.shared.fill(False)
        for i, (row, col, h) in enumerate(poses):
            self.cell[i] = lay.flat(row, col)
            self.x[i], self.y[i] = col - lay.pad + 0.5, row - lay.pad + 0.5
            self.heading[i] = h
        return [self.sweep(self.cell[i], i) for i in range(len(poses))]

    @property
    def coverage(self) -> float:
        """S_t of eq. (1), as a fraction of the working field."""
        return self.swept / self.working_area

    # ------------------------------------------------------------- motion
    def sweep(self, cell: int, i: int = 0) -> int:
        """Robot ``i`` sweeps its footprint at ``cell``; returns the cells newly swept (Delta S_t in cells).

        With several robots the field also keeps, per cell, the robot that swept it first and whether another
        robot has swept it since (``shared_cells``: the overlap between robots).
        """
        offsets, lo = self.body.footprint
        window = self.state[cell + lo :]
        v = window.take(offsets)
        fresh = v == UNSWEPT
        gain = int(_count_nonzero(fresh))
        window.put(offsets, SWEPT)
        self.swept += gain
        if self.listeners and gain:
            cells = cell + lo + offsets[fresh]
            for listener in self.listeners:
                listener.swept(cells)
        if self.n > 1:
            owners, shared = self.owner[cell + lo :], self.shared[cell + lo :]
            mine = owners.take(offsets)
            again = ~fresh & (mine != i) & ~shared.take(offsets)  # swept before, by another robot
            owners.put(offsets[fresh], i)
            shared.put(offsets[again], True)
            self.shared_cells += int(_count_nonzero(again))
        return gain

    def free(self, i: int, cell: int) -> bool:
        """Whether robot ``i``'s footprint fits at ``cell``: the field's reachable free space, clear of the others."""
        if not self.reach[cell]:
            return False
        if self.n == 1:
            return True
        stride, r = self.body.stride, self.body.radius
        table = geometry.overlap_table(r)
        row, col = divmod(cell, stride)
        for j in range(self.n):
            if j != i:
                orow, ocol = divmod(self.cell[j], stride)
                dy, dx = orow - row + 2 * r, ocol - col + 2 * r
                if 0 <= dy <= 4 * r and 0 <= dx <= 4 * r and table[dy, dx]:
                    return False
        return True

    def forward(self, i: int, rng: np.random.Generator) -> tuple[int, bool]:
        """A forward move of robot ``i``: returns (cells newly swept, blocked). A blocked robot stays put."""
        cfg, body, lay = self.config, self.body, self.layout
        h = self.heading[i]
        if cfg.noisy_motion:
            len_std, ang_std = cfg.motion_noise
            length = body.move_length[h] + (rng.normal(0.0, len_std) if len_std else 0.0)
            angle = math.radians(45.0 * h + (rng.normal(0.0, ang_std) if ang_std else 0.0))
            nx, ny = self.x[i] + length * math.cos(angle), self.y[i] - length * math.sin(angle)
            col, row = math.floor(nx) + lay.pad, math.floor(ny) + lay.pad
            if not (0 <= row < lay.shape[0] and 0 <= col < lay.shape[1]):
                return 0, True
            cell = row * lay.stride + col
        else:
            dx, dy = body.moves[h]
            nx, ny = self.x[i] + dx, self.y[i] + dy
            cell = self.cell[i] + body.move_flat[h]
        if not self.free(i, cell):
            return 0, True
        self.x[i], self.y[i], self.cell[i] = nx, ny, cell
        return self.sweep(cell, i), False

    def rotate(self, i: int, turn: int) -> None:
        """Rotate robot ``i`` by ``turn`` * 45 degrees (+1 left, -1 right)."""
        self.heading[i] = (self.heading[i] + turn) % 8

    def act(self, i: int, action: int, rng: np.random.Generator) -> tuple[int, int, bool, float]:
        """Robot ``i`` takes ``action`` (0 forward, 1 rotate left, 2 rotate right): returns
        (cells newly swept, Delta S_max of the move, blocked, reward of eq. 3)."""
        gain_max = self.body.gain_max[self.heading[i]]  # Delta S_max of this step's move
        gain, collided = 0, False
        if action == 0:
            gain, collided = self.forward(i, rng)
        else:
            self.rotate(i, 1 if action == 1 else -1)
        # Eq. (3): (Delta S_t - Delta S_max / 2) / (Delta S_max / 2), both in cells.
        reward = 2.0 * gain / gain_max - 1.0
        if reward > 1.0:  # only with motion_noise: a longer-than-nominal step
            reward = 1.0
        return gain, gain_max, collided, reward

    # ------------------------------------------------------------ sensing
    def sensor_steps(self, i: int) -> tuple[int, int, int]:
        """Lattice cell steps the front, left and right sensors of robot ``i`` read (other robots included)."""
        h, cell, n = self.heading[i], self.cell[i], self.ncells
        dirs = (h, (h + 2) % 8, (h - 2) % 8)  # front, left (+90), right (-90)
        ks = [self.sensor.item(d * n + cell) for d in dirs]
        if self.n > 1:
            ks = [min(k, self._robot_step(i, d)) for k, d in zip(ks, dirs, strict=True)]
        return ks[0], ks[1], ks[2]

    def _robot_step(self, i: int, h: int) -> int:
        """Cell steps along ``h`` until robot ``i``'s footprint would touch another robot (a large number if none)."""
        table = self.body.robot_steps()[h]
        big = table.shape[0] // 2
        stride = self.body.stride
        row, col = divmod(self.cell[i], stride)
        best = 1 << 30
        for j in range(self.n):
            if j != i:
                orow, ocol = divmod(self.cell[j], stride)
                dy, dx = orow - row + big, ocol - col + big
                if 0 <= dy < table.shape[0] and 0 <= dx < table.shape[1]:
                    k = int(table[dy, dx])
                    if 0 < k < best:
                        best = k
        return best

    def distance(self, k: int, h: int) -> float:
        """Sensor distance in px of a reading of ``k`` cell steps along heading ``h``.

        Band: the footprint meets the k-th cell's edge after k - 1/2 cell steps
        (axis: 1 px, diagonal: sqrt 2 px each). Ray: the same on the centre line, less the radius.
        """
        return (k - 0.5) * self.body.scale[h] - self.body.sensor_offset

    def front_swept(self, i: int) -> float:
        """S'_t of eq. (2): the swept fraction of the working cells in the front field of robot ``i``.

        The front field is what a noise-free forward move would sweep (``front_field`` says which cells
        count); a blocked move sweeps nothing, so its front field counts as swept: 1.
        """
        body, h, cell = self.body, self.heading[i], self.cell[i]
        if not self.free(i, cell + body.move_flat[h]):
            return 1.0
        offsets, lo = body.front[h]
        if body.strip_upto:  # the strip ends where the body would meet an obstacle or a robot
            reach = self.band.item(h * self.ncells + cell)
            if self.n > 1:
                reach = min(reach, self._robot_step(i, h))
            # Absolute indices: the whole strip can reach past the padding, its kept part does not.
            v = self.state.take(offsets[: body.strip_upto[h][min(body.strip_depth[h], reach - 1)]] + (cell + lo))
        else:
            v = self.state[cell + lo :].take(offsets)
        sweepable = _count_nonzero(v)
        if sweepable == 0:
            return 1.0
        return (sweepable - _count_nonzero(v == UNSWEPT)) / sweepable

    def observe(self, i: int, rng: np.random.Generator) -> tuple[int, list[float], float]:
        """Robot ``i``'s observation (the 54-state code), its three sensor distances (px) and S'_t.

        The readings bucket the distances (with ``sensor_noise`` added); alpha is eq. (2), misread with
        probability ``swept_flip_prob``. Noise is drawn from ``rng`` only when it is on.
        """
        cfg = self.config
        h = self.heading[i]
        kf, kl, kr = self.sensor_steps(i)
        d = [self.distance(kf, h), self.distance(kl, (h + 2) % 8), self.distance(kr, (h - 2) % 8)]
        if cfg.sensor_noise:
            noise = rng.normal(0.0, cfg.sensor_noise, size=3)
            d = [d[k] + float(noise[k]) for k in range(3)]
        cr, fr = cfg.close_range, cfg.far_range
        rd = [2 if x < cr else 1 if x < fr else 0 for x in d]  # close, far, none
        fs = self.front_swept(i)
        alpha = 1 if fs >= cfg.theta else 0  # eq. (2)
        if cfg.swept_flip_prob and rng.random() < cfg.swept_flip_prob:
            alpha = 1 - alpha
        return ((rd[0] * 3 + rd[1]) * 3 + rd[2]) * 2 + alpha, d, fs

    def info(
        self, i: int, gain: int, gain_max: int, collided: bool, distances: list[float], front_swept: float, lower: int
    ) -> dict:
        """Robot ``i``'s ``info``: plain numbers and arrays (so vector envs stack them); eq. (3) can be rebuilt
        from it as ``2 * gain_cells / gain_max - 1``."""
        area = self.working_area
        return {
            "coverage": self.swept / area,
            "coverage_gain": gain / area,
            "gain_cells": gain,
            "gain_max": gain_max,
            "front_swept": float(front_swept),
            "position": np.array((self.x[i], self.y[i])),
            "heading": self.heading[i],
            "distances": np.array(distances),
            "collided": collided,
            "lower_bound_steps": lower,
        }
