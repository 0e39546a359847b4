"""On-line Spiral-STC: spanning-tree coverage built while moving (Gabriely and Rimon 2002).

The field is a grid of mega-cells, each split into 2 x 2 subcells. Starting
from its own mega-cell, the robot grows a spanning tree depth first: in each
mega-cell it looks for a new neighbour counterclockwise, starting next to the
parent (which makes the tree spiral), moves into it along the right side of
the new tree edge, and, when no new neighbour is left, returns to the parent
along the right side of the edge it came by. Its path thus circles the tree
counterclockwise and passes every subcell of every mega-cell it reaches once.

Here the subcells are the robot's axis step (10 px for the default robot) and
the mega-cells its width (20 px), on the lattice of the robot's axis moves
from its start: subcells the width of the robot (20 px) leave a fifth of
these fields unswept, between the disks of the lanes. What is free the robot
learns from its readings and its bumps. A mega-cell with blocked subcells is
not left out (the basic algorithm's loss): the robot covers its free
subcells, walking around a blocked one over subcells it has visited, and
enters a neighbour over either pair of subcells across their side (in the
spirit of Full Spiral-STC).

When a tree is done, the robot backtracks over visited subcells to the
nearest mega-cell no tree has entered and grows a new tree there. Where its
lattice reaches nothing more (a gap between obstacles may hold no lattice
point), the base planner's backtracking search over all eight moves takes it
to the cheapest position that still adds to the swept area, and a new lattice
starts there.
"""

from __future__ import annotations

from collections.abc import Generator

from baselines.planners.robot import Actions, Cell, Planner, Target

AXES = (0, 2, 4, 6)  # east, north, west, south: counterclockwise on screen
# Around a mega-cell counterclockwise: bottom-left, bottom-right, top-right, top-left (screen y grows down).
CORNERS = ((0, 1), (1, 1), (1, 0), (0, 0))
# Moving along heading d with the tree on its left, the robot leaves a mega-cell from this corner ...
DEPART = {0: 1, 2: 2, 4: 3, 6: 0}
# ... and arrives in the neighbour at this one.
ARRIVE = {0: 0, 2: 1, 4: 2, 6: 3}


class SpiralSTC(Planner):
    """On-line Spiral-STC coverage on mega-cells of the robot's width. See the module docstring.

    ``min_gain`` is the fraction of Delta S_max a subcell must add to be worth a visit, ``fresh_gain`` the
    fraction of the footprint a position must add to be first choice for a new lattice, before one that adds
    ``min_gain`` (BA*'s ``lane_gain`` and ``fresh_gain``).
    """

    name = "spiral_stc"

    def __init__(self, *args, min_gain: float = 0.3, fresh_gain: float = 0.5, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.sub = self.moves[0][0]  # a subcell: one axis step
        self.min_gain = self.gain_threshold("min_gain", min_gain, self.gain_max)
        self.fresh_gain = self.gain_threshold("fresh_gain", fresh_gain, len(self._fp_x))
        self.anchor: Cell = (0, 0)  # the pixel of subcell (0, 0): where the lattice's first tree began
        self.backtracks = 0

    # ------------------------------------------------------------ cells
    def here(self) -> Cell:
        """The subcell the robot is in."""
        return round((self.pos[0] - self.anchor[0]) / self.sub), round((self.pos[1] - self.anchor[1]) / self.sub)

    def pixel(self, s: Cell) -> Cell:
        return self.anchor[0] + s[0] * self.sub, self.anchor[1] + s[1] * self.sub

    @staticmethod
    def mega(s: Cell) -> Cell:
        return s[0] // 2, s[1] // 2

    @staticmethod
    def corner(m: Cell, i: int) -> Cell:
        dx, dy = CORNERS[i % 4]
        return 2 * m[0] + dx, 2 * m[1] + dy

    def neighbour(self, m: Cell, d: int) -> Cell:
        return m[0] + self.moves[d][0] // self.sub, m[1] + self.moves[d][1] // self.sub

    def visited_sub(self, s: Cell) -> bool:
        return self.pixel(s) in self.visited

    def may_be_free(self, s: Cell) -> bool:
        return self.status(self.pixel(s)) >= 0

    # ------------------------------------------------------------ the tree
    def plan(self) -> Actions:
        self.anchor = self.pos
        while True:
            old: set[Cell] = set()  # mega-cells this lattice's trees have entered
            while True:
                yield from self.tree(self.mega(self.here()), old)
                # Backtracking, as on-line STC's successors do: to the nearest mega-cell of this lattice that no
                # tree has entered, over visited subcells; a new tree grows from there.
                goals = self.unreached(old)
                path = self.route(goals, self.trail, AXES) if goals else None
                if path is None:
                    break
                self.backtracks += 1
                yield from self.follow(path)
            # Nothing left in reach on this lattice (a gap between obstacles may hold no lattice point): the
            # cheapest position over all eight moves that still adds to the swept area starts a new lattice.
            passes = [Target(g, known) for known in (True, False) for g in (self.fresh_gain, self.min_gain)]
            path = self.backtrack(passes)
            if path is None:
                return
            self.backtracks += 1
            yield from self.follow(path)
            self.anchor = self.pos

    def tree(self, root: Cell, old: set[Cell]) -> Actions:
        """Grow one spanning tree from ``root`` depth first, counterclockwise, and come back to ``root``."""
        old.add(root)
        # (mega-cell, directions still to scan, direction of the parent or None)
        stack: list[tuple[Cell, list[int], int | None]] = [(root, list(AXES), None)]
        while stack:
            x, dirs, parent = stack[-1]
            while dirs:
                d = dirs.pop(0)
                y = self.neighbour(x, d)
                if y in old or self.covered(y):
                    continue
                old.add(y)
                if (yield from self.cross(x, d)):
                    back = (d + 4) % 8
                    # counterclockwise, starting next to the parent: the spiral order
                    stack.append((y, [(back + 2 * k) % 8 for k in (1, 2, 3)], back))
                    break
                old.discard(y)  # not entered from here: another side, or backtracking, may still reach it
            else:
                stack.pop()
                if parent is not None:
                    yield from self.cross(x, parent)  # back along the right side of the tree edge

    def unreached(self, old: set[Cell]) -> set[Cell]:
        """Pixels of the subcells one axis step from a visited one of this lattice, themselves not visited and
        worth a visit (``useful`` with ``min_gain``: not known blocked, adding pixels), in mega-cells no tree of
        this lattice has entered."""
        goals = set()
        ax, ay = self.anchor
        for p in self.visited:
            if (p[0] - ax) % self.sub or (p[1] - ay) % self.sub:
                continue  # on another lattice
            s = (p[0] - ax) // self.sub, (p[1] - ay) // self.sub
            for h in AXES:
                n = self.neighbour(s, h)  # one subcell over (neighbour() steps the same on either grid)
                q = self.pixel(n)
                if self.mega(n) not in old and q not in self.visited and self.useful(q, self.min_gain):
                    goals.add(q)
        return goals

    def covered(self, m: Cell) -> bool:
        """Whether no subcell of mega-cell ``m`` would add ``min_gain`` pixels (swept from another lattice)."""
        return not any(self.useful(self.pixel(self.corner(m, i)), self.min_gain) for i in range(4))

    def cross(self, m: Cell, d: int) -> Generator[int, None, bool]:
        """From inside mega-cell ``m``, walk counterclockwise to the side towards ``d`` and cross it.

        The right side of the edge first (``DEPART``/``ARRIVE``), the other pair of subcells if that one is
        blocked. False if neither pair can be crossed.
        """
        for dep, arr in ((DEPART[d], ARRIVE[d]), ((DEPART[d] + 1) % 4, (ARRIVE[d] - 1) % 4)):
            a, b = self.corner(m, dep), self.corner(self.neighbour(m, d), arr)
            if not self.may_be_free(b) or not self.may_be_free(a):
                continue
            if not (yield from self.walk(m, a)):
                continue
            if (yield from self.go(d)):
                return True
        return False

    def walk(self, m: Cell, target: Cell) -> Generator[int, None, bool]:
        """Move to subcell ``target`` of ``m``: counterclockwise around ``m``'s subcells, and where a subcell on the
        way is blocked, on the shortest path over visited subcells instead."""
        for _ in range(4):
            s = self.here()
            if s == target:
                return True
            if self.mega(s) != m:
                break
            i = next(k for k in range(4) if self.corner(m, k) == s)
            nxt = self.corner(m, i + 1)
            if not self.may_be_free(nxt):
                break
            d = next(
                h for h in AXES if (s[0] + self.moves[h][0] // self.sub, s[1] + self.moves[h][1] // self.sub) == nxt
            )
            if not (yield from self.go(d)):
                break
        if self.here() == target:
            return True
        path = self.route({self.pixel(target)}, self.trail, AXES)
        if path is None:
            return False
        return (yield from self.follow(path))
