"""Fields: random obstacle layouts, custom maps, and everything a static layout allows to precompute."""

from __future__ import annotations

import math

import numpy as np

from sweep_env import geometry
from sweep_env.config import SweepConfig

OBSTACLE_PLACEMENT_TRIES = 100  # per obstacle, before the request is declared impossible


class LayoutError(ValueError):
    """A layout that cannot serve the task (blocked start, goal out of reach)."""


class PlacementError(LayoutError):
    """The obstacles asked for cannot be placed at all: redrawing will not help."""


def start_cell(field_size: int) -> tuple[int, int]:
    """Field cell (row, col) holding the robot at reset: the centre of the field."""
    return field_size // 2, field_size // 2


def random_obstacles(rng: np.random.Generator, cfg: SweepConfig) -> np.ndarray:
    """Draw ``n_obstacles`` axis-aligned rectangles, none overlapping the start footprint."""
    fs = cfg.field_size
    lo, hi = cfg.obstacle_size
    grid = np.zeros((fs, fs), dtype=bool)
    sr, sc = start_cell(fs)
    r = cfg.robot_radius
    for i in range(cfg.n_obstacles):
        for _ in range(OBSTACLE_PLACEMENT_TRIES):
            w, h = (int(v) for v in rng.integers(lo, hi + 1, size=2))
            x0 = int(rng.integers(0, fs - w + 1))
            y0 = int(rng.integers(0, fs - h + 1))
            # Nearest point of the rectangle's cells to the start cell, in cells.
            nx = min(max(sc, x0), x0 + w - 1) - sc
            ny = min(max(sr, y0), y0 + h - 1) - sr
            if nx * nx + ny * ny > r * r:
                grid[y0 : y0 + h, x0 : x0 + w] = True
                break
        else:
            raise PlacementError(
                f"could not place obstacle {i} of obstacle_size={cfg.obstacle_size} without covering "
                f"the start in {OBSTACLE_PLACEMENT_TRIES} tries; use smaller obstacles or a larger field_size"
            )
    return grid


class Layout:
    """A static field and its precomputed tables.

    Everything that depends only on the obstacles is computed here once, so a
    step costs O(robot): configuration-space free cells, the working field
    (cells the footprint can reach from the start, by flood fill), sensor
    distances per cell and heading, and the footprint/crescent index offsets.
    """

    def __init__(self, obstacles: np.ndarray, cfg: SweepConfig) -> None:
        fs = cfg.field_size
        if obstacles.shape != (fs, fs):
            raise ValueError(f"obstacles must have shape {(fs, fs)}, got {obstacles.shape}")
        self.field_size = fs
        self.radius = r = cfg.robot_radius
        self.pad = pad = r + math.ceil(cfg.step_length) + 2
        self.shape = (fs + 2 * pad, fs + 2 * pad)
        self.stride = self.shape[1]
        self.obstacles = obstacles
        blocked = np.ones(self.shape, dtype=bool)  # perimeter walls = padding
        blocked[pad:-pad, pad:-pad] = obstacles
        self.blocked = blocked

        sr, sc = start_cell(fs)
        self.start = (sr + pad, sc + pad)
        cfree = ~geometry.dilate(blocked, r)
        cfree[: r + 1] = cfree[-r - 1 :] = False
        cfree[:, : r + 1] = cfree[:, -r - 1 :] = False
        if not cfree[self.start]:
            rows, cols = np.nonzero(blocked[sr + pad - r : sr + pad + r + 1, sc + pad - r : sc + pad + r + 1])
            raise LayoutError(
                f"the robot's start footprint (centre at row {sr}, column {sc} px) overlaps an obstacle "
                f"at row {rows[0] + sr - r}, column {cols[0] + sc - r} px; keep a disk of radius {r} "
                "around the field centre free"
            )
        self.reach = geometry.flood_fill(cfree, self.start)
        self.working = geometry.dilate(self.reach, r)
        self.working_area = int(np.count_nonzero(self.working))
        self.footprint = geometry.flat_offsets(geometry.disk_offsets(r), self.stride)

        # Sensor tables: distances[i, h] = how far the footprint can travel along heading h from
        # cell i before it touches an obstacle, i.e. the distance from the robot's edge to the
        # nearest obstacle in the band the robot's body sweeps. A ray along the centre line
        # alone would miss obstacles the body hits, and leave a blocked robot reading "none".
        # Cell-major, shape (cells, 8): a step reads its three sensors from one cache line.
        # readings[i, h]: 0 none, 1 far, 2 close.
        self.distances = np.ascontiguousarray(geometry.ray_distances(geometry.ray_steps(~cfree)).reshape(8, -1).T)
        self.readings = ((self.distances < cfg.far_range).astype(np.int8) + (self.distances < cfg.close_range)).astype(
            np.int8
        )

    def flat(self, row: int, col: int) -> int:
        """Flat index of padded cell (row, col)."""
        return row * self.stride + col

    def achievable_area(self, step_length: float) -> int:
        """Area (cells) swept by footprints at cells reachable with the start's noise-free step shifts.

        An estimate of what the robot can cover: its true positions are
        continuous, this follows the integer shifts of a move from the start.
        """
        frac = 0.5  # the robot starts at a cell centre
        shifts = set()
        for h in range(8):
            vx, vy = geometry.heading_vector(h, step_length)
            shifts.add((math.floor(frac + vx), math.floor(frac + vy)))
        lattice = geometry.lattice_reach(self.reach, self.start, sorted(shifts))
        return int(np.count_nonzero(geometry.dilate(lattice, self.radius) & self.working))

    def check_goal(self, cfg: SweepConfig) -> None:
        """Raise LayoutError if the coverage goal is trivially met or out of reach."""
        target = goal_cells(cfg.coverage_goal, self.working_area)
        if len(self.footprint) >= target:
            raise LayoutError(
                f"the start footprint alone covers coverage_goal={cfg.coverage_goal} of a working field "
                f"of {self.working_area} px: the robot is boxed in"
            )
        achievable = self.achievable_area(cfg.step_length)
        if achievable < target:
            raise LayoutError(
                f"coverage_goal={cfg.coverage_goal} is out of reach: the robot can sweep about "
                f"{achievable} of {self.working_area} working px (needs {target})"
            )


def goal_cells(goal: float, working_area: int) -> int:
    """Smallest swept area (cells) with S_t >= goal."""
    return math.ceil(goal * working_area - 1e-9)


def make_layout(cfg: SweepConfig, rng: np.random.Generator | None) -> Layout:
    """Build the configured layout: the custom map, or a random one drawn from ``rng``.

    Random layouts whose working field is below ``cfg.min_working_fraction`` of
    the field, or that fail :meth:`Layout.check_goal`, are redrawn, at most
    ``cfg.max_layout_attempts`` times in all.
    """
    if cfg.obstacle_grid is not None:
        layout = Layout(cfg.obstacle_grid, cfg)
        layout.check_goal(cfg)
        return layout
    assert rng is not None
    last: LayoutError | None = None
    for _ in range(cfg.max_layout_attempts):
        try:
            layout = Layout(random_obstacles(rng, cfg), cfg)
            frac = layout.working_area / cfg.field_size**2
            if frac < cfg.min_working_fraction:
                raise LayoutError(
                    f"the working field is {frac:.1%} of the field, below min_working_fraction="
                    f"{cfg.min_working_fraction}: the start is boxed in"
                )
            layout.check_goal(cfg)
            return layout
        except PlacementError:
            raise
        except LayoutError as err:
            last = err
    raise LayoutError(
        f"no usable layout in max_layout_attempts={cfg.max_layout_attempts} draws "
        f"(n_obstacles={cfg.n_obstacles}, obstacle_size={cfg.obstacle_size}, field_size={cfg.field_size}); "
        f"last problem: {last}"
    )
