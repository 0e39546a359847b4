"""Observation modes for deep RL (``obs_mode``): what each one shows and what it assumes the robot knows.

* ``"discrete"`` (default): the paper's ``Discrete(54)`` state (:func:`sweep_env.encode_obs`).
* ``"features"``: ``Box(7,)`` float32: the front, left and right distances divided by ``far_range`` and
  clipped to [0, 1], S'_t, sin and cos of the heading, and alpha. It assumes what the paper's robot knows,
  with the distances unbucketed.
* ``"egocentric"``: ``Dict(maps=Box(0, 255, (9, 36, 36), uint8), features=...)``. The maps are crops of
  36 x 36 cells around the robot, at 1, 4 and 16 px per cell, turned so that the robot faces up (row 0 is
  ahead), each with three channels: the swept share, the share of obstacles the robot has sensed, and the
  share it knows nothing of (0 to 255). They assume the robot knows where it has been (its swept map) and
  what its sensors have shown: free cells along each sensor's band up to the reading, and the obstacle cells
  the band runs into there. Beyond the field's padding a cell reads as obstacle.

Noise acts in every mode (docs/observations.md): ``sensor_noise`` is in the distances, so in the buckets, the
features and the maps (built from the noisy readings: a short one leaves cells unknown, a long one marks
cells beyond the obstacle free; only a cell that is an obstacle is ever marked as one). On a step whose swept
flag is misread (``swept_flip_prob``), alpha is flipped, the features show 1 - S'_t, and the maps' swept
channel is inverted over the field in front (the footprint after a forward move). ``motion_noise`` moves the
robot; every mode observes from its true pose.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from typing import Any

import numpy as np
from gymnasium import spaces

from sweep_env import geometry, sensors, steering
from sweep_env.config import SweepConfig

EGO_SIZE = 36  # cells a side: the smallest image Stable-Baselines3's NatureCNN takes
EGO_SCALES = (1, 4, 16)  # px per cell
EGO_CHANNELS = ("swept", "obstacle", "unknown")
EGO_COUNTS = ("swept", "obstacle", "free")  # what the block counts hold (unknown = the rest)
COUNT_DTYPES = {4: np.dtype(np.int8), 16: np.dtype(np.int16)}
"""The block counts' integer type per scale: the smallest that holds s * s, signed for the frontier's changes of
-1. At 4 px int8 halves the bytes a crop reads: the compiled crops 1.16-1.48x faster on an evicted cache (the
stepping env's state), 0.95-1.33x on a warm one."""
FEATURES = ("front", "left", "right", "front_swept", "sin_heading", "cos_heading", "alpha")
UNKNOWN, FREE, OBSTACLE = 0, 1, 2

_ANGLES = [math.radians(45.0 * h) for h in range(8)]
_RAD = math.pi / 180.0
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
    maps = spaces.Box(0, 255, shape=(len(cfg.ego_channels) * len(EGO_SCALES), EGO_SIZE, EGO_SIZE), dtype=np.uint8)
    return spaces.Dict({"maps": maps, "features": features_space()})


def features(
    distances: Any, front_swept: Any, misread: Any, heading: Any, alpha: Any, far_range: float, angle: Any = None
) -> np.ndarray:
    """The ``features`` vector (see the module docstring): (7,) for one robot, or (n, 7) from (n, 3) distances
    and (n,) arrays of the rest (the vector env). ``front_swept`` is the true S'_t; where ``misread`` it shows
    1 - S'_t, as alpha (given as observed) is flipped there. Under continuous steering the sine and cosine are
    those of ``angle`` (degrees), computed one value at a time so that one robot and a batch agree bit for bit."""
    d = np.asarray(distances)
    out = np.empty((*d.shape[:-1], 7), dtype=np.float32)
    out[..., :3] = np.clip(d / far_range, 0.0, 1.0)
    out[..., 3] = np.where(misread, 1.0 - np.asarray(front_swept), front_swept)
    if angle is None:
        out[..., 4] = _SIN[heading]
        out[..., 5] = _COS[heading]
    else:
        rad = [float(a) * _RAD for a in np.ravel(angle)]
        out[..., 4] = np.reshape([math.sin(r) for r in rad], np.shape(angle))
        out[..., 5] = np.reshape([math.cos(r) for r in rad], np.shape(angle))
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

    ``known`` holds per padded cell UNKNOWN, FREE or OBSTACLE; swept cells come from the field's state, which
    the owner passes in. Block counts of swept, free and obstacle cells per scale (> 1) are kept up to date,
    so a crop reads one value per cell at any scale. Pickled as ``known`` in two bit planes; the counts are
    rebuilt from it and the swept map at the next crop.
    """

    def __init__(self, cfg: SweepConfig) -> None:
        self.cfg = cfg
        self.counts: dict[int, dict[str, np.ndarray]] | None = None
        self.channels = counted_channels(cfg)
        self.frontier: np.ndarray | None = None
        """With ``"frontier"`` in ``ego_channels``: per padded cell 1 where it is a frontier cell."""
        self.pending: list[np.ndarray] = []
        """Cells swept or newly known free since the frontier was last brought up to date (:func:`refresh_frontier`)."""
        self.bound = False
        """Whether ``known`` and ``counts`` are rows of an :class:`EgoBatch` (the vector env's)."""
        self.sensed: np.ndarray | None = None
        """Bound: the batch's row of :attr:`EgoBatch.sensed`, forgotten at :meth:`reset`."""

    def reset(self, layout, body) -> None:
        """Forget everything for a new episode on ``layout``."""
        lay = self.layout = layout
        self.body = body
        self.pending = []
        if self.bound:  # the batch's rows, zeroed in place
            self.known[:] = UNKNOWN
            self.sensed[:] = -1
            if self.frontier is not None:
                self.frontier[:] = 0
            self._zero_counts()
            return
        self.known = np.zeros(lay.shape[0] * lay.shape[1], dtype=np.int8)
        if "frontier" in self.channels:
            self.frontier = np.zeros(lay.shape[0] * lay.shape[1], dtype=np.int8)
        self.counts = {}
        for s in EGO_SCALES[1:]:
            shape = (-(-lay.shape[0] // s), -(-lay.shape[1] // s))
            self.counts[s] = {c: np.zeros(shape, dtype=COUNT_DTYPES[s]) for c in self.channels}

    def _zero_counts(self) -> None:
        for by_channel in self.counts.values():
            for a in by_channel.values():
                a.fill(0)

    def __getstate__(self) -> dict:
        state = {
            k: v
            for k, v in self.__dict__.items()
            if k not in ("known", "counts", "bound", "frontier", "pending", "sensed")
        }
        if "known" in self.__dict__:
            state["known_bits"] = (np.packbits(self.known == FREE), np.packbits(self.known == OBSTACLE))
        return state

    def __setstate__(self, state: dict) -> None:
        bits = state.pop("known_bits", None)
        self.__dict__.update(state)
        self.counts, self.bound = None, False  # rebuilt at the next crop, from `known` and the swept map
        self.frontier, self.pending, self.sensed = None, [], None
        if bits is not None:
            n = self.layout.shape[0] * self.layout.shape[1]
            free, obstacle = (np.unpackbits(b, count=n).astype(bool) for b in bits)
            self.known = np.where(obstacle, OBSTACLE, np.where(free, FREE, UNKNOWN)).astype(np.int8)

    def _rebuild_counts(self, state: np.ndarray) -> None:
        if self.counts is None:
            known = self.known
            self.reset(self.layout, self.body)  # zero counts (and a blank map, replaced by the sensed one)
            self.known = known
        else:
            self._zero_counts()
        known = self.known
        cells = np.arange(len(state))
        for channel, mask in (("swept", state == 2), ("free", known == FREE), ("obstacle", known == OBSTACLE)):
            self._count(cells[mask], channel)
        if "frontier" in self.channels:  # from scratch: every swept and every free cell is a change
            if self.frontier is None:
                self.frontier = np.zeros(len(state), dtype=np.int8)
            self.frontier[:] = 0
            self.pending = [cells[(state == 2) | (known == FREE)]]
            self.refresh_frontier(state)

    def _count(self, cells: np.ndarray, channel: str) -> None:
        if self.counts is None:  # unpickled: the counts are rebuilt whole at the next crop
            return
        add_blocks(self.counts, cells, self.layout.stride, channel, 1)

    def _mark(self, cells: np.ndarray, value: int) -> None:
        new = cells[self.known[cells] == UNKNOWN]
        if len(new):
            self.known[new] = value
            self._count(new, "free" if value == FREE else "obstacle")
            if value == FREE and self.frontier is not None:
                self.pending.append(new)

    def swept(self, cells: np.ndarray) -> None:
        """Cells the robot (or, in a team, any robot) has just swept (flat indices): swept, and free."""
        self._count(cells, "swept")
        self._mark(cells, FREE)
        if self.frontier is not None:
            self.pending.append(cells)

    def refresh_frontier(self, state: np.ndarray) -> None:
        """Bring the frontier and its block counts up to date with ``state`` (the swept map) for the pending cells."""
        if self.frontier is None or not self.pending:
            return
        cells = np.concatenate(self.pending)
        self.pending = []
        counts, stride = self.counts, self.layout.stride

        def count(changed: np.ndarray, delta: np.ndarray) -> None:
            if counts is not None:  # unpickled: the counts are rebuilt whole at the next crop
                add_blocks(counts, changed, stride, "frontier", delta)

        refresh_frontier(cells, state, self.known, self.frontier, self.layout.shape, count)

    def observe(
        self, state: np.ndarray, cell: int, heading: int, steps: tuple[int, int, int], distances: Any, misread: bool
    ) -> np.ndarray:
        """Sense at ``cell`` facing ``heading`` and return the maps (module docstring: how noise enters).

        ``state`` is the field's flat swept map, ``steps`` the noise-free readings in cell steps, ``distances``
        the observed ones in px.
        """
        self.sense_reading(cell, heading, steps, distances)
        return self.crops(state, cell, heading, misread)

    def sense_reading(self, cell: int, heading: int, steps: tuple[int, int, int], distances: Any) -> None:
        """:meth:`sense` what the sensors reported: the noise-free ``steps``, or with ``sensor_noise`` the steps
        of the observed ``distances`` (px)."""
        if self.cfg.sensor_noise:  # the map is built from what the sensors reported
            body = self.body
            steps = tuple(
                sensors.steps_of(float(x), body.scale[d], body.sensor_offset)
                for x, d in zip(distances, sensors.directions(heading), strict=True)
            )
        self.sense(cell, heading, steps)

    def sense(self, cell: int, heading: int, steps: tuple[int, int, int]) -> None:
        """What the three sensors at ``cell`` show: free cells along each band up to its reading (``steps``),
        and the obstacle cells it meets there; a reading that would leave the array is cut at its edge."""
        lay, body, cfg = self.layout, self.body, self.cfg
        blocked = lay.blocked.ravel()
        row, col = divmod(cell, lay.stride)
        margin = body.radius if cfg.sensor_model == "band" else 0
        for d, k in zip(sensors.directions(heading), steps, strict=True):
            depth = body.strip_depth[d]
            dx, dy = geometry.HEADING_DIRS[d]
            step = dy * lay.stride + dx
            inside = min(_room(col, dx, lay.shape[1], margin), _room(row, dy, lay.shape[0], margin))
            free_to = min(k - 1, depth, inside)
            seen = k <= min(depth + 1, inside)  # the reading ends at an obstacle within the far range
            if cfg.sensor_model == "band":
                offsets, upto = body.band(d)
                self._mark(cell + offsets[: upto[free_to]], FREE)
                if seen:
                    touched = cell + k * step + body.footprint[0] + body.footprint[1]
                    self._mark(touched[blocked[touched]], OBSTACLE)
            else:
                self._mark(cell + step * np.arange(1, free_to + 1), FREE)
                if seen and blocked[cell + k * step]:  # another robot's body is no obstacle of the field
                    self._mark(np.array([cell + k * step]), OBSTACLE)

    def sense_steered(self, x: float, y: float, angle: float, distances: Any) -> None:
        """Continuous steering: what the three sensors at (x, y) facing ``angle`` degrees reported (``distances``,
        px): the cells on each centre line before the reading free, and the obstacle cells met there (for a band
        sensor those of the footprint at the cell its centre would enter; :func:`steering.seen_cells`)."""
        lay, body, cfg = self.layout, self.body, self.cfg
        blocked = lay.blocked.ravel()
        for turn, dist in zip(steering.SENSOR_TURNS, distances, strict=True):
            free, hit = steering.seen_cells(
                lay.shape, lay.pad, x, y, angle + turn, float(dist), body.sensor_offset, cfg.far_range
            )
            self._mark(np.array(free, dtype=np.int64), FREE)
            if hit >= 0:
                touched = np.array([hit]) if cfg.sensor_model == "ray" else hit + body.footprint[0] + body.footprint[1]
                touched = touched[(touched >= 0) & (touched < len(blocked))]
                self._mark(touched[blocked[touched]], OBSTACLE)

    def crops(self, state: np.ndarray, cell: int, heading: int, misread: bool = False) -> np.ndarray:
        """The (9, 36, 36) uint8 maps around a robot at ``cell`` facing ``heading``; ``misread``: the swept
        channel inverted over the field in front (the working cells of the footprint after a forward move)."""
        if self.counts is None:
            self._rebuild_counts(state)
        self.refresh_frontier(state)
        counts, frontier = self.counts, self.frontier
        if misread:  # crop a copy of the swept map (and its counts) with the front's working cells flipped
            lay = self.layout
            front = cell + self.body.move_flat[heading] + self.body.footprint[0] + self.body.footprint[1]
            front = front[state[front] != 0]
            fsign = np.where(state[front] == 2, -1, 1)  # a swept cell now reads unswept, and the other way
            state = state.copy()
            state[front] = 3 - state[front]
            copied = ("swept", "frontier") if frontier is not None else ("swept",)
            counts = {sc: {c: a.copy() if c in copied else a for c, a in by.items()} for sc, by in counts.items()}
            add_blocks(counts, front, lay.stride, "swept", fsign)
            if frontier is not None:  # the frontier of the map as misread
                frontier = frontier.copy()

                def count(changed: np.ndarray, delta: np.ndarray) -> None:
                    add_blocks(counts, changed, lay.stride, "frontier", delta)

                refresh_frontier(front, state, self.known, frontier, lay.shape, count)
        rows = {sc: {c: a[None] for c, a in by.items()} for sc, by in counts.items()}
        cells, headings = np.array([cell]), np.array([heading])
        fr = None if frontier is None else frontier[None]
        return _crop_all(self.known[None], rows, state[None], cells, headings, self.layout.shape, fr)[0]


def add_blocks(
    counts: dict[int, dict[str, np.ndarray]], cells: np.ndarray, stride: int, channel: str, delta: Any
) -> None:
    """Add ``delta`` (a number, or one per cell) to ``channel``'s block counts holding ``cells`` (flat, one map)
    at every scale of ``counts``."""
    rows, cols = np.divmod(cells, stride)
    for s, by in counts.items():
        np.add.at(by[channel], (rows // s, cols // s), delta)


def counted_channels(cfg: SweepConfig) -> tuple[str, ...]:
    """The block counts an :class:`EgoMaps` of ``cfg`` keeps: EGO_COUNTS, and ``"frontier"`` where it is shown."""
    return EGO_COUNTS + (("frontier",) if "frontier" in cfg.ego_channels else ())


def refresh_frontier(
    cells: np.ndarray,
    state: np.ndarray,
    known: np.ndarray,
    frontier: np.ndarray,
    shape: tuple[int, int],
    count: Callable[[np.ndarray, np.ndarray], None],
) -> None:
    """Recompute the frontier flag of ``cells`` (flat, over one map or several stacked, each ``shape``) and of
    their 4-neighbours: a frontier cell is known free, unswept, and has a swept 4-neighbour. ``count(changed,
    delta)`` gets the cells whose flag changed and +1 / -1 for each."""
    h, w = shape
    size = h * w
    cells = np.unique(np.concatenate([cells, cells + 1, cells - 1, cells + w, cells - w]))
    cells = cells[(cells >= 0) & (cells < len(state))]
    local = cells % size
    row, col = local // w, local % w
    near = np.zeros(len(cells), dtype=bool)
    last = len(state) - 1
    for ok, step in ((col > 0, -1), (col < w - 1, 1), (row > 0, -w), (row < h - 1, w)):
        near |= ok & (state[np.clip(cells + step, 0, last)] == 2)
    new = (known[cells] == FREE) & (state[cells] != 2) & near
    changed = new != frontier[cells].astype(bool)
    if changed.any():
        frontier[cells[changed]] = new[changed]
        count(cells[changed], np.where(new[changed], 1, -1))


_DY = {s: np.stack([_OFFSETS[(s, h)][0] for h in range(8)]) for s in EGO_SCALES}  # [heading] -> (k * k,)
_DX = {s: np.stack([_OFFSETS[(s, h)][1] for h in range(8)]) for s in EGO_SCALES}


@functools.cache
def crop_offsets() -> np.ndarray:
    """(3 scales, 2, 8 headings, 36 * 36) int16: the crop cells' (dy, dx) per scale and heading, for the
    compiled crops (``sweep_env.kernels.ego_crops``; int16, so that one heading's table fits L1)."""
    return np.stack([np.stack([_DY[s], _DX[s]]) for s in EGO_SCALES]).astype(np.int16)


@functools.cache
def band_tables(body: Any) -> tuple[np.ndarray, ...]:
    """Per direction d: the band's flat offsets (padded with 0), its counts per step (padded with the last, so
    index -1 reads as a Python list's), its depth, flat step, dx and dy; for :meth:`EgoBatch.sense`."""
    bands = [body.band(d) for d in range(8)]
    length = max(len(o) for o, _ in bands)
    width = max(len(u) for _, u in bands)
    offs = np.zeros((8, length), dtype=np.int64)
    upto = np.zeros((8, width), dtype=np.int64)
    for d, (o, u) in enumerate(bands):
        offs[d, : len(o)] = o
        upto[d] = list(u) + [u[-1]] * (width - len(u))
    dx = np.array([geometry.HEADING_DIRS[d][0] for d in range(8)], dtype=np.int64)
    dy = np.array([geometry.HEADING_DIRS[d][1] for d in range(8)], dtype=np.int64)
    depth = np.array(body.strip_depth, dtype=np.int64)
    return offs, upto, depth, dy * body.stride + dx, dx, dy


class EgoBatch:
    """The egocentric maps of N robots in stacked arrays (the vector env): robot i's :class:`EgoMaps` is bound
    to row i (:meth:`bind`), so its own updates land here, and :meth:`crops` crops every robot at once."""

    def __init__(self, n: int, shape: tuple[int, int], channels: tuple[str, ...] = EGO_COUNTS) -> None:
        h, w = self.shape = shape
        self.channels = channels
        self.known = np.zeros((n, h * w), dtype=np.int8)
        self.frontier = np.zeros((n, h * w), dtype=np.int8) if "frontier" in channels else None
        self.blocks = {
            s: np.zeros((n, len(channels), -(-h // s), -(-w // s)), dtype=COUNT_DTYPES[s]) for s in EGO_SCALES[1:]
        }
        """Per scale, (n, channel, block row, block column): the counts of ``channels`` (EGO_COUNTS, then
        ``"frontier"`` where it is shown), in that channel order."""
        self.counts = {s: {c: a[:, k] for k, c in enumerate(channels)} for s, a in self.blocks.items()}
        self.pending: list[np.ndarray] = []
        """Cells (flat over every robot's map) newly known free by :meth:`sense`, for the frontier."""
        self.sensed = np.full((n, 8, 2), -1, dtype=np.int64)
        """(n, 8 directions, 2): the (cell, steps) of each robot's last sensing along each direction by the
        compiled sensing (kernels.ego_sense), which skips a repeat; -1 since the robot's map was reset or bound."""

    def bind(self, i: int, ego: EgoMaps, state: np.ndarray | None = None) -> None:
        """Make row i ``ego``'s storage; with ``state`` (its swept map), move its current map in and recount."""
        if state is not None:
            self.known[i] = ego.known
        ego.known = self.known[i]
        ego.counts = {s: {c: a[i, k] for k, c in enumerate(self.channels)} for s, a in self.blocks.items()}
        if self.frontier is not None:
            ego.frontier = self.frontier[i]
        ego.bound = True
        ego.sensed = self.sensed[i]
        ego.sensed[:] = -1
        if state is not None:
            ego._rebuild_counts(state)

    def sense(
        self,
        cells: np.ndarray,
        headings: np.ndarray,
        steps: np.ndarray,
        body: Any,
        blocked: np.ndarray,
        slots: np.ndarray,
        rows: Any = None,
    ) -> None:
        """:meth:`EgoMaps.sense` of the robots ``rows`` (all by default) at once, for band sensors and noise-free
        ``steps`` (N, 3): the cells marked are the same, and as those sets are disjoint (a band the body can travel
        holds no obstacle cell), so are the maps and counts. ``blocked`` holds each slot's obstacles as bits, robot
        j's layout in row ``slots[j]`` (:func:`sweep_env.geometry.bit_at`)."""
        h, w = self.shape
        ids = np.arange(len(self.known)) if rows is None else np.asarray(rows)
        offs, upto, depth, step, dx, dy = band_tables(body)
        row, col = np.divmod(cells, w)
        d = sensors.SENSOR_DIRS[headings]  # (n, 3)
        k = steps.astype(np.int64)
        margin, big = body.radius, 1 << 30
        room_x = np.where(dx[d] > 0, w - 1 - margin - col[:, None], np.where(dx[d] < 0, col[:, None] - margin, big))
        room_y = np.where(dy[d] > 0, h - 1 - margin - row[:, None], np.where(dy[d] < 0, row[:, None] - margin, big))
        inside = np.minimum(room_x, room_y)
        free_to = np.minimum(np.minimum(k - 1, depth[d]), inside)
        seen = k <= np.minimum(depth[d] + 1, inside)
        base = (ids * (h * w) + cells)[:, None, None]
        free = np.arange(offs.shape[1]) < upto[d, free_to][..., None]
        self._mark((base + offs[d])[free], FREE)
        fp = body.footprint[0] + body.footprint[1]
        reach = np.where(seen, k, 0)  # where the reading saw nothing, a harmless index (masked out below)
        touched = (cells[:, None] + reach * step[d])[..., None] + fp  # (n, 3, footprint)
        hit = geometry.bit_at(blocked, slots[:, None, None], touched) & seen[..., None]
        self._mark((ids[:, None, None] * (h * w) + touched)[hit], OBSTACLE)

    def _mark(self, cells: np.ndarray, value: int) -> None:
        """Mark the unknown ones of ``cells`` (flat over every robot's map) and count them."""
        flat = self.known.reshape(-1)
        new = np.unique(cells[flat[cells] == UNKNOWN])
        if not len(new):
            return
        flat[new] = value
        if value == FREE and self.frontier is not None:
            self.pending.append(new)
        self._add(new, EGO_COUNTS.index("free" if value == FREE else "obstacle"), 1)

    def _add(self, cells: np.ndarray, channel: int, delta: Any) -> None:
        """Add ``delta`` to the blocks of channel ``channel`` holding ``cells`` (flat over every robot's map)."""
        env, local = np.divmod(cells, self.known.shape[1])
        r, c = np.divmod(local, self.shape[1])
        for s, a in self.blocks.items():
            _, nch, bh, bw = a.shape
            np.add.at(a.reshape(-1), ((env * nch + channel) * bh + r // s) * bw + c // s, delta)

    def refresh_frontier(self, state: np.ndarray, egos: list[EgoMaps]) -> None:
        """Bring every robot's frontier up to date with ``state`` (n, cells), their swept maps: the cells this
        batch marked free and those each robot's :class:`EgoMaps` holds pending (swept ones)."""
        if self.frontier is None:
            return
        size = self.known.shape[1]
        parts = self.pending + [cells + i * size for i, ego in enumerate(egos) for cells in ego.pending]
        self.pending = []
        for ego in egos:
            ego.pending = []
        if not parts:
            return
        k = self.channels.index("frontier")
        cells = np.concatenate(parts)
        flat = (state.reshape(-1), self.known.reshape(-1), self.frontier.reshape(-1))
        refresh_frontier(cells, *flat, self.shape, lambda changed, delta: self._add(changed, k, delta))

    def crops(self, state: np.ndarray, cells: np.ndarray, headings: np.ndarray, rows: Any = None) -> np.ndarray:
        """:meth:`EgoMaps.crops` (no misread) of the robots ``rows`` (all by default) at once: ``state`` their
        swept maps (one row each), ``cells`` and ``headings`` theirs; the same values, element for element (with
        the frontier, after :meth:`refresh_frontier`)."""
        known = self.known if rows is None else self.known[rows]
        frontier = self.frontier if rows is None or self.frontier is None else self.frontier[rows]
        counts = self.counts
        if rows is not None:
            counts = {s: {c: a[rows] for c, a in by.items()} for s, by in counts.items()}
        return _crop_all(known, counts, state, cells, headings, self.shape, frontier)


def _crop_all(
    known_all: np.ndarray,
    counts: dict[int, dict[str, np.ndarray]],
    state: np.ndarray,
    cells: np.ndarray,
    headings: np.ndarray,
    shape: tuple[int, int],
    frontier_all: np.ndarray | None = None,
) -> np.ndarray:
    """The (n, 9, 36, 36) uint8 crops of n robots (n, 12, 36, 36 with ``frontier_all``, their frontier flags):
    ``known_all`` and ``state`` (n, cells) their sensed and swept maps, ``counts`` their block counts (n, blocks,
    blocks) per scale, in an array of ``shape``."""
    n, k = len(cells), EGO_SIZE
    h, w = shape
    row, col = np.divmod(cells, w)
    nch = 3 if frontier_all is None else 4
    out = np.empty((n, nch * len(EGO_SCALES), k * k), dtype=np.uint8)
    env = np.arange(n)[:, None]
    for i, s in enumerate(EGO_SCALES):
        y = row[:, None] + _DY[s][headings]
        x = col[:, None] + _DX[s][headings]
        if s == 1:
            inside = (y >= 0) & (y < h) & (x >= 0) & (x < w)
            flat = np.where(inside, y * w + x, 0) + env * (h * w)
            known = known_all.ravel()[flat]
            swept = state.ravel()[flat] == 2
            obstacle, unknown = known == OBSTACLE, known == UNKNOWN
            front = None if frontier_all is None else frontier_all.ravel()[flat] == 1
            scale = 255
        else:
            c = counts[s]
            bh, bw = c["swept"].shape[1:]
            by, bx = y // s, x // s
            inside = (by >= 0) & (by < bh) & (bx >= 0) & (bx < bw)
            block = np.where(inside, by * bw + bx, 0) + env * (bh * bw)
            swept, obstacle, free = (c[ch].ravel()[block] for ch in EGO_COUNTS)
            unknown = s * s - free - obstacle
            front = None if frontier_all is None else c["frontier"].ravel()[block]
            scale = 255 / (s * s)
        out[:, nch * i] = np.where(inside, swept * scale, 0)
        out[:, nch * i + 1] = np.where(inside, obstacle * scale, 255)
        out[:, nch * i + 2] = np.where(inside, unknown * scale, 0)
        if front is not None:
            out[:, nch * i + 3] = np.where(inside, front * scale, 0)
    return out.reshape(n, nch * len(EGO_SCALES), k, k)


def _room(pos: int, step: int, size: int, margin: int) -> int:
    """Whole steps of ``step`` (-1, 0, 1) from ``pos`` that keep a body of ``margin`` inside [0, size)."""
    if step > 0:
        return size - 1 - margin - pos
    return pos - margin if step < 0 else 1 << 30


def encode(cfg: SweepConfig, field, i: int, reading, ego) -> object:
    """Robot ``i``'s observation in ``cfg.obs_mode`` from its :class:`~sweep_env.dynamics.Reading`."""
    if cfg.obs_mode == "discrete":
        return reading.code
    h = field.heading[i]
    angle = field.angle[i] if cfg.continuous else None
    alpha = reading.code % 2
    feats = features(reading.distances, reading.front_swept, reading.misread, h, alpha, cfg.far_range, angle)
    if cfg.obs_mode == "features":
        return feats
    if cfg.continuous:
        ego.sense_steered(field.x[i], field.y[i], angle, reading.distances)
        maps = ego.crops(field.state, field.cell[i], h, reading.misread)
    else:
        maps = ego.observe(field.state, field.cell[i], h, reading.steps, reading.distances, reading.misread)
    return {"maps": maps, "features": feats}
