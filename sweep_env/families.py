"""Layout families (``layout_family``): obstacle maps other than the paper's random rectangles.

Each family draws an obstacle grid (True = obstacle, field_size x field_size) from a generator seeded with the
layout seed; :func:`sweep_env.layout.make_layout` then builds, checks and, if needed, redraws it as it does
the paper's ``"rects"``. Sizes scale with the robot: doors and corridors are given in robot diameters.

* ``"rooms"``: 2-3 x 2-3 rooms, walls 4-6 px thick, every wall between two rooms with one door 1.5-3 robot
  diameters wide, and 5-9 pieces of furniture, none within two diameters in front of a door;
* ``"corridors"``: a maze on a coarse grid (a random spanning tree, a few walls more removed for loops),
  corridors 2-4 robot diameters wide between walls 8-14 px thick;
* ``"clutter"``: tables on four thin legs (the robot passes under them), chairs (four legs too close for it to
  pass) and a few small boxes, like a dining room's floor;
* ``"floorplans"``: the hand-made ASCII plans of :mod:`sweep_env.floorplans`, one chosen by the seed, drawn
  reflected and rotated by it (8 symmetries), stretched to the field, with 2-5 small boxes left about.

The robot starts at the field's centre in every family: the generators keep a disk around it free, and no box
within three robot radii of it. :func:`sweep_env.layout.make_layout` redraws a draw where a slightly wider robot
sweeps less than 90 % of the working field (``layout.PASSAGE_SHARE``): no large region behind a gap the robot only
just fits. A family's ``REVISIONS`` entry counts the changes to the layouts it draws.
"""

from __future__ import annotations

import numpy as np

from sweep_env.config import SweepConfig
from sweep_env.floorplans import PLANS, plan_grid
from sweep_env.layout import LayoutError


def _size(rng: np.random.Generator, lo: float, hi: float, fs: int) -> int:
    """An integer size uniform in [lo, hi), at least 1 and less than the field (``hi`` is cut to fit)."""
    lo = max(1, int(lo))
    hi = max(lo + 1, min(int(hi), fs - 1))
    return int(rng.integers(lo, hi)) if hi > lo + 1 else lo


def _place(rng: np.random.Generator, fs: int, w: int, h: int) -> tuple[int, int]:
    """A random top-left corner for a w x h piece inside the field."""
    return int(rng.integers(0, max(1, fs - w))), int(rng.integers(0, max(1, fs - h)))


BOX_TRIES = 20


def _boxes(rng: np.random.Generator, grid: np.ndarray, count: int, lo: float, hi: float, clear: int) -> None:
    """``count`` solid boxes, each side uniform in [lo, hi) px (:func:`_size`), placed anywhere in the field but
    on the square of half-side ``clear`` around its centre (a box there is placed again, and left out after
    ``BOX_TRIES`` tries): a box cut by :func:`_clear_start` would leave the robot a pocket with narrow exits."""
    fs = grid.shape[0]
    c = fs // 2
    for _ in range(count):
        w, h = _size(rng, lo, hi, fs), _size(rng, lo, hi, fs)
        for _ in range(BOX_TRIES):
            x0, y0 = _place(rng, fs, w, h)
            if x0 >= c + clear or x0 + w <= c - clear or y0 >= c + clear or y0 + h <= c - clear:
                grid[y0 : y0 + h, x0 : x0 + w] = True
                break


def _clear_start(grid: np.ndarray, radius: int) -> None:
    """Free the disk of ``radius`` + 2 px around the field's centre (where the robot starts)."""
    fs = grid.shape[0]
    c = fs // 2
    k = radius + 2
    ys, xs = np.ogrid[-k : k + 1, -k : k + 1]
    disk = ys * ys + xs * xs <= k * k
    grid[c - k : c + k + 1, c - k : c + k + 1][disk] = False


def _cuts(rng: np.random.Generator, size: int, parts: int, avoid: int, margin: int) -> list[int]:
    """``parts - 1`` wall positions splitting [0, size) into roughly equal parts, jittered, at least ``margin``
    from the centre ``avoid``."""
    out = []
    for k in range(1, parts):
        base = size * k / parts
        for _ in range(50):
            x = int(base + rng.uniform(-0.12, 0.12) * size)
            if abs(x - avoid) > margin:
                break
        out.append(x)
    return out


def rooms(rng: np.random.Generator, cfg: SweepConfig) -> np.ndarray:
    fs, r = cfg.field_size, cfg.robot_radius
    grid = np.zeros((fs, fs), dtype=bool)
    wall = int(rng.integers(4, 7))
    margin = r + wall + 2
    xs = _cuts(rng, fs, int(rng.integers(2, 4)), fs // 2, margin)
    ys = _cuts(rng, fs, int(rng.integers(2, 4)), fs // 2, margin)
    bx, by = [0, *xs, fs], [0, *ys, fs]

    def door(lo: int, hi: int) -> tuple[int, int]:
        width = int(rng.uniform(1.5, 3.0) * 2 * r)
        width = min(width, hi - lo - 2)
        start = int(rng.integers(lo + 1, max(lo + 2, hi - width)))
        return start, start + width

    # (y0, y1, x0, x1) of each door with its apron: two robot diameters deep on both sides of its wall, so that
    # furniture never narrows a door (one diameter left a slot as wide as the robot, which it cannot pass).
    doors = []
    apron = 4 * r
    for x in xs:  # vertical walls, one door per room they separate
        grid[:, x : x + wall] = True
        for y0, y1 in zip(by[:-1], by[1:], strict=True):
            d0, d1 = door(y0 + wall, y1)
            doors.append((d0, d1, max(0, x - apron), x + wall + apron))
    for y in ys:
        grid[y : y + wall, :] = True
        for x0, x1 in zip(bx[:-1], bx[1:], strict=True):
            d0, d1 = door(x0 + wall, x1)
            doors.append((max(0, y - apron), y + wall + apron, d0, d1))
    _boxes(rng, grid, int(rng.integers(5, 10) * (fs / (40 * r)) ** 2) or 1, 2 * r, 6 * r, 3 * r)  # furniture
    for y0, y1, x0, x1 in doors:  # doors open, and nothing in front of them
        grid[y0:y1, x0:x1] = False
    _clear_start(grid, r)
    return grid


def corridors(rng: np.random.Generator, cfg: SweepConfig) -> np.ndarray:
    fs, r = cfg.field_size, cfg.robot_radius
    wall = int(rng.integers(8, 15))
    # An odd number of cells a side (the field's centre is then the middle cell's centre), filling the field
    # with corridors 2-4 robot diameters wide.
    fits = [k for k in range(1, fs, 2) if 4 * r <= (fs - wall) // k - wall <= 8 * r]
    n = int(rng.choice(fits)) if fits else max(1, ((fs - wall) // (6 * r + wall)) | 1)
    pitch = (fs - wall) // n
    off = (fs - n * pitch - wall) // 2
    grid = np.ones((fs, fs), dtype=bool)  # solid outside the maze
    lines = [off + k * pitch for k in range(n + 1)]
    for i in range(n):  # every cell free, every boundary a wall
        for j in range(n):
            grid[lines[i] + wall : lines[i + 1], lines[j] + wall : lines[j + 1]] = False

    def open_between(a: tuple[int, int], b: tuple[int, int]) -> None:
        (i, j), (k, m) = a, b
        if i == k:  # the vertical wall between columns j and m of row i
            x = lines[max(j, m)]
            grid[lines[i] + wall : lines[i + 1], x : x + wall] = False
        else:
            y = lines[max(i, k)]
            grid[y : y + wall, lines[j] + wall : lines[j + 1]] = False

    seen = np.zeros((n, n), dtype=bool)
    stack = [(n // 2, n // 2)]
    seen[stack[0]] = True
    while stack:  # a random spanning tree of the cells (depth first)
        i, j = stack[-1]
        nbrs = [(i + di, j + dj) for di, dj in ((0, 1), (1, 0), (0, -1), (-1, 0))]
        nbrs = [c for c in nbrs if 0 <= c[0] < n and 0 <= c[1] < n and not seen[c]]
        if not nbrs:
            stack.pop()
            continue
        nxt = nbrs[int(rng.integers(len(nbrs)))]
        open_between((i, j), nxt)
        seen[nxt] = True
        stack.append(nxt)
    for _ in range(int(rng.integers(1, n + 1))):  # a few loops
        i, j = (int(v) for v in rng.integers(0, max(1, n - 1), size=2))
        if n > 1:
            open_between((i, j), (i, j + 1) if rng.random() < 0.5 else (i + 1, j))
    _clear_start(grid, r)
    return grid


def clutter(rng: np.random.Generator, cfg: SweepConfig) -> np.ndarray:
    fs, r = cfg.field_size, cfg.robot_radius
    grid = np.zeros((fs, fs), dtype=bool)

    def legs(x0: int, y0: int, span: int, leg: int) -> None:
        for dx in (0, span - leg):
            for dy in (0, span - leg):
                grid[y0 + dy : y0 + dy + leg, x0 + dx : x0 + dx + leg] = True

    scale = fs / (40 * r)  # counts for the default 400 px field and 10 px robot, scaled by the field's area
    for _ in range(int(rng.integers(5, 9) * scale**2) or 1):  # tables: the robot passes between the legs
        span = _size(rng, 5 * r, 8 * r, fs)
        x0, y0 = _place(rng, fs, span, span)
        legs(x0, y0, span, min(span // 3, _size(rng, 0.3 * r, 0.6 * r, fs)) or 1)
    for _ in range(int(rng.integers(35, 55) * scale**2) or 1):  # chairs: too narrow to pass under
        span = _size(rng, 1.2 * r, 1.8 * r + 1, fs)
        x0, y0 = _place(rng, fs, span, span)
        legs(x0, y0, span, min(span // 3, _size(rng, 0.2 * r, 0.4 * r, fs)) or 1)
    _boxes(rng, grid, int(rng.integers(6, 11) * scale**2) or 1, r, 5 * r, 3 * r)  # boxes and cupboards
    _clear_start(grid, r)
    return grid


def floorplans(rng: np.random.Generator, cfg: SweepConfig) -> np.ndarray:
    names = sorted(PLANS)
    name = names[int(rng.integers(len(names)))]
    grid = plan_grid(name, cfg.field_size)
    if rng.random() < 0.5:
        grid = grid[:, ::-1]
    grid = np.ascontiguousarray(np.rot90(grid, int(rng.integers(4))))
    r = cfg.robot_radius
    _boxes(rng, grid, int(rng.integers(2, 6)), r, 2.5 * r + 1, 3 * r)  # things left about: no two layouts alike
    _clear_start(grid, r)
    return grid


GENERATORS = {"rooms": rooms, "corridors": corridors, "clutter": clutter, "floorplans": floorplans}
# Bump a family's revision when its generator draws other layouts for the same seeds, so that stored results
# on it are redone. Rooms 2: door aprons two robot diameters deep, not one; rooms, clutter, floorplans 2: no box
# near the start; then every generated family one up: a draw with a region behind a gap the robot only just fits
# is redrawn (layout.PASSAGE_SHARE; of the test split, clutter's layouts 13, 14, 19, 31, 32, 38, 47, 51, 53, 69, 87,
# 91 and floorplans' 66 changed).
REVISIONS = {"rects": 1, "rooms": 3, "corridors": 2, "clutter": 3, "floorplans": 3}


def family_obstacles(cfg: SweepConfig, rng: np.random.Generator) -> np.ndarray:
    """The obstacle grid of family ``cfg.layout_family`` (not "rects") drawn from ``rng``; a field too small for
    the family's pieces at this robot size is a LayoutError (redrawn, then reported by make_layout)."""
    if cfg.field_size < 8 * cfg.robot_radius:
        raise LayoutError(
            f"layout_family={cfg.layout_family!r} needs field_size >= 8 x robot_radius "
            f"({8 * cfg.robot_radius} px), got {cfg.field_size}"
        )
    return GENERATORS[cfg.layout_family](rng, cfg)
