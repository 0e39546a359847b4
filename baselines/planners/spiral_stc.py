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
"""

from __future__ import annotations

from collections.abc import Generator

from baselines.planners.robot import Actions, Cell, Planner

AXES = (0, 2, 4, 6)  # east, north, west, south: counterclockwise on screen
# Around a mega-cell counterclockwise: bottom-left, bottom-right, top-right, top-left (screen y grows down).
CORNERS = ((0, 1), (1, 1), (1, 0), (0, 0))
# Moving along heading d with the tree on its left, the robot leaves a mega-cell from this corner ...
DEPART = {0: 1, 2: 2, 4: 3, 6: 0}
# ... and arrives in the neighbour at this one.
ARRIVE = {0: 0, 2: 1, 4: 2, 6: 3}


class SpiralSTC(Planner):
    """On-line Spiral-STC coverage on mega-cells of the robot's width. See the module docstring."""

    name = "spiral_stc"

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.sub = self.moves[0][0]  # a subcell: one axis step

    # ------------------------------------------------------------ cells
    def here(self) -> Cell:
        """The subcell the robot is in."""
        return round(self.pos[0] / self.sub), round(self.pos[1] / self.sub)

    def pixel(self, s: Cell) -> Cell:
        return s[0] * self.sub, s[1] * self.sub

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
        root = self.mega(self.here())
        old = {root}
        # (mega-cell, directions still to scan, direction of the parent or None)
        stack: list[tuple[Cell, list[int], int | None]] = [(root, list(AXES), None)]
        while stack:
            x, dirs, parent = stack[-1]
            while dirs:
                d = dirs.pop(0)
                y = self.neighbour(x, d)
                if y in old:
                    continue
                old.add(y)
                if (yield from self.cross(x, d)):
                    back = (d + 4) % 8
                    # counterclockwise, starting next to the parent: the spiral order
                    stack.append((y, [(back + 2 * k) % 8 for k in (1, 2, 3)], back))
                    break
            else:
                stack.pop()
                if parent is not None:
                    yield from self.cross(x, parent)  # back along the right side of the tree edge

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
        path = self.route({self.pixel(target)}, self.visited, AXES)
        if path is None:
            return False
        return (yield from self.follow(path))
