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

A forward move is blocked when the body would touch an obstacle or another
robot anywhere along it (docs/paper-notes.md, "the move rule"): at every
lattice cell step of the move, which is what the band sensor measures, so a
move is blocked exactly when the front distance is shorter than the move.
Under ``motion_noise`` the same rule holds for the noisy move: it spans k
lattice cell steps (the larger of its column and row differences), and it is
blocked exactly when the band reading ahead is at most k or its end cell is
not free. A move the sensor calls free is therefore blocked only by where
drift ends it, never for ever.

Noise comes from :mod:`sweep_env.noise`: each draw a function of the episode's
noise seed, the step, the robot and the draw's lane.
"""

from __future__ import annotations

import math
from functools import cache
from typing import NamedTuple

import numpy as np

from sweep_env import geometry, noise, rewards, sensors, steering
from sweep_env.config import SweepConfig
from sweep_env.layout import (  # noqa: F401 (the cell values are re-exported)
    CUSTOM_LAYOUT,
    NOT_WORKING,
    SWEPT,
    UNSWEPT,
    Layout,
    goal_cells,
    layout_family,
)

try:  # numpy's C function, without the Python wrapper's axis handling (2x faster on small arrays)
    from numpy._core.multiarray import count_nonzero as _count_nonzero
except ImportError:  # pragma: no cover - other numpy layouts
    _count_nonzero = np.count_nonzero


def _relative(flat: np.ndarray) -> tuple[np.ndarray, int]:
    """Offsets as (offsets - lo, lo): a ``take`` on ``state[cell + lo:]`` then needs no index array per call."""
    lo = int(flat.min()) if len(flat) else 0
    return flat - lo, lo


def lower_bound_steps(target: int, swept: int, max_gain: int, n_robots: int = 1) -> int:
    """Steps (team steps for several robots) that the coverage goal needs with zero overlap: what the goal
    lacks after the start footprints, at Delta S_max per robot and step."""
    return math.ceil((target - swept) / (max_gain * n_robots))


def theta_at(cfg: SweepConfig, coverage: float, local_share: float) -> float:
    """theta_t, eq. (2)'s threshold at this step, under ``cfg.theta_mode`` (docs/paper-notes.md, adaptive theta):
    'fixed' theta; 'local' theta_low + (theta - theta_low) * local_share; 'schedule' the value of the last
    ``theta_schedule`` pair whose coverage S_t has reached."""
    if cfg.theta_mode == "fixed":
        return cfg.theta
    if cfg.theta_mode == "local":
        return cfg.theta_low + (cfg.theta - cfg.theta_low) * local_share
    theta = cfg.theta_schedule[0][1]
    for start, value in cfg.theta_schedule:
        if coverage < start:
            break
        theta = value
    return theta


def local_swept_share(state: np.ndarray, shape: tuple[int, int], cell: int, radius: int) -> float:
    """L_t of the 'local' theta: the swept share of the working cells in the square of half-side ``radius``
    around padded ``cell`` (1 if it holds none)."""
    row, col = divmod(cell, shape[1])
    win = state.reshape(shape)[max(0, row - radius) : row + radius + 1, max(0, col - radius) : col + radius + 1]
    working = int(_count_nonzero(win))
    return int(_count_nonzero(win == SWEPT)) / working if working else 1.0


def noisy_destination(
    x: float, y: float, length: float, heading_deg: float, motion_noise: tuple[float, float], z_len: float, z_ang: float
) -> tuple[float, float]:
    """Where a forward move under ``motion_noise`` takes a centre at (x, y): ``length`` px (the noise-free move's)
    plus ``motion_noise[0]`` px times the deviate ``z_len``, along ``heading_deg`` plus ``motion_noise[1]`` degrees
    times ``z_ang`` (:mod:`sweep_env.noise`, lanes 0-1). The vector env's kernels repeat these IEEE operations
    in this order, with the same C library ``cos`` and ``sin``."""
    len_std, ang_std = motion_noise
    step = length + len_std * z_len
    angle = (heading_deg + ang_std * z_ang) * RAD
    return x + step * math.cos(angle), y - step * math.sin(angle)


RAD = math.pi / 180.0
"""Radians per degree, as ``math.radians`` multiplies."""


def noisy_end(lay: Layout, cell: int, nx: float, ny: float) -> tuple[int, int]:
    """The padded flat cell holding (nx, ny) (-1 outside the padded field) and the lattice cell steps a move from
    ``cell`` to it spans: the larger of its column and row differences."""
    col, row = math.floor(nx) + lay.pad, math.floor(ny) + lay.pad
    row0, col0 = divmod(cell, lay.stride)
    span = max(abs(col - col0), abs(row - row0))
    if not (0 <= row < lay.shape[0] and 0 <= col < lay.shape[1]):
        return -1, span
    return row * lay.stride + col, span


class Pose(NamedTuple):
    """Where a continuous steering step leaves a robot (:func:`steered_pose`)."""

    x: float
    y: float
    cell: int
    """The padded flat cell of (x, y)."""
    angle: float
    """The heading, degrees in [0, 360)."""
    heading: int
    """The nearest lattice heading."""
    moved: bool
    collided: bool
    gain_max: int
    """Delta S_max of eq. (3) for the move asked for: the cells its cell shift adds on fresh ground, or, for a
    move that stays in its cell, the whole lattice step's along ``heading``."""


def steered_pose(
    cfg: SweepConfig,
    body: Body,
    lay: Layout,
    x: float,
    y: float,
    angle: float,
    action: tuple[float, float],
    z: tuple[float, float],
) -> Pose:
    """A continuous steering step (:mod:`sweep_env.steering`) of a robot at (x, y) facing ``angle`` degrees: turn
    by ``action[1] * max_turn``, then move ``(action[0] + 1) / 2`` of ``step_length`` along the new heading,
    ``motion_noise`` added as :func:`noisy_destination` adds it with the deviates ``z``. The move is blocked
    (the robot stays, turned) when a cell on the way does not fit the body (``lay.reach``)."""
    angle = steering.turned(angle, action[1], cfg.max_turn)
    heading = steering.lattice_heading(angle)
    here = lay.flat(math.floor(y) + lay.pad, math.floor(x) + lay.pad)
    dist = steering.distance_of(action[0], cfg.step_length)
    if dist == 0.0:  # a turn in place
        return Pose(x, y, here, angle, heading, False, False, body.gain_max[heading])
    nx, ny = noisy_destination(x, y, dist, angle, cfg.motion_noise, z[0], z[1])
    end, blocked = steering.move(lay.reach.ravel(), lay.stride, lay.pad, x, y, nx, ny)
    gain_max = body.shift_gain(math.floor(nx) - math.floor(x), math.floor(ny) - math.floor(y))
    gain_max = gain_max or body.gain_max[heading]
    if blocked:
        return Pose(x, y, here, angle, heading, False, True, gain_max)
    return Pose(nx, ny, end, angle, heading, True, False, gain_max)


def steered_readings(cfg: SweepConfig, lay: Layout, body: Body, x: float, y: float, angle: float) -> list[float]:
    """Continuous steering: the front, left and right readings in px of a robot at (x, y) facing ``angle`` degrees
    (:func:`steering.readings`): a band sensor until its centre enters a cell where the body would not fit, a ray
    until its centre line enters an obstacle, from the robot's edge."""
    ray = cfg.sensor_model == "ray"
    mask = lay.blocked.ravel() if ray else lay.reach.ravel()
    return steering.readings(mask, ray, lay.stride, lay.pad, x, y, angle, body.sensor_offset, cfg.far_range)


class Reading(NamedTuple):
    """One robot's sensing at one step: what every observation mode is built from."""

    code: int
    """The 54-state code (alpha as observed)."""
    distances: list[float]
    """Front, left, right sensor distances in px, with ``sensor_noise``."""
    front_swept: float
    """The true S'_t of eq. (2)."""
    misread: bool
    """Whether the swept flag was misread this step (``swept_flip_prob``)."""
    steps: tuple[int, int, int]
    """The noise-free lattice cell steps behind the distances ((0, 0, 0) under continuous steering)."""


class Body:
    """A robot's geometry on a field of row length ``stride``, as flat index offsets.

    * ``moves[h]``, ``move_flat[h]``, ``move_length[h]``: the noise-free forward move, ``move_cells[h]``
      lattice cell steps long (``step_length`` on the axes, the diagonal shift on the diagonals);
    * ``gain_max[h]``: Delta S_max of eq. (3) for that move, the cells it adds to the
      footprint on fresh ground (190 on the axes, 193 on the diagonals for r = 10, step 10),
      ``crescents[h]`` those cells relative to the new centre;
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
        self.move_cells = tuple(max(abs(dx), abs(dy)) for dx, dy in self.moves)
        self.footprint = _relative(geometry.flat_offsets(geometry.disk_offsets(r), stride))
        # What each noise-free move adds to the footprint, relative to the new centre: Delta S_max's cells.
        self.crescents = tuple(geometry.flat_offsets(geometry.crescent_offsets(r, m), stride) for m in self.moves)
        self.gain_max = tuple(len(c) for c in self.crescents)
        self.scale = tuple(geometry.step_scale(h) for h in range(8))
        self.sensor_scales = tuple(tuple(self.scale[d] for d in sensors.directions(h)) for h in range(8))
        self.sensor_offset = float(r) if cfg.sensor_model == "ray" else 0.0  # ray: from the centre to the edge
        self.strip_depth = tuple(int(cfg.far_range // s) for s in self.scale)
        self.theta_radius = round(cfg.far_range if cfg.theta_radius is None else cfg.theta_radius)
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
        # Other robots, seen by the sensors out to the far range and one step beyond, and by a move along it.
        self.sight = tuple(
            max(math.ceil(cfg.far_range / s) + 1, m + 1) for s, m in zip(self.scale, self.move_cells, strict=True)
        )
        self.sensor_kind = cfg.sensor_model
        self._robot_steps: dict[str, tuple[np.ndarray, ...]] = {}
        self._bands: dict[int, tuple[np.ndarray, list[int]]] = {}
        self._shift_gain: dict[tuple[int, int], int] = {}

    def shift_gain(self, dx: int, dy: int) -> int:
        """Delta S_max of a move by the cell shift (dx, dy): the cells it adds to the footprint on fresh ground (a
        continuous steering step's; built on first use)."""
        key = (dx, dy)
        if key not in self._shift_gain:
            self._shift_gain[key] = len(geometry.crescent_offsets(self.radius, key))
        return self._shift_gain[key]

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

    def robot_steps(self, kind: str) -> tuple[np.ndarray, ...]:
        """Per heading, ``t[dy + R, dx + R]``: cell steps along it until another robot (dx, dy) away is met; 0: not
        within sight. ``kind`` "band": until the footprints touch (moves, band sensor); "ray": until the centre
        line enters the other's footprint (ray sensor). Built on first use (only fields with several robots)."""
        if kind not in self._robot_steps:
            r = self.radius
            # Offsets from the k-th cell at which the other robot's centre counts as met.
            shape = geometry.overlap_table(r) if kind == "band" else geometry.disk_mask(r)
            w = shape.shape[0] // 2
            tables = []
            for h, (dx, dy) in enumerate(geometry.HEADING_DIRS):
                big = self.sight[h] + w
                t = np.zeros((2 * big + 1, 2 * big + 1), dtype=np.int16)
                for k in range(self.sight[h], 0, -1):  # nearest k written last
                    cy, cx = big + k * dy, big + k * dx
                    t[cy - w : cy + w + 1, cx - w : cx + w + 1][shape] = k
                tables.append(t)
            self._robot_steps[kind] = tuple(tables)
        return self._robot_steps[kind]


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
        self.angle = [45.0 * cfg.start_heading] * n_robots
        """Continuous steering: each robot's heading in degrees (``heading`` is then the nearest lattice one)."""
        self.swept = 0
        self.shared_cells = 0
        self.tv_change = 0  # the swept map's total variation change of the last sweep (reward_mode="coverage_tv")
        self.layout_seed = CUSTOM_LAYOUT
        """The seed of the episode's layout (``info["layout_seed"]``; CUSTOM_LAYOUT for a custom map)."""
        self.family = layout_family(cfg)
        self.noise_seed = 0
        """The episode's noise seed (:mod:`sweep_env.noise`; drawn at reset only when some noise is on)."""
        self.t = 0
        """Team steps since the reset: the step index of the noise draws."""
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

    def use_layout(self, lay: Layout, seed: int) -> None:
        """The layout of the next episode, and its seed for ``info`` (tables derived only when it changes)."""
        if lay is not self.layout:
            self.set_layout(lay)
        self.layout_seed = seed

    def _derive(self) -> None:
        """What follows from the layout and the configuration (rebuilt, not pickled)."""
        lay = self.layout
        self.template = lay.fresh_state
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

    def reset(self, poses: list[tuple[int, int, int]], noise_seed: int = 0) -> list[int]:
        """Unsweep the field, place robot i at padded (row, col) with a heading, sweep the start footprints, and
        start the noise stream ``noise_seed`` at step 0.

        Returns the cells each robot's start footprint swept (in robot order).
        """
        lay = self.layout
        np.copyto(self.state, self.template)
        self.swept = self.shared_cells = 0
        self.noise_seed, self.t = noise_seed, 0
        if self.n > 1:
            self.owner.fill(-1)
            self.shared.fill(False)
        for i, (row, col, h) in enumerate(poses):
            self.cell[i] = lay.flat(row, col)
            self.x[i], self.y[i] = col - lay.pad + 0.5, row - lay.pad + 0.5
            self.heading[i] = h
            self.angle[i] = 45.0 * h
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
        if self.config.reward_mode == "coverage_tv":
            self.tv_change = int(rewards.sweep_tv(self.state, cell + lo + offsets[fresh], self.layout.stride).sum())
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

    def blocked(self, i: int) -> bool:
        """Whether robot ``i``'s noise-free forward move is blocked (:meth:`move_blocked` of the lattice move: the
        band sensor's reading is at most the move)."""
        body, h = self.body, self.heading[i]
        return self.move_blocked(i, self.cell[i] + body.move_flat[h], body.move_cells[h])

    def move_blocked(self, i: int, end: int, span: int) -> bool:
        """The move rule: whether a forward move of robot ``i`` that ends in padded cell ``end`` (-1: outside the
        array) and spans ``span`` lattice cell steps is blocked. It is, exactly when the band reading ahead (and,
        with several robots, the robot band) is at most ``span``, or ``end`` is not free."""
        h, cell = self.heading[i], self.cell[i]
        if self.band.item(h * self.ncells + cell) <= span or end < 0 or not self.reach[end]:
            return True
        return self.n > 1 and (self._robot_step(i, h, "band") <= span or not self.free(i, end))

    def forward(self, i: int) -> tuple[int, bool]:
        """A forward move of robot ``i``: returns (cells newly swept, blocked). A blocked robot stays put.

        Under ``motion_noise`` the move ends where :func:`noisy_destination` puts it; it is blocked exactly when the
        band reading ahead (and, with several robots, the robot band) is at most the lattice cell steps it spans,
        or its end cell is not free (the module docstring's move rule). At zero noise this is :meth:`blocked`.
        """
        cfg, body = self.config, self.body
        h = self.heading[i]
        if cfg.noisy_motion:
            x, y, cell = self.x[i], self.y[i], self.cell[i]
            z_len, z_ang = noise.normal_pair(self.noise_seed, self.t, i, noise.MOTION)
            nx, ny = noisy_destination(x, y, body.move_length[h], 45.0 * h, cfg.motion_noise, z_len, z_ang)
            end, span = noisy_end(self.layout, cell, nx, ny)
            if self.move_blocked(i, end, span):
                return 0, True
            cell = end
        else:
            if self.blocked(i):
                return 0, True
            dx, dy = body.moves[h]
            nx, ny = self.x[i] + dx, self.y[i] + dy
            cell = self.cell[i] + body.move_flat[h]
        self.x[i], self.y[i], self.cell[i] = nx, ny, cell
        return self.sweep(cell, i), False

    def rotate(self, i: int, turn: int) -> None:
        """Rotate robot ``i`` by ``turn`` * 45 degrees (+1 left, -1 right)."""
        self.heading[i] = (self.heading[i] + turn) % 8

    def steer(self, i: int, action: tuple[float, float]) -> tuple[int, int, bool, float]:
        """Robot ``i`` steers continuously (:func:`steered_pose`), then sweeps where it ends; returns what
        :meth:`act` does."""
        cfg = self.config
        z = noise.normal_pair(self.noise_seed, self.t, i, noise.MOTION) if cfg.noisy_motion else (0.0, 0.0)
        pose = steered_pose(cfg, self.body, self.layout, self.x[i], self.y[i], self.angle[i], action, z)
        self.angle[i], self.heading[i] = pose.angle, pose.heading
        gain = 0
        self.tv_change = 0
        if pose.moved:
            self.x[i], self.y[i], self.cell[i] = pose.x, pose.y, pose.cell
            gain = self.sweep(pose.cell, i)
        reward = rewards.reward(cfg, gain, pose.gain_max, self.working_area, self.tv_change, pose.collided)
        return gain, pose.gain_max, pose.collided, reward

    def steered_distances(self, i: int) -> list[float]:
        """Continuous steering: robot ``i``'s front, left and right readings in px (:func:`steered_readings`)."""
        return steered_readings(self.config, self.layout, self.body, self.x[i], self.y[i], self.angle[i])

    def begin_step(self) -> None:
        """A new (team) step: the noise draws of the moves and readings that follow are this step's."""
        self.t += 1

    def act(self, i: int, action: int) -> tuple[int, int, bool, float]:
        """Robot ``i`` takes ``action`` (0 forward, 1 rotate left, 2 rotate right): returns
        (cells newly swept, Delta S_max of the move, blocked, reward: eq. 3 or ``reward_mode``'s)."""
        gain_max = self.body.gain_max[self.heading[i]]  # Delta S_max of this step's move
        gain, collided = 0, False
        self.tv_change = 0
        if action == 0:
            gain, collided = self.forward(i)
        else:
            self.rotate(i, 1 if action == 1 else -1)
        # Eq. (3) by default: (Delta S_t - Delta S_max / 2) / (Delta S_max / 2), both in cells (reward_mode).
        reward = rewards.reward(self.config, gain, gain_max, self.working_area, self.tv_change, collided)
        return gain, gain_max, collided, reward

    # ------------------------------------------------------------ sensing
    def sensor_steps(self, i: int) -> tuple[int, int, int]:
        """Lattice cell steps the front, left and right sensors of robot ``i`` read (other robots included)."""
        cell, n = self.cell[i], self.ncells
        dirs = sensors.directions(self.heading[i])
        item = self.sensor.item
        ks = [item(dirs[0] * n + cell), item(dirs[1] * n + cell), item(dirs[2] * n + cell)]
        if self.n > 1:
            kind = self.body.sensor_kind
            ks = [min(k, self._robot_step(i, d, kind)) for k, d in zip(ks, dirs, strict=True)]
        return ks[0], ks[1], ks[2]

    def _robot_step(self, i: int, h: int, kind: str) -> int:
        """Cell steps along ``h`` until robot ``i`` meets another robot (:meth:`Body.robot_steps`; large if none)."""
        table = self.body.robot_steps(kind)[h]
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
        """Sensor distance in px of a reading of ``k`` cell steps along heading ``h`` (:func:`sensors.distance`)."""
        return sensors.distance(k, self.body.scale[h], self.body.sensor_offset)

    def theta(self, i: int) -> float:
        """theta_t of eq. (2) for robot ``i`` now (:func:`theta_at`)."""
        cfg = self.config
        local = 0.0
        if cfg.theta_mode == "local":
            local = local_swept_share(self.state, self.layout.shape, self.cell[i], self.body.theta_radius)
        return theta_at(cfg, self.swept / self.working_area, local)

    def front_swept(self, i: int) -> float:
        """S'_t of eq. (2): the swept fraction of the working cells in the front field of robot ``i``.

        The front field is what a noise-free forward move would sweep (``front_field`` says which cells
        count); a blocked move sweeps nothing, so its front field counts as swept: 1.
        """
        body, h, cell = self.body, self.heading[i], self.cell[i]
        if self.blocked(i):
            return 1.0
        offsets, lo = body.front[h]
        if body.strip_upto:  # the strip ends where the body would meet an obstacle or a robot
            reach = self.band.item(h * self.ncells + cell)
            if self.n > 1:
                reach = min(reach, self._robot_step(i, h, "band"))
            # Absolute indices: the whole strip can reach past the padding, its kept part does not.
            v = self.state.take(offsets[: body.strip_upto[h][min(body.strip_depth[h], reach - 1)]] + (cell + lo))
        else:
            v = self.state[cell + lo :].take(offsets)
        sweepable = _count_nonzero(v)
        if sweepable == 0:
            return 1.0
        return (sweepable - _count_nonzero(v == UNSWEPT)) / sweepable

    def observe(self, i: int) -> Reading:
        """Robot ``i``'s sensing this step (:class:`Reading`): the 54-state code, the three distances, S'_t.

        The readings bucket the distances (with ``sensor_noise`` added); alpha is eq. (2), misread with
        probability ``swept_flip_prob``. The noise is this step's draws (:mod:`sweep_env.noise`).
        """
        cfg, body = self.config, self.body
        distance, reading = sensors.distance, sensors.reading
        if cfg.continuous:
            steps, d = (0, 0, 0), self.steered_distances(i)
        else:
            steps = self.sensor_steps(i)
            (sf, sl, sr), off = body.sensor_scales[self.heading[i]], body.sensor_offset
            d = [distance(steps[0], sf, off), distance(steps[1], sl, off), distance(steps[2], sr, off)]
        if cfg.sensor_noise:
            z, std = noise.sensor_normals(self.noise_seed, self.t, i), cfg.sensor_noise
            d = [d[0] + std * z[0], d[1] + std * z[1], d[2] + std * z[2]]
        cr, fr = cfg.close_range, cfg.far_range
        rf, rl, rr = reading(d[0], cr, fr), reading(d[1], cr, fr), reading(d[2], cr, fr)
        fs = self.front_swept(i)
        theta = cfg.theta if cfg.theta_mode == "fixed" else self.theta(i)
        alpha = 1 if fs >= theta else 0  # eq. (2)
        flip = cfg.swept_flip_prob
        misread = bool(flip) and noise.uniform(self.noise_seed, self.t, i, noise.FLIP) < flip
        if misread:
            alpha = 1 - alpha
        return Reading(sensors.state_code(rf, rl, rr, alpha), d, fs, misread, steps)

    def info(self, i: int, gain: int, gain_max: int, collided: bool, reading: Reading, lower: int) -> dict:
        """Robot ``i``'s ``info``: plain numbers and arrays (so vector envs stack them); eq. (3) can be rebuilt
        from it as ``2 * gain_cells / gain_max - 1``."""
        area = self.working_area
        out = {
            "coverage": self.swept / area,
            "coverage_gain": gain / area,
            "gain_cells": gain,
            "gain_max": gain_max,
            "front_swept": float(reading.front_swept),
            "position": np.array((self.x[i], self.y[i])),
            "heading": self.heading[i],
            "distances": np.array(reading.distances),
            "collided": collided,
            "lower_bound_steps": lower,
            "layout_seed": self.layout_seed,
            "layout_family": self.family,
        }
        if self.config.continuous:
            out["angle"] = self.angle[i]
        return out
