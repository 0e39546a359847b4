"""On-line BA*: boustrophedon motions and A*-style backtracking (Viet et al., Applied Intelligence 2013).

BA* repeats two things until nothing is left: a boustrophedon motion (BM)
that sweeps back-and-forth lanes while an unswept neighbour is left, and, at
the critical point where none is, a backtracking point chosen from the
robot's own map, reached on a shortest path over the cells it has visited.

Here, on SweepField-v0's raster with its three actions:

* Lanes run east-west; the robot moves along a lane one forward step at a
  time while the position ahead is *useful*: not known blocked, and its
  footprint would add at least ``lane_gain`` of Delta S_max pixels to what the
  robot has swept (it knows its own footprints, and every pixel of a free
  footprint is working field).
* A lane shift, north first then south as BA*'s direction priority, is two
  axis steps, the robot's width (20 px), where the sensors have read free the
  cell one axis step beyond the new lane too (the new lane is not the last
  before a wall). Next to a wall a robot-wide lane leaves a sliver that only a
  bump per cell sweeps, so there the shift is one axis step and one diagonal
  step (10 + 7 = 17 px for the default robot): the widest whose lanes leave no
  unswept scallops between them when the robot advances 10 px per step.
  ``lane_shift="diagonal"`` takes that shift everywhere (more lanes, 13 %
  more steps on the paper's field). Where no two-step shift fits, the axis
  step alone gives a half lane along a wall.
* Backtracking (:meth:`~baselines.planners.robot.Planner.backtrack`): the
  position next to the cells the robot has visited that is useful and
  cheapest to reach in steps, moves and rotations (BA* uses A* over its
  covered cells; with unit costs a breadth-first search finds the same
  length). When none is left, the search looks a few moves past the fringe
  of the swept area, where an unread cell or a guessed obstacle may hide
  the way on.
"""

from __future__ import annotations

from baselines.planners.robot import Actions, Planner, Target


class BAStar(Planner):
    """On-line BA* coverage. See the module docstring.

    ``lane_gain`` is the fraction of Delta S_max a position's footprint must add for a lane to go on;
    ``fresh_gain`` the fraction of the footprint a backtracking point must add (BA*'s uncovered cell).
    Backtracking looks for the nearest fresh point first, and only when none is left in reach for the
    nearest one that adds ``lane_gain``: the scraps along obstacles come last.

    ``lane_shift`` is how it moves to the next lane: ``"full"`` (the default) two axis steps, 20 px (the robot's
    width), where the cell one axis step beyond the new lane is read free too, else an axis step then a diagonal
    one, 17 px apart for the default robot; ``"diagonal"`` the latter everywhere. ``"full"`` needs fewer steps on
    the paper's field (layout seeds 0-9: 1.98 x the lower bound against 2.24) and on most other sets of
    layouts, not all (docs/baselines.md).
    """

    name = "ba_star"
    LANE_SHIFTS = ("diagonal", "full")

    def __init__(
        self, *args, lane_gain: float = 0.3, fresh_gain: float = 0.5, lane_shift: str = "full", **kwargs
    ) -> None:
        super().__init__(*args, **kwargs)
        if lane_shift not in self.LANE_SHIFTS:
            raise ValueError(f"lane_shift must be one of {', '.join(map(repr, self.LANE_SHIFTS))}, got {lane_shift!r}")
        self.lane_shift = lane_shift
        self.lane_gain = self.gain_threshold("lane_gain", lane_gain, self.gain_max)
        self.fresh_gain = self.gain_threshold("fresh_gain", fresh_gain, len(self._fp_x))
        self.backtracks = 0
        self._order = {
            h: (h, (h + 1) % 8, (h - 1) % 8, (h + 2) % 8, (h - 2) % 8, (h + 3) % 8, (h - 3) % 8, (h + 4) % 8)
            for h in range(8)
        }

    def useful(self, c: tuple[int, int], gain: int | None = None) -> bool:
        return super().useful(c, self.lane_gain if gain is None else gain)

    def plan(self) -> Actions:
        while True:
            yield from self.boustrophedon(self.lane_axis())
            # Where a new boustrophedon would sweep a region, first; then any fresh point; then the scraps;
            # each first among the points the sensors have read free, then among the unknown ones.
            passes = [
                Target(g, known, self.starts_region if region else None)
                for known in (True, False)
                for g, region in ((self.fresh_gain, True), (self.fresh_gain, False), (self.lane_gain, False))
            ]
            path = self.backtrack(passes)
            if path is None:
                return
            self.backtracks += 1
            yield from self.follow(path)

    def ahead(self, c: tuple[int, int], h: int, steps: int = 6) -> int:
        """Pixels a lane from ``c`` along ``h`` would sweep in its first ``steps`` steps (it stops where not useful)."""
        total = 0
        for _ in range(steps):
            c = (c[0] + self.moves[h][0], c[1] + self.moves[h][1])
            g = self.gain(c)
            if self.status(c) < 0 or g < self.lane_gain:
                break
            total += g
        return total

    def lane_axis(self) -> int:
        """The lane direction for a new boustrophedon: the axis whose lane would sweep most, the heading on a tie."""
        return min((0, 2, 4, 6), key=lambda h: (-self.ahead(self.pos, h, 40), (h - self.heading) % 8 not in (0, 1, 7)))

    def starts_region(self, c: tuple[int, int]) -> bool:
        """Whether a boustrophedon from ``c`` would sweep at least two fresh steps' worth along some axis."""
        return max(self.ahead(c, h) for h in (0, 2, 4, 6)) >= 4 * self.gain_max

    def boustrophedon(self, lane: int) -> Actions:
        """Sweep lanes until no lane can be continued or shifted to."""
        while True:
            if self.useful(self.target(lane)) and (yield from self.go(lane)):
                continue
            back = (lane + 4) % 8
            if not (yield from self.shift(lane, back)):
                return
            lane = back

    def shift(self, lane: int, back: int) -> Actions:
        """Move to the next lane on the first side (north, else south; east, else west) to run ``back`` along it.

        A shift is two axis steps where they fit and the cell one step beyond is read free (``lane_shift="full"``),
        else an axis step then a diagonal one; where neither fits, the axis step alone gives a half lane along
        the obstacle. False if no side is useful.
        """
        sides = (2, 6) if lane in (0, 4) else (0, 4)
        for v in sides:
            diag = (v + 1) % 8 if (back - v) % 8 == 2 else (v - 1) % 8  # between v and the new lane direction
            m1, m2 = self.moves[v], self.moves[diag]
            p1 = (self.pos[0] + m1[0], self.pos[1] + m1[1])
            p2 = (p1[0] + m2[0], p1[1] + m2[1])
            if self.status(p1) < 0:
                continue
            p3 = (p1[0] + m1[0], p1[1] + m1[1])  # two axis steps: the lanes a robot's width apart
            p4 = (p3[0] + m1[0], p3[1] + m1[1])  # read free: the new lane is not the last before a wall
            wide = self.lane_shift == "full" and self.status(p4) > 0
            if wide and self.useful(p3) and self.status(p3) > 0 and self.useful(p2):
                second = v  # two axis steps
            elif self.useful(p2):
                second = diag  # an axis step, then a diagonal one
            else:
                second = None
            if second is not None:
                if not (yield from self.go(v)):
                    continue
                if (yield from self.go(second)):
                    return True
                return self.useful(self.target(back)) or self.useful(self.pos)
            if self.useful(p1) and (yield from self.go(v)):  # a half lane: only the axis step fits
                return True
        return False
