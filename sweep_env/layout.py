"""Fields: random obstacle layouts, custom maps, and everything a static layout allows to precompute."""

from __future__ import annotations

import math
from collections import OrderedDict
from typing import Any

import numpy as np

from sweep_env import geometry
from sweep_env.config import MAX_LAYOUT_SEED, TEST_SEEDS, TRAIN_SEEDS, SweepConfig, check_int, check_split

OBSTACLE_PLACEMENT_TRIES = 100  # per obstacle, before the request is declared impossible
# A generated family's draw is redrawn unless a robot passage_slack(radius) px wider sweeps PASSAGE_SHARE of its
# working field (Layout.wider_share): at most a tenth of it behind gaps the robot only just fits. The paper's
# rects and custom maps keep their draws.
PASSAGE_SHARE = 0.9


def passage_slack(radius: int) -> int:
    """The extra radius of the passage rule's wider robot: a sixth of the robot's, at least 1 px (2 px for the
    default 10 px robot). Measured on 15 first draws per family at radii 3-20, it redraws at most a third."""
    return max(1, round(radius / 6))


# Values of the per-cell sweep state array.
NOT_WORKING, UNSWEPT, SWEPT = 0, 1, 2

TEST_LAYOUT_SEEDS: tuple[int, ...] = tuple(range(TRAIN_SEEDS, TRAIN_SEEDS + TEST_SEEDS))
"""The test split: 100 fixed layout seeds, 2**31 to 2**31 + 99. One list serves every layout family: a layout is
drawn from ``default_rng(seed)`` by the family's own generator, so the same seed gives unrelated layouts in two
families, and no family's test layout is any family's train layout (the train split is the seeds [0, 2**31),
which an unpinned env draws from by default: the two never meet). The compare protocol's and the reproduction's
trial fields (layout seeds 0-19) lie in the train split, as in the paper, which learns and is measured in one
field."""
CUSTOM_LAYOUT = -1
STEP_CAP = 255
"""Sensor and band readings are lattice cell steps up to this (uint8 tables): a longer ray reads STEP_CAP, 254.5 px
on the axes. Only ``info["distances"]`` can tell (every bucket, feature and map stops at the far range)."""
"""``info["layout_seed"]`` of a custom map (``layout=``), which has no seed."""

Rect = tuple[int, int, int, int]  # x0, y0, width, height in field cells


class LayoutError(ValueError):
    """A layout that cannot serve the task (blocked start, goal out of reach)."""


class PlacementError(LayoutError):
    """The obstacles asked for cannot be placed at all: redrawing will not help."""


def start_cell(field_size: int) -> tuple[int, int]:
    """Field cell (row, col) holding the robot at reset: the centre of the field."""
    return field_size // 2, field_size // 2


def random_obstacles(rng: np.random.Generator, cfg: SweepConfig) -> tuple[np.ndarray, list[Rect]]:
    """Draw ``n_obstacles`` axis-aligned rectangles, none overlapping the start footprint.

    Returns the obstacle grid and the rectangles (x0, y0, width, height).
    """
    fs = cfg.field_size
    lo, hi = cfg.obstacle_size
    grid = np.zeros((fs, fs), dtype=bool)
    rects: list[Rect] = []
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
                rects.append((x0, y0, w, h))
                break
        else:
            raise PlacementError(
                f"could not place obstacle {i} of obstacle_size={cfg.obstacle_size} without covering "
                f"the start in {OBSTACLE_PLACEMENT_TRIES} tries; use smaller obstacles or a larger field_size"
            )
    return grid, rects


def _cfree_of_rects(shape: tuple[int, int], pad: int, radius: int, rects: list[Rect]) -> np.ndarray:
    """Configuration-space free cells of a padded field with rectangular obstacles, painted directly.

    Equal to ``~dilate(blocked, radius)``: a cell is not free if the footprint
    there reaches a wall (within ``pad + radius`` of the array edge) or an
    obstacle, i.e. lies in the rectangle grown by the footprint's half-width
    in each of its rows.
    """
    h, w = shape
    e = pad + radius
    cfree = np.zeros(shape, dtype=bool)
    cfree[e : h - e, e : w - e] = True
    widths = geometry.disk_half_widths(radius)
    for x0, y0, rw, rh in rects:
        x0, y0 = x0 + pad, y0 + pad
        for dy, hw in zip(range(-radius, radius + 1), widths, strict=True):
            cfree[max(0, y0 - dy) : y0 + rh - dy, max(0, x0 - hw) : x0 + rw + hw] = False
    return cfree


def _obstacle_components(shape: tuple[int, int], edge: int, radius: int, rects: list[Rect], pad: int) -> int:
    """8-connected components of what is not configuration-space free: the rim and the grown rectangles.

    Each rectangle grown by the footprint is 8-connected; two such shapes, or a shape and the rim (everything
    within ``edge`` cells of the array's border), are one component when a row band of one touches or overlaps
    a row band of the other (touching: no free cell between them, diagonally included).
    """
    h, w = shape
    widths = geometry.disk_half_widths(radius)
    n = len(rects)
    parent = list(range(n + 1))  # node n: the rim

    def find(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    bands = []
    for i, (x0, y0, rw, rh) in enumerate(rects):
        x0, y0 = x0 + pad, y0 + pad
        rows = zip(range(-radius, radius + 1), widths, strict=True)
        b = np.array([(x0 - hw, y0 - dy, x0 + rw + hw, y0 + rh - dy) for dy, hw in rows])
        bands.append(b)
        if (
            (b[:, 0] <= edge).any()
            or (b[:, 1] <= edge).any()
            or (b[:, 2] >= w - edge).any()
            or (b[:, 3] >= h - edge).any()
        ):
            parent[find(i)] = find(n)
    for i in range(n):
        for j in range(i + 1, n):
            a, b = bands[i][:, None, :], bands[j][None, :, :]
            touch = (
                (a[..., 0] <= b[..., 2])
                & (b[..., 0] <= a[..., 2])
                & (a[..., 1] <= b[..., 3])
                & (b[..., 1] <= a[..., 3])
            )
            if touch.any():
                parent[find(i)] = find(j)
    return len({find(i) for i in range(n + 1)})


class Layout:
    """A static field and its precomputed tables.

    Everything that depends only on the obstacles is computed here once, so a
    step costs O(robot): configuration-space free cells (where the footprint
    touches no obstacle), the part of them connected to the start (``reach``,
    by flood fill), the working field (cells the footprint can sweep from
    there), and per heading and cell how many lattice cell steps the sensors
    see (``band_steps``: how far the footprint can travel; ``sensor_steps``:
    what the sensors read, the same unless ``sensor_model="ray"``).
    """

    def __init__(self, obstacles: np.ndarray, cfg: SweepConfig, rects: list[Rect] | None = None) -> None:
        self._args = (cfg, rects)
        fs = cfg.field_size
        if obstacles.shape != (fs, fs):
            raise ValueError(f"obstacles must have shape {(fs, fs)}, got {obstacles.shape}")
        self.field_size = fs
        self.radius = r = cfg.robot_radius
        self.pad = pad = r + cfg.step_length + 2
        self.shape = (fs + 2 * pad, fs + 2 * pad)
        self.stride = self.shape[1]
        self.obstacles = obstacles
        blocked = np.ones(self.shape, dtype=bool)  # perimeter walls = padding
        blocked[pad:-pad, pad:-pad] = obstacles
        self.blocked = blocked

        sr, sc = start_cell(fs)
        self.start = (sr + pad, sc + pad)
        if rects is not None:
            cfree = _cfree_of_rects(self.shape, pad, r, rects)
        else:
            cfree = ~geometry.dilate(blocked, r)
            cfree[: r + 1] = cfree[-r - 1 :] = False
            cfree[:, : r + 1] = cfree[:, -r - 1 :] = False
        self.cfree = cfree
        if not cfree[self.start]:
            rows, cols = np.nonzero(blocked[sr + pad - r : sr + pad + r + 1, sc + pad - r : sc + pad + r + 1])
            raise LayoutError(
                f"the robot's start footprint (centre at row {sr}, column {sc} px) overlaps an obstacle "
                f"at row {rows[0] + sr - r}, column {cols[0] + sc - r} px; keep a disk of radius {r} "
                "around the field centre free"
            )
        # The robot's centre never leaves the core (cfree is False within pad + r of the edge), and its
        # footprint never leaves the field: the tables below are computed on those windows only.
        e = pad + r - 1
        core = (slice(e, self.shape[0] - e), slice(e, self.shape[1] - e))
        field = (slice(pad - 1, self.shape[0] - pad + 1), slice(pad - 1, self.shape[1] - pad + 1))
        self.reach = np.zeros(self.shape, dtype=bool)
        # Free components = Euler number + holes; the holes are the obstacle components but the rim's. With one,
        # cfree is all reachable and the flood fill can be skipped (rectangles only: their shapes are known).
        few = rects is not None and len(rects) <= 64  # counting the components is quadratic in the rectangles
        if few and geometry.euler4(cfree[core]) + _obstacle_components(self.shape, e, r, rects, pad) - 1 == 1:
            self.reach[core] = cfree[core]
        else:
            self.reach[core] = geometry.flood_fill(cfree[core], (self.start[0] - e, self.start[1] - e))
        self.working = np.zeros(self.shape, dtype=bool)
        self.working[field] = geometry.dilate(self.reach[field], r)
        self.working_area = int(np.count_nonzero(self.working))
        self.footprint = geometry.flat_offsets(geometry.disk_offsets(r), self.stride)

        # band_steps[h, i]: lattice cell steps along heading h from cell i to the first cell where the
        # footprint would touch an obstacle: the sensors see the band the robot's body sweeps, not just
        # the centre line (which misses obstacles the body hits off-centre). Heading-major uint8, up to STEP_CAP.
        self.band_steps = self._rays(~cfree, e)
        # The centre-ray reading (sensor_model="ray"): steps to the first obstacle cell on the centre line.
        self.sensor_steps = self.band_steps if cfg.sensor_model == "band" else self._rays(blocked, pad - 1)
        # The flat swept map of a fresh episode: working cells unswept, the rest not working.
        self.fresh_state = np.where(self.working, UNSWEPT, NOT_WORKING).astype(np.int8).ravel()
        self.fresh_state.flags.writeable = False

    @property
    def nbytes(self) -> int:
        """Bytes of the layout's arrays (what a cached layout costs)."""
        arrays = {id(a): a for a in vars(self).values() if isinstance(a, np.ndarray)}
        return sum(a.nbytes for a in arrays.values())

    def __reduce__(self) -> tuple:
        """Pickled as its obstacles (packed bits), rectangles and configuration; the tables are rebuilt (~10 ms),
        which keeps a pickled env well under 1 MB."""
        cfg, rects = self._args
        return _rebuild_layout, (np.packbits(self.obstacles), self.obstacles.shape, cfg, rects)

    def _rays(self, blocked: np.ndarray, margin: int) -> np.ndarray:
        """:func:`geometry.ray_steps` of the window ``margin`` cells in from the edge (whose rim must be blocked),
        placed in a full (8, cells) uint8 table, each reading capped at STEP_CAP; cells outside the window read 0."""
        h, w = self.shape
        out = np.zeros((8, h * w), dtype=np.uint8)
        win = np.ascontiguousarray(blocked[margin : h - margin, margin : w - margin])
        steps = np.minimum(geometry.ray_steps(win), STEP_CAP).reshape(8, *win.shape)
        out.reshape(8, h, w)[:, margin : h - margin, margin : w - margin] = steps
        return out

    def flat(self, row: int, col: int) -> int:
        """Flat index of padded cell (row, col)."""
        return row * self.stride + col

    def _clear_moves(
        self, moves: tuple[tuple[int, int], ...], step: int = 1, at: tuple[int, int] = (0, 0)
    ) -> list[np.ndarray]:
        """Per heading, the cells (of the grid ``step`` apart from ``at``) from which its noise-free move is clear:
        the dynamics' rule (the band reading exceeds the move's cell steps), so thin obstacles between two free
        end points block it too."""
        band = self.band_steps.reshape(8, *self.shape)[:, at[0] :: step, at[1] :: step]
        return [band[h] > max(abs(dx), abs(dy)) for h, (dx, dy) in enumerate(moves)]

    def _axis_lattice_area(self, step: int) -> int:
        """Working cells swept by the footprints at the cells reachable with axis moves alone.

        A lower bound on what the robot can sweep (the diagonal moves reach more),
        cheap: a search on the coarse grid of the start's axis lattice.
        """
        sy, sx = self.start[0] % step, self.start[1] % step
        moves = geometry.lattice_moves(step)
        axis = [h for h, (dx, dy) in enumerate(moves) if not (dx and dy)]
        clear = self._clear_moves(moves, step, (sy, sx))
        coarse = self.reach[sy::step, sx::step]
        seed = ((self.start[0] - sy) // step, (self.start[1] - sx) // step)
        shifts = [(int(np.sign(moves[h][0])), int(np.sign(moves[h][1]))) for h in axis]
        points = geometry.lattice_reach(coarse, seed, shifts, [clear[h] for h in axis])
        swept = geometry.dilate_grid(points, (sy, sx), step, self.shape, self.radius)
        return int(np.count_nonzero(swept & self.working))

    def lattice_area(self, moves: tuple[tuple[int, int], ...]) -> int:
        """Working cells swept by the footprints at every cell the noise-free moves (one per heading) reach
        (exact, slow)."""
        lattice = geometry.lattice_reach(self.reach, self.start, list(moves), self._clear_moves(moves))
        return int(np.count_nonzero(geometry.dilate(lattice, self.radius) & self.working))

    def wider_share(self, extra: int) -> float:
        """Share of the working field that a robot ``extra`` px wider in radius sweeps from the same start.

        Near 1 when every passage leaves the robot room; well below it when part of the field lies behind a gap
        the robot only just fits, which few offsets of its move lattice thread (a planner without the map may
        never find them).
        """
        k = self.radius + check_int("extra", extra, 0, self.field_size)
        cfree = ~geometry.dilate(self.blocked, k)  # False on the border: the padding is blocked
        swept = geometry.dilate(geometry.flood_fill(cfree, self.start), k)
        return int(np.count_nonzero(swept & self.working)) / self.working_area

    def check_goal(self, cfg: SweepConfig) -> None:
        """Raise LayoutError if the coverage goal is trivially met or out of reach of noise-free moves."""
        target = goal_cells(cfg.coverage_goal, self.working_area)
        if len(self.footprint) >= target:
            raise LayoutError(
                f"the start footprint alone covers coverage_goal={cfg.coverage_goal} of a working field "
                f"of {self.working_area} px: the robot is boxed in"
            )
        if self._axis_lattice_area(cfg.step_length) >= target:
            return  # the usual case; the exact count below is only needed near the limit
        achievable = self.lattice_area(geometry.lattice_moves(cfg.step_length))
        if achievable < target:
            raise LayoutError(
                f"coverage_goal={cfg.coverage_goal} is out of reach: the robot can sweep "
                f"{achievable} of {self.working_area} working px (needs {target})"
            )


def _rebuild_layout(packed: np.ndarray, shape: tuple[int, int], cfg: SweepConfig, rects: list[Rect] | None) -> Layout:
    obstacles = np.unpackbits(packed, count=shape[0] * shape[1]).reshape(shape).astype(bool)
    return Layout(obstacles, cfg, rects)


def _what(cfg: SweepConfig) -> str:
    if cfg.layout_family == "rects":
        return f"n_obstacles={cfg.n_obstacles}, obstacle_size={cfg.obstacle_size}"
    return f"layout_family={cfg.layout_family!r}"


def goal_cells(goal: float, working_area: int) -> int:
    """Smallest swept area (cells) with S_t >= goal."""
    return math.ceil(goal * working_area - 1e-9)


def pinned_layout(cfg: SweepConfig) -> Layout | None:
    """The layout an env keeps for its life: the custom map, or the one ``layout_seed`` draws (the paper's
    protocol: learn in one field); None when every reset draws one (:func:`draw_layout_seed`)."""
    if cfg.obstacle_grid is not None:
        return make_layout(cfg, None)
    if cfg.layout_seed is not None:
        return seeded_layout(cfg, cfg.layout_seed)
    return None


def draw_layout_seed(cfg: SweepConfig, rng: np.random.Generator) -> int:
    """The layout seed of an unpinned env's next episode: uniform over ``cfg.layout_pool`` if set, else over the
    ``layout_split`` (train: [0, 2**31); test: :data:`TEST_LAYOUT_SEEDS`)."""
    pool = cfg.layout_pool if cfg.layout_pool is not None else TEST_LAYOUT_SEEDS if cfg.layout_split == "test" else None
    if pool is None:
        return int(rng.integers(TRAIN_SEEDS))
    return int(pool[int(rng.integers(len(pool)))])


def reset_layout_seed(cfg: SweepConfig, options: dict[str, Any] | None, allowed: tuple[str, ...] = ()) -> int | None:
    """The layout seed that ``reset(options=...)`` asks for (``{"layout_seed": k}``), or None; bad options raise
    ValueError naming them. Keys in ``allowed`` are passed over (PettingZoo's API test sends one)."""
    if not options:
        return None
    unknown = sorted(k for k in options if k != "layout_seed" and k not in allowed)
    if unknown:
        raise ValueError(f"reset options: unknown key(s) {unknown}; the env takes {{'layout_seed': int}}")
    if "layout_seed" not in options:
        return None
    if cfg.obstacle_grid is not None or cfg.layout_seed is not None:
        raise ValueError("reset options: layout_seed chooses the layout of an unpinned env, but this env is pinned")
    seed = check_int("reset options: layout_seed", options["layout_seed"], 0, MAX_LAYOUT_SEED)
    check_split("reset options: layout_seed", seed, cfg.layout_split)
    return seed


def layout_family(cfg: SweepConfig) -> str:
    """``info["layout_family"]``: "custom" for a custom map, else ``layout_family``."""
    return "custom" if cfg.obstacle_grid is not None else cfg.layout_family


def episode_seed(
    cfg: SweepConfig, rng: np.random.Generator, options: dict[str, Any] | None = None, allowed: tuple[str, ...] = ()
) -> int:
    """The layout seed of an episode: the pinned one (CUSTOM_LAYOUT for a custom map), the one ``options`` asks
    for, or one drawn from ``rng`` (:func:`draw_layout_seed`). One rule for the single, vector and team envs;
    the layout itself is then the pinned one or :func:`seeded_layout`."""
    asked = reset_layout_seed(cfg, options, allowed)
    if cfg.obstacle_grid is not None:
        return CUSTOM_LAYOUT
    if cfg.layout_seed is not None:
        return cfg.layout_seed
    return draw_layout_seed(cfg, rng) if asked is None else asked


class _LayoutCache:
    """Layouts already built, by (configuration, seed), least recently used dropped first past ``max_bytes``."""

    def __init__(self, max_bytes: int) -> None:
        self.max_bytes, self.bytes = max_bytes, 0
        self.items: OrderedDict[tuple[tuple, int], Layout] = OrderedDict()

    def get(self, cfg: SweepConfig, seed: int) -> Layout:
        key = (_layout_fields(cfg), seed)
        lay = self.items.get(key)
        if lay is not None:
            self.items.move_to_end(key)
            return lay
        lay = make_layout(cfg, np.random.default_rng(seed))
        self.items[key] = lay
        self.bytes += lay.nbytes
        while self.bytes > self.max_bytes and len(self.items) > 1:
            _, old = self.items.popitem(last=False)
            self.bytes -= old.nbytes
        return lay


def _layout_fields(cfg: SweepConfig) -> tuple:
    """The keywords a seeded layout depends on (its obstacles, tables and goal check): its cache key."""
    return (
        cfg.layout_family,
        cfg.field_size,
        cfg.n_obstacles,
        cfg.obstacle_size,
        cfg.robot_radius,
        cfg.step_length,
        cfg.sensor_model,
        cfg.coverage_goal,
        cfg.max_layout_attempts,
        cfg.min_working_fraction,
    )


LAYOUT_CACHE = _LayoutCache(256 << 20)
"""The process's layout cache: 256 MiB of tables (73 default layouts); set ``LAYOUT_CACHE.max_bytes`` for more."""


def seeded_layout(cfg: SweepConfig, seed: int) -> Layout:
    """The layout that ``seed`` draws for ``cfg``, built once per process (:data:`LAYOUT_CACHE`)."""
    return LAYOUT_CACHE.get(cfg, seed)


def make_layout(cfg: SweepConfig, rng: np.random.Generator | None) -> Layout:
    """Build the configured layout: the custom map, or a random one drawn from ``rng``.

    Random layouts whose working field is below ``cfg.min_working_fraction`` of
    the field, or that fail :meth:`Layout.check_goal`, are redrawn, at most
    ``cfg.max_layout_attempts`` times in all; so are a generated family's layouts
    with a region behind a gap the robot only just fits (:data:`PASSAGE_SHARE`).
    """
    if cfg.obstacle_grid is not None:
        layout = Layout(cfg.obstacle_grid, cfg)
        layout.check_goal(cfg)
        return layout
    if rng is None:
        raise ValueError("a random layout needs a random generator")
    last: LayoutError | None = None
    for _ in range(cfg.max_layout_attempts):
        try:
            if cfg.layout_family == "rects":
                grid, rects = random_obstacles(rng, cfg)
            else:
                from sweep_env.families import family_obstacles

                grid, rects = family_obstacles(cfg, rng), None
            layout = Layout(grid, cfg, rects)
            frac = layout.working_area / cfg.field_size**2
            if frac < cfg.min_working_fraction:
                raise LayoutError(
                    f"the working field is {frac:.1%} of the field, below min_working_fraction="
                    f"{cfg.min_working_fraction}: the start is boxed in"
                )
            layout.check_goal(cfg)
            if cfg.layout_family != "rects":
                slack = passage_slack(cfg.robot_radius)
                share = layout.wider_share(slack)
                if share < PASSAGE_SHARE:
                    raise LayoutError(
                        f"a robot {slack} px wider in radius sweeps {share:.0%} of the working field, below "
                        f"{PASSAGE_SHARE:.0%}: part of it lies behind gaps the robot only just fits (or the start "
                        "does)"
                    )
            return layout
        except PlacementError:
            raise
        except LayoutError as err:
            last = err
    raise LayoutError(
        f"no usable layout in max_layout_attempts={cfg.max_layout_attempts} draws "
        f"({_what(cfg)}, field_size={cfg.field_size}, robot_radius={cfg.robot_radius}); "
        f"last problem: {last}"
    )
