"""What every on-line planner shares: its own map, built from the three readings and its path, and its moves.

A planner knows its pose (``info["position"]``, ``info["heading"]``, through
:class:`~baselines.planners.pose.PoseObservation`) and its own hardware (robot
radius, step length, sensor ranges), nothing of the layout. From them it keeps:

* ``swept``: the pixels its own footprints have covered (exact: it knows where it has been);
* ``field``: the pixels it knows to be working field, those the footprint of a known-free centre covers
  (a centre is free only where its whole disk is);
* ``known``: per pixel, as a possible centre of the robot, +1 free (visited, or read free by a
  sensor), -1 bumped into, -2 likely blocked (a ``close`` reading), 0 unknown. A later free reading clears a
  ``close`` guess, and under motion noise a bump's too: a move is blocked where drift ends it where the body
  cannot be, so there a bump says little of the cell itself;
* ``walled``: the moves (cell, heading) that bumped, which no path takes again and :meth:`Planner.go` does not
  try. A bump along a move the robot has made before is something that moves (another robot): that move is
  not walled, and paths keep out of its cell for 20 steps (``recent``).

Motion noise is something the planner finds out: a move that lands off its lattice target sets ``slack``, the
farthest miss so far (at most MAX_SLACK px). From then on paths run along the ``trail``, the cells within
``slack`` of a visited one (drifted cells are never exactly one lattice move apart), a wall holds for
WALL_MEMORY steps (the same cell is another position next time), and free readings clear bumps. Noise-free,
``slack`` stays 0 and all of this is as if it were not there.

Planners are written as generators of actions (:meth:`Planner.plan`): ``yield
action`` hands one action to the env, and the code after it sees the new pose.
When the plan ends before the episode does (nothing left it can reach), the
robot falls back to a random bounce, so an episode always ends by the goal or
the time limit; under motion noise the plan starts again after WALL_MEMORY steps of it.
"""

from __future__ import annotations

import math
import random
from collections import deque
from collections.abc import Callable, Generator, Iterable, Sequence
from typing import Any, NamedTuple

import numpy as np

from sweep_env.geometry import HEADING_DIRS, disk_offsets, lattice_moves
from sweep_env.sensors import CLOSE, FAR, decode_obs

FORWARD, LEFT, RIGHT = 0, 1, 2
BUMPED, GUESSED = -1, -2  # the two kinds of blocked in a planner's map
EXPLORE = 3  # hops past the first off its trail a backtracking path may make when nothing next to it is left
MAX_SLACK = 3  # px: the most a cell may lie off a visited one and still count as on the trail (motion noise)
WALL_MEMORY = 100  # steps a walled move stays walled under motion noise
Cell = tuple[int, int]
Actions = Generator[int, None, Any]


class Target(NamedTuple):
    """What a backtracking point must be (:meth:`Planner.backtrack`)."""

    gain: int
    """Pixels its footprint must add to what the robot has swept."""
    known: bool = False
    """Whether the sensors must have read it free (else it may be unknown)."""
    accept: Callable[[Cell], bool] | None = None
    """Any test of its own."""


class Canvas:
    """The planner's map: 2-D layers around the start that grow when the robot goes beyond them (the field's size
    is unknown). ``swept``, ``field`` (bool) and ``known`` (int8) share one offset: planner coordinate 0 is index
    ``off``."""

    LAYERS = ("swept", "field", "known")

    def __init__(self, size: int = 256) -> None:
        self.swept = np.zeros((size, size), dtype=bool)
        self.field = np.zeros((size, size), dtype=bool)
        self.known = np.zeros((size, size), dtype=np.int8)
        self.off = size // 2

    def ensure(self, x: int, y: int, margin: int) -> None:
        lo, hi = min(x, y) - margin + self.off, max(x, y) + margin + self.off
        n = self.swept.shape[0]
        if lo >= 0 and hi < n:
            return
        grow = max(n, 2 * (max(-lo, hi - n + 1) + margin))
        for name in self.LAYERS:
            old = getattr(self, name)
            big = np.zeros((n + 2 * grow, n + 2 * grow), dtype=old.dtype)
            big[grow : grow + n, grow : grow + n] = old
            setattr(self, name, big)
        self.off += grow


class Planner:
    """Base of the on-line coverage planners: pose, map, sensing, moves, the generator machinery.

    ``robot_radius``, ``step_length``, ``close_range`` and ``far_range`` are
    the robot's own hardware (SweepField-v0's defaults); ``seed`` seeds only
    the fallback bounce.
    """

    def __init__(
        self,
        robot_radius: int = 10,
        step_length: int = 10,
        close_range: float = 20.0,
        far_range: float = 60.0,
        seed: int | None = None,
    ) -> None:
        self.r = robot_radius
        self.moves = lattice_moves(step_length)
        fp = np.array(disk_offsets(robot_radius))
        self._fp_x, self._fp_y = fp[:, 0], fp[:, 1]
        self.gain_max = len(self._crescent(self.moves[0]))
        # Sensor classes in lattice cell steps k (the footprint touches an obstacle after k steps, the
        # reading is (k - 1/2) * scale px): close k <= kc, far kc < k <= kf, none k > kf.
        self._limits = {}
        for h in range(8):
            scale = math.sqrt(2.0) if HEADING_DIRS[h][0] and HEADING_DIRS[h][1] else 1.0
            kc = math.ceil(close_range / scale + 0.5) - 1
            kf = math.ceil(far_range / scale + 0.5) - 1
            self._limits[h] = (kc, kf)
        self.seed = seed
        self.rng = random.Random(seed)
        self.slack = 0  # per episode (begin_episode); 0 until a move lands off its lattice target

    @classmethod
    def for_config(cls, cfg: Any, seed: int | None = None, **kwargs: Any) -> Planner:
        """A planner with the robot's own hardware (radius, step, sensor ranges) from an env's ``SweepConfig``:
        nothing of its layout."""
        hardware = {k: getattr(cfg, k) for k in ("robot_radius", "step_length", "close_range", "far_range")}
        return cls(seed=seed, **hardware, **kwargs)

    def _crescent(self, move: Cell) -> list[Cell]:
        a = set(disk_offsets(self.r))
        return [(x + move[0], y + move[1]) for x, y in a if (x + move[0], y + move[1]) not in a]

    # ------------------------------------------------------------ Policy
    def begin_episode(self, obs: dict[str, Any]) -> None:
        x, y = obs["position"]
        self.origin = (math.floor(x), math.floor(y))
        self.map = Canvas()
        self.visited: set[Cell] = set()
        self.slack = 0  # the farthest a move has landed from its lattice target (px, Chebyshev), up to MAX_SLACK
        self.trail: set[Cell] = set()  # cells within `slack` of a visited one: what paths go through
        self.bumps = self.backtracks = 0  # this episode's (a plan counts its backtracks)
        self.t = 0  # steps this episode
        self.recent: dict[Cell, int] = {}  # visited cells bumped into lately: another robot stood there
        self.moved: set[tuple[Cell, int]] = set()  # moves (from, heading) made, and their reverses
        self.walled: dict[tuple[Cell, int], int] = {}  # moves that bumped -> the step: not taken again (walls())
        self._observe(obs)
        self._actions = self._run()
        self._fresh = True  # begin_episode has seen the first observation

    def act(self, obs: dict[str, Any]) -> int:
        if not self._fresh:
            self._observe(obs)
        self._fresh = False
        self.t += 1
        return next(self._actions)

    def observe(self, reward: float, next_obs: Any, terminated: bool, truncated: bool) -> None:
        pass

    def seed_actions(self, seed: int) -> None:
        """Reseed the fallback bounce's RNG, the planner's only random choice."""
        self.rng = random.Random(seed)

    # ------------------------------------------------------------ the plan
    def plan(self) -> Actions:
        """The planner's algorithm: yields actions; returns when it has nothing left to sweep."""
        raise NotImplementedError

    def _run(self) -> Actions:
        while True:
            yield from self.plan()
            # Nothing left in reach: bounce at random until the episode ends. Under motion noise the walls
            # expire (walls()), so after WALL_MEMORY steps the plan starts again from where the robot is.
            ended = self.t
            while not self.slack or self.t - ended < WALL_MEMORY:
                advanced = True
                while advanced and self.forward_reading() < CLOSE:
                    before = self.pos
                    yield FORWARD
                    # Under motion noise a move that reads free can be blocked (drift ends it where the body
                    # cannot be): pushing on could last.
                    advanced = self.pos != before
                for _ in range(self.rng.randint(1, 7)):
                    yield LEFT

    # ------------------------------------------------------------ pose and map
    def _observe(self, obs: dict[str, Any]) -> None:
        x, y = obs["position"]
        self.pos: Cell = (math.floor(x) - self.origin[0], math.floor(y) - self.origin[1])
        self.heading: int = int(obs["heading"])
        self.readings = decode_obs(obs["obs"])
        px, py = self.pos
        m = self.map
        m.ensure(px, py, 2 * self.r + 70)  # the rays reach 60 px, the footprint r
        o = m.off
        m.swept[self._fp_y + py + o, self._fp_x + px + o] = True
        if m.known[py + o, px + o] != 1:
            self._free(np.array([px]), np.array([py]))
        if self.pos not in self.visited:
            self.visited.add(self.pos)
            self._trail(self.pos)
        h = self.heading
        for d, reading in zip((h, (h + 2) % 8, (h - 2) % 8), self.readings[:3], strict=True):
            self._read(d, reading)

    def _trail(self, c: Cell) -> None:
        """Put the cells within ``slack`` of visited cell ``c`` on the trail."""
        s = self.slack
        self.trail.update((c[0] + dx, c[1] + dy) for dx in range(-s, s + 1) for dy in range(-s, s + 1))

    def _read(self, d: int, reading: int) -> None:
        """What one sensor's reading tells of the centres along its ray (exact free cells, a likely blocked one)."""
        kc, kf = self._limits[d]
        dx, dy = HEADING_DIRS[d]
        first = 1 if reading == CLOSE else kc + 1 if reading == FAR else kf + 1  # the first step that may touch
        px, py = self.pos
        o, a = self.map.off, self.map.known
        j = np.arange(1, first)
        line = a[py + o + dy * j, px + o + dx * j]
        # A free reading clears a guess, and under motion noise (slack > 0) a bump's too: drift, not the cell, may
        # have blocked that move. Noise-free, a bump stays: the body met something on the way to that cell.
        new = j[line != 1] if self.slack else j[(line != 1) & (line != BUMPED)]
        if new.size:
            self._free(px + dx * new, py + dy * new)
        if reading == CLOSE:  # the footprint touches within kc steps; an obstacle spanning 2r + 1 steps blocks kc
            bx, by = px + dx * kc, py + dy * kc
            if a[by + o, bx + o] == 0:
                a[by + o, bx + o] = GUESSED

    def _free(self, xs: np.ndarray, ys: np.ndarray) -> None:
        """Mark centres ``(xs, ys)`` known free, and the pixels their footprints cover known field."""
        m = self.map
        o = m.off
        m.known[ys + o, xs + o] = 1
        m.field[(ys[:, None] + self._fp_y + o).ravel(), (xs[:, None] + self._fp_x + o).ravel()] = True

    def status(self, c: Cell) -> int:
        """+1 known free, -1 blocked or likely so, 0 unknown (also anywhere the map has not reached yet)."""
        return max(self._mark(c), BUMPED)

    def bumped(self, c: Cell) -> bool:
        """Whether the robot has bumped into ``c`` (a blocked mark that no reading overrides)."""
        return self._mark(c) == BUMPED

    def _mark(self, c: Cell) -> int:
        """The map's value at ``c``: 1, 0, BUMPED or GUESSED (0 where the map has not reached yet)."""
        o, n = self.map.off, self.map.known.shape[0]
        x, y = c[0] + o, c[1] + o
        return int(self.map.known[y, x]) if 0 <= x < n and 0 <= y < n else 0

    def _unswept(self, c: Cell) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The map indices (rows, columns) of the footprint at ``c``, and which of its pixels are unswept."""
        m = self.map
        m.ensure(c[0], c[1], self.r + 1)
        ys, xs = self._fp_y + c[1] + m.off, self._fp_x + c[0] + m.off
        return ys, xs, ~m.swept[ys, xs]

    def gain(self, c: Cell) -> int:
        """Pixels the footprint at ``c`` would add to what the robot has swept (all free if ``c`` is)."""
        return int(np.count_nonzero(self._unswept(c)[2]))

    def sure_gain(self, c: Cell) -> int:
        """Pixels the footprint at ``c`` would add that the robot knows to be field: :meth:`gain` where ``c`` is
        known free, fewer where its footprint may reach into an obstacle (the wall beyond a lane along it)."""
        return self._gains(c)[1]

    def _gains(self, c: Cell) -> tuple[int, int]:
        """:meth:`gain` and :meth:`sure_gain` of ``c``, from one look at the map."""
        ys, xs, unswept = self._unswept(c)
        return int(np.count_nonzero(unswept)), int(np.count_nonzero(unswept & self.map.field[ys, xs]))

    def forward_reading(self) -> int:
        return self.readings.front

    # ------------------------------------------------------------ moves
    def target(self, h: int) -> Cell:
        """Where a forward move along ``h`` would put the robot now."""
        return self.pos[0] + self.moves[h][0], self.pos[1] + self.moves[h][1]

    def turn_to(self, h: int) -> Actions:
        """Rotate the shorter way until the heading is ``h``."""
        while self.heading != h:
            yield LEFT if (h - self.heading) % 8 <= 4 else RIGHT

    def go(self, h: int) -> Generator[int, None, bool]:
        """Face ``h`` and move forward once; True if the robot moved. A walled move is not tried (False at once).
        A bump walls the move and guesses the target blocked, unless the robot has made that move before (then
        another robot stood there; see the module docstring)."""
        before = self.pos
        if (before, h) in self.walls():
            return False
        yield from self.turn_to(h)
        goal = self.target(h)
        yield FORWARD
        if self.pos == before:
            self.bumps += 1
            if (before, h) in self.moved:  # it was free: something that moves stood there (another robot)
                self.recent[goal] = self.t
                return False
            self.walled[(before, h)] = self.t
            if goal not in self.trail:
                self.map.ensure(goal[0], goal[1], 1)
                self.map.known[goal[1] + self.map.off, goal[0] + self.map.off] = BUMPED
            return False
        self.moved.add((before, h))
        if self.pos == goal:  # a noise-free move: the way back checks the same cells
            self.moved.add((goal, (h + 4) % 8))
        else:  # motion noise: the lattice's moves land near, not on, visited cells; paths allow for that
            miss = min(max(abs(self.pos[0] - goal[0]), abs(self.pos[1] - goal[1])), MAX_SLACK)
            if miss > self.slack:
                self.slack = miss
                for c in self.visited:
                    self._trail(c)
        return True

    def walls(self) -> set[tuple[Cell, int]] | dict[tuple[Cell, int], int]:
        """The walled moves in force: all of them, or under motion noise (``slack`` > 0, where a bump may be
        drift's, and the same cell is a different position next time) those of the last WALL_MEMORY steps."""
        if not self.slack:
            return self.walled
        return {m for m, t in self.walled.items() if self.t - t <= WALL_MEMORY}

    def passable(self, c: Cell) -> bool:
        """Whether a path may go through visited cell ``c``: not if the robot bumped into it in the last 20 steps."""
        bumped = self.recent.get(c)
        return bumped is None or self.t - bumped > 20

    def route(
        self, goals: set[Cell], through: set[Cell], headings: tuple[int, ...] = tuple(range(8))
    ) -> list[int] | None:
        """Shortest path (in moves) from the robot to any of ``goals``, through cells of ``through``, by no walled
        move.

        Breadth-first over the robot's own moves; returns the headings to follow, or None.
        """
        start = self.pos
        if start in goals:
            return []
        walled = self.walls()
        prev: dict[Cell, tuple[Cell, int] | None] = {start: None}
        frontier = [start]
        while frontier:
            nxt = []
            for c in frontier:
                for h in headings:
                    q = (c[0] + self.moves[h][0], c[1] + self.moves[h][1])
                    if q in prev or (c, h) in walled:
                        continue
                    if q in goals:
                        prev[q] = (c, h)
                        return self._unwind(prev, q)
                    if q in through and self.passable(q):
                        prev[q] = (c, h)
                        nxt.append(q)
            frontier = nxt
        return None

    @staticmethod
    def gain_threshold(name: str, fraction: float, of: int) -> int:
        """A gain threshold: ``fraction`` (the keyword ``name``, in (0, 1]) of ``of`` pixels, at least one."""
        if not 0.0 < fraction <= 1.0:
            raise ValueError(f"{name} must be in (0, 1], got {fraction!r}")
        return max(1, round(fraction * of))

    def useful(self, c: Cell, gain: int) -> bool:
        """Whether ``c`` is not known blocked and its footprint would add at least ``gain`` swept pixels."""
        return self.status(c) >= 0 and self.gain(c) >= gain

    def backtrack(self, passes: Sequence[Target], explore: int = EXPLORE) -> list[int] | None:
        """Headings to the position, cheapest to reach, that meets the first of ``passes`` any position in reach
        meets (a :class:`Target` each: what its footprint must add, whether the sensors must have read it free,
        and any test of its own).

        BA* plans the way back with A* over its covered cells; here a uniform-cost search over (cell, heading)
        counts what a path really costs in steps, a forward move or a 45 degree rotation each. Paths run through
        the cells the robot has visited and, one move off them, cells the sensors have read free (so the path
        can hop between two lanes, not only follow them). A position the sensors have not read counts only what
        it would add of known field (:meth:`sure_gain`): a footprint half in a wall adds nothing. One search
        serves every pass: it is the one each pass alone would make, and keeps the cheapest position of each.
        When that finds nothing, a second search lets paths and positions go up to ``explore`` + 1 moves off the
        trail, also through cells the robot has not been to and has not bumped into where their footprint would
        add less than every pass asks (the fringe of what it has swept, which a guessed obstacle or an unread
        cell may hide). A state is kept at its first, cheapest arrival, so a path with fewer moves off the trail
        at the same cost is not tried again. None if no position meets any pass.
        """
        path = self._search(passes, 0)
        return path if path is not None or explore == 0 else self._search(passes, explore)

    def _search(self, passes: Sequence[Target], explore: int) -> list[int] | None:
        """:meth:`backtrack`'s search, with ``explore`` hops past the first off the trail (0: one known-free hop)."""
        start = (self.pos, self.heading)
        cost = {start: 0}
        prev: dict[tuple[Cell, int], tuple[tuple[Cell, int], int | None] | None] = {start: None}
        # Every move costs 1, so first in, first out pops in order of cost (and, on a tie, of arrival).
        queue = deque([(0, start, 0)])  # (cost, state, moves off the trail)
        found: dict[int, tuple[Cell, int]] = {}  # pass -> its cheapest end state
        seen: dict[Cell, bool] = {}  # cells already tested against the passes: whether a path may explore them
        least = min(t.gain for t in passes)
        moves, on_trail, status_of, walled = self.moves, self.trail, self.status, self.walls()
        while queue:
            g, state, off = queue.popleft()
            if g > cost[state]:
                continue
            c, h = state
            ng = g + 1
            nexts = [((c, (h + 1) % 8), None, off), ((c, (h - 1) % 8), None, off)]
            q = (c[0] + moves[h][0], c[1] + moves[h][1])
            if (c, h) in walled:
                pass  # a move that bumped is never taken again, into a visited cell or not
            elif q in on_trail:
                if self.passable(q):
                    nexts.append(((q, h), h, 0))
            elif off <= explore:
                status = status_of(q)
                if q not in seen:
                    # An unknown centre counts only what it would add of known field (sure): its footprint may
                    # reach into the obstacle a reading or a bump found, which no move can sweep.
                    if status == 0:
                        g_q, sure = self._gains(q)
                    else:
                        g_q = sure = self.gain(q) if status > 0 or explore else 0
                    if status >= 0:
                        for i, t in enumerate(passes):
                            meets = i not in found and sure >= t.gain and (status > 0 or not t.known)
                            if meets and (t.accept is None or t.accept(q)):
                                prev.setdefault((q, h), (state, h))
                                found[i] = (q, h)
                    seen[q] = explore > 0 and g_q < least and not self.bumped(q)
                    if 0 in found:
                        break
                if status > 0 or seen[q]:  # a hop off the trail
                    nexts.append(((q, h), h, off + 1))
            for nstate, move, trail in nexts:
                if ng < cost.get(nstate, 1 << 30):
                    cost[nstate] = ng
                    prev[nstate] = (state, move)
                    queue.append((ng, nstate, trail))
        if not found:
            return None
        return self._headings(prev, found[min(found)])

    @staticmethod
    def _headings(prev: dict, end: tuple[Cell, int]) -> list[int]:
        """The forward moves (their headings) on the way to ``end``; rotations in between are :meth:`go`'s."""
        out = []
        step = prev[end]
        while step is not None:
            state, move = step
            if move is not None:
                out.append(move)
            step = prev[state]
        return out[::-1]

    @staticmethod
    def _unwind(prev: dict[Cell, tuple[Cell, int] | None], end: Cell) -> list[int]:
        out = []
        step = prev[end]
        while step is not None:
            c, h = step
            out.append(h)
            step = prev[c]
        return out[::-1]

    def follow(self, headings: Iterable[int]) -> Generator[int, None, bool]:
        """Move along a path given as headings; stops at the first bump (False)."""
        for h in headings:
            if not (yield from self.go(h)):
                return False
        return True
