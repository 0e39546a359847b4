"""``SweepFieldVectorEnv``: N SweepField-v0 envs stepped together with NumPy, for ``gym.make_vec``.

Registered as the ``vector_entry_point`` of every SweepField id, so ``gym.make_vec("SweepField-v0",
num_envs=N)`` uses it (``vectorization_mode="sync"`` still gives Gymnasium's generic one). It is the single
env's dynamics (:mod:`sweep_env.dynamics`) written over arrays: a step gathers the footprints, sensor
readings and front fields of all N robots at once. Given the same seeds it returns the same observations,
rewards, terminations, truncations and infos as N single envs in a ``SyncVectorEnv``, bit for bit, across
autoresets (``AutoresetMode.NEXT_STEP``: the step after an episode ends resets that env and ignores its
action). Noise is counter-based (:mod:`sweep_env.noise`): each env's episode noise seed comes from its own
generator at reset, and a step's draws of all envs are computed in one batched call.

Memory: with a pinned layout (``layout_seed`` or ``layout``) every env reads one layout's tables. Unpinned,
the tables live in N slots (3.4 MB each for the default field, 92 MB at 2000 px); envs on the same layout
share a slot, and a slot keeps its layout until it is needed for another, so resetting over a set of at most
N cached layouts copies nothing. Each layout in use is also held as a ``Layout`` (4.3 MB for the default
field), outside the bound of the process's layout cache: about 7.7 MB per env in all.

Copies (``pickle``, ``copy.deepcopy``) are exact and small: the tables and every array view are rebuilt, the
swept map goes as one bit per cell (:meth:`SweepFieldVectorEnv.__getstate__`).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from sweep_env import kernels, noise, observations, rewards, sensors, steering
from sweep_env.config import check_int, config_from
from sweep_env.dynamics import (
    SWEPT,
    UNSWEPT,
    body_for,
    local_swept_share,
    lower_bound_steps,
    noisy_destination,
    noisy_end,
    steered_pose,
    steered_readings,
    theta_at,
)
from sweep_env.geometry import bit_at
from sweep_env.layout import Layout, episode_seed, goal_cells, layout_family, pinned_layout, seeded_layout

ALL = slice(None)  # every env, as an index


_INFO_KEYS = (
    *("coverage", "coverage_gain", "gain_cells", "gain_max", "front_swept", "position", "heading", "distances"),
    *("collided", "lower_bound_steps", "layout_seed", "layout_family"),
)
"""The info keys of every step (in this order; ``angle`` last with continuous actions)."""
_INFO_PAIRS = tuple(k for key in _INFO_KEYS for k in (key, f"_{key}"))  # each key, then its mask's key


class Grid(NamedTuple):
    """The padded field's geometry, the same for every layout of a configuration (what noisy_end reads)."""

    pad: int
    stride: int
    shape: tuple[int, int]


# What a copy keeps besides the configuration: the per-env dynamic state (the swept map goes apart, as bits).
_DYNAMIC = ("cell", "pos", "heading", "angle", "layout_seed", "swept", "lower", "steps", "noise_seed")


class SweepFieldVectorEnv(VectorEnv):
    """``num_envs`` SweepField-v0 envs in one NumPy-batched env (module docstring). Keywords: SweepConfig's."""

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(
        self,
        num_envs: int = 1,
        max_episode_steps: int | None = None,
        render_mode: str | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        backend: str = "auto",
        **kwargs: Any,
    ) -> None:
        self.num_envs = n = check_int("num_envs", num_envs, 1, 1_000_000)
        modes = (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP)
        if autoreset_mode not in modes and autoreset_mode not in [m.value for m in modes]:
            raise ValueError(f"autoreset_mode must be NEXT_STEP or SAME_STEP (AutoresetMode), got {autoreset_mode!r}")
        self.autoreset_mode = AutoresetMode(autoreset_mode)
        if max_episode_steps is not None:
            check_int("max_episode_steps", max_episode_steps, 1, 10**12)
        self.max_episode_steps = max_episode_steps
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be 'rgb_array' or None for the vector env, got {render_mode!r}")
        self.render_mode = render_mode
        self.config = cfg = config_from(kwargs)
        self.backend = backend
        # Compiled sweeps and front counts (sweep_env.kernels); reward_mode="coverage_tv" reads each swept cell's
        # neighbours and continuous steering walks segments, which only the NumPy path does.
        numpy_only = _numpy_only(cfg)
        if backend == "numba" and numpy_only:
            raise ValueError(
                f"backend='numba' cannot run {numpy_only} (kept on the NumPy path only); use backend='auto' or 'numpy'"
            )
        self._fast = kernels.resolve(backend) and not numpy_only
        self.metadata = {**self.metadata, "render_fps": cfg.render_fps, "autoreset_mode": self.autoreset_mode}
        self._derive()
        self._rngs: list[np.random.Generator] = [seeding.np_random(None)[0] for _ in range(n)]
        self.pinned: Layout | None = pinned_layout(cfg)
        self._allocated = False
        self._autoreset = np.zeros(n, dtype=bool)
        self._pending = False  # whether any env is to reset at the next step (NEXT_STEP)
        self.egos = [observations.EgoMaps(cfg) for _ in range(n)] if cfg.obs_mode == "egocentric" else None

    # ------------------------------------------------------------------ setup
    def _derive(self) -> None:
        """The spaces and the info mask, which follow from the configuration (made again, not pickled)."""
        n = self.num_envs
        self._continuous = self.config.continuous
        self.single_observation_space = observations.observation_space(self.config)
        self.single_action_space = steering.action_space(self.config)
        self.observation_space = batch_space(self.single_observation_space, n)
        self.action_space = batch_space(self.single_action_space, n)
        # Every info key is present in every env: one read-only all-True mask serves as each "_key" mask.
        self._all = np.ones(n, dtype=bool)
        self._all.flags.writeable = False

    def _allocate(self, lay: Layout) -> None:
        """Arrays for all envs, shaped by the first layout (every layout of a config has the same shape)."""
        n, cfg = self.num_envs, self.config
        self.body = body = body_for(cfg, lay.stride)
        self.ncells = nc = lay.shape[0] * lay.shape[1]
        self.stride, self.pad, self.shape = lay.stride, lay.pad, lay.shape  # the same for every layout of a config
        self.grid = Grid(lay.pad, lay.stride, lay.shape)
        self._state = np.zeros((n, nc), dtype=np.int8)  # read as self.state (rebuilt from the planes if stale)
        self._stale = False
        self.flat_state = self._state.reshape(-1)  # one flat index per (env, cell): the fastest gathers
        self.base = np.arange(n, dtype=np.int64) * nc
        # The layout tables live in slots, env i reading slot env_slot[i] (one slot when pinned). Sensor and band
        # steps are cell-major, (slot, cell, heading) uint8, so one cache line holds every reading at a cell;
        # the reachable cells, the fresh swept map and the obstacles (for the egocentric maps) are bits.
        slots = 1 if self.pinned is not None else n
        self.sense_cm = np.zeros((slots, nc, 8), dtype=np.uint8)
        self.band_cm = self.sense_cm if cfg.sensor_model == "band" else np.zeros((slots, nc, 8), dtype=np.uint8)
        nbytes = -(-nc // 8)
        self.reach_bits = np.zeros((slots, nbytes), dtype=np.uint8)
        # The working cells (unswept at an episode's start) as uint64 words, read by the kernels, and as bytes.
        self.fresh_words = np.zeros((slots, nc // 64 + 2), dtype=np.uint64)  # kernels.words' shape
        self.fresh_bits = self.fresh_words.view(np.uint8)
        self.planes = np.zeros((n, nc // 64 + 2, 2), dtype=np.uint64)  # each env's unswept and working cells
        self.blocked_bits = np.zeros((slots, nbytes), dtype=np.uint8) if self.egos is not None else None
        self.slot_of: dict[int, int] = {}  # layout seed -> the slot holding its tables
        self.slot_seed: list[int | None] = [None] * slots  # None: empty
        self.slot_start = np.zeros(slots, dtype=np.int64)  # each slot's layout's start cell and working area
        self.slot_area = np.zeros(slots, dtype=np.int64)
        self.slot_users = np.zeros(slots, dtype=np.int64)
        self.slot_used = np.full(slots, -1, dtype=np.int64)  # when each slot was last taken (LRU among free ones)
        self.env_slot = np.zeros(n, dtype=np.int64) if self.pinned is not None else np.full(n, -1, dtype=np.int64)
        self._clock = 0
        self.cell = np.zeros(n, dtype=np.int64)
        self.pos = np.zeros((n, 2))  # (x, y) px; x and y are views of its columns
        self.x, self.y = self.pos[:, 0], self.pos[:, 1]
        self.heading = np.zeros(n, dtype=np.int64)
        self.angle = np.zeros(n)  # continuous steering: degrees (heading is then the nearest lattice one)
        self.layout_seed = np.zeros(n, dtype=np.int64)
        self.family = np.full(n, layout_family(cfg), dtype=object)
        self.family.flags.writeable = False  # one array serves every info
        self.swept = np.zeros(n, dtype=np.int64)
        self.target = np.zeros(n, dtype=np.int64)
        self.area = np.zeros(n, dtype=np.int64)
        self.tv_change = np.zeros(n, dtype=np.int64)  # this step's change of the swept map's total variation
        self.lower = np.zeros(n, dtype=np.int64)
        self.steps = np.zeros(n, dtype=np.int64)
        self.noise_seed = np.zeros(n, dtype=np.uint64)  # each episode's (sweep_env.noise), 0 when noise-free
        # The robot's geometry as arrays indexed by heading.
        self.move_flat = np.array(body.move_flat, dtype=np.int64)
        self.move_cells = np.array(body.move_cells, dtype=np.int64)
        self.move_dx = np.array([m[0] for m in body.moves], dtype=np.float64)
        self.move_dy = np.array([m[1] for m in body.moves], dtype=np.float64)
        self.move_length = np.array(body.move_length, dtype=np.float64)
        self.gain_max = np.array(body.gain_max, dtype=np.int64)
        self.scale = np.array(body.scale)
        self.footprint = body.footprint[0] + body.footprint[1]
        lengths = [len(f[0]) for f in body.front]
        width = max(lengths)
        # Headings with a shorter front field pad it with offset 0: the robot's own cell, always swept, which
        # adds 1 to the swept cells counted (taken off again) and nothing to the unswept ones.
        self.front = np.zeros((8, width), dtype=np.int64)
        self.front_len = np.array(lengths, dtype=np.int64)
        self.front_pad = width - self.front_len
        for h, (offs, lo) in enumerate(body.front):
            self.front[h, : len(offs)] = offs + lo
        self.front_cols = np.arange(width)
        heads = np.arange(8)
        self.turn = np.stack([heads, (heads + 1) % 8, (heads - 1) % 8])  # [action, heading] -> new heading
        self.dir_scale = self.scale[sensors.SENSOR_DIRS]
        if body.strip_upto:
            depth = max(body.strip_depth)
            self.strip_upto = np.array([u + [u[-1]] * (depth + 1 - len(u)) for u in body.strip_upto], dtype=np.int64)
            self.strip_depth = np.array(body.strip_depth, dtype=np.int64)
        if self.egos is not None:
            # each env's EgoMaps binds to its row at reset
            self.ego_batch = observations.EgoBatch(n, lay.shape, observations.counted_channels(cfg))
        ego = self.egos is not None
        known = self.ego_batch.known if ego else np.zeros((1, 1), dtype=np.int8)
        dummy = {s: np.zeros((1, 3, 1, 1), dtype=d) for s, d in observations.COUNT_DTYPES.items()}
        blocks = self.ego_batch.blocks if ego else dummy
        # One compiled pass per step, where the kernels know every rule the config asks for.
        self._fused = self._fast and cfg.theta_mode == "fixed" and not body.strip_upto and cfg.reward_mode == "paper"
        self._fused = self._fused and not cfg.collision_penalty
        has_frontier = ego and self.ego_batch.frontier is not None
        frontier = {"frontier": self.ego_batch.frontier, "has_frontier": True} if has_frontier else {}
        self.tables = kernels.Tables(
            *(self.flat_state, self.base, self.band_cm, self.sense_cm, self.reach_bits, self.env_slot, nc),
            *(self.move_flat, self.move_cells, self.move_dx, self.move_dy, self.footprint, self.front, self.front_len),
            *(lay.stride, lay.shape[0], lay.pad, self.move_length, self.gain_max, ego, known, blocks[4], blocks[16]),
            *kernels.cell_runs([self.front[h, : self.front_len[h]] for h in range(8)]),
            *(self.planes, *kernels.cell_runs([*body.crescents, self.footprint])),
            **frontier,
            keep_state=not self._fused or ego,  # the egocentric maps and the NumPy steps read the bytes
        )
        self.all_envs = np.arange(n, dtype=np.int64)
        self.observing = kernels.Observing(
            *(sensors.SENSOR_DIRS, self.dir_scale, body.sensor_offset, cfg.close_range, cfg.far_range, cfg.theta),
            *(cfg.sensor_noise, cfg.swept_flip_prob, *cfg.motion_noise),
        )
        self._no_draws = np.zeros((n, 6))  # the noise-free step's draws: none
        self._step_draws = np.zeros((n, 6))  # the fused step's noise, drawn in place
        if self._fused:  # the arrays it reads, bound once (these arrays are only ever changed in place)
            self._bound = kernels.step_state(
                *(self.tables, self.heading, self.cell, self.x, self.y, self.swept, self.steps, self.target),
                *(self.area, self.noise_seed, self.observing, self._step_draws),
            )
        self._allocated = True
        if self.pinned is not None:  # one slot, filled once
            self._fill_slot(0, self.pinned, episode_seed(cfg, None))

    def __getstate__(self) -> dict[str, Any]:
        """The keywords, generators, layout seeds and per-env state; the swept map as bits. Tables and views go."""
        keep = ("num_envs", "max_episode_steps", "render_mode", "autoreset_mode", "config", "metadata", "_rngs")
        keep += ("backend",)  # the kernels are chosen again where the copy is loaded (numba may be missing)
        keep += ("pinned",)
        state = {k: self.__dict__[k] for k in keep}
        state.update(_autoreset=self._autoreset.copy(), egos=self.egos, _allocated=self._allocated)
        if self._allocated:
            state["dynamic"] = {k: getattr(self, k) for k in _DYNAMIC}
            state["swept_bits"] = np.packbits(self.state == SWEPT, axis=1)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        dynamic, bits = state.pop("dynamic", None), state.pop("swept_bits", None)
        allocated = state.pop("_allocated")
        self.__dict__.update(state)
        self._pending = bool(np.count_nonzero(self._autoreset))
        self._fast = kernels.resolve(self.backend) and not _numpy_only(self.config)
        self._derive()
        self._allocated = False
        if allocated:
            seeds = dynamic["layout_seed"]
            self._allocate(self.pinned or seeded_layout(self.config, int(seeds[0])))
            for k, v in dynamic.items():
                np.copyto(getattr(self, k), v)  # into the arrays _allocate made (pos keeps its x, y views)
            swept = np.unpackbits(bits, axis=1, count=self.ncells).astype(bool)
            for i in range(self.num_envs):
                self._set_layout(i, int(seeds[i]))
                fresh = np.unpackbits(self.fresh_bits[self.env_slot[i]], count=self.ncells, bitorder="little")
                np.copyto(self.state[i], np.where(swept[i], SWEPT, fresh))
                self.planes[i, :, 0] = kernels.words(self.state[i] == UNSWEPT)[0]
                self.planes[i, :, 1] = self.fresh_words[self.env_slot[i]]
            for i, ego in enumerate(self.egos or ()):
                self.ego_batch.bind(i, ego, self.state[i])  # its unpickled map into the batch, recounted

    @property
    def state(self) -> np.ndarray:
        """(N, cells) int8: each env's swept map (0 outside the working area, 1 unswept, 2 swept). The fused
        noise-free step keeps only the bit planes (all it reads); the bytes are rebuilt from them when read."""
        if self._stale:
            self._state[:] = self._state_from_planes()
            self._stale = False
        return self._state

    def _state_from_planes(self) -> np.ndarray:
        """The swept map from the bit planes: 1 where unswept, 2 where working and not unswept."""
        unswept, working = (
            np.unpackbits(
                np.ascontiguousarray(self.planes[..., k]).view(np.uint8), axis=-1, count=self.ncells, bitorder="little"
            )
            for k in (0, 1)
        )
        return (2 * working - unswept).astype(np.int8)

    def layout(self, i: int) -> Layout:
        """Env i's layout (the pinned one, or its layout seed's from the process's layout cache)."""
        return self.pinned or seeded_layout(self.config, int(self.layout_seed[i]))

    def _steered_layout(self, i: int) -> Layout:
        """Env i's layout for continuous steering, which walks it every step: held per env (not looked up in the
        layout cache, which may be smaller than the number of envs; not pickled)."""
        held = self.__dict__.setdefault("_held", {})
        seed = int(self.layout_seed[i])
        if i not in held or held[i][0] != seed:
            held[i] = (seed, self.layout(i))
        return held[i][1]

    @property
    def layouts(self) -> list[Layout]:
        """Every env's layout (:meth:`layout`); the env itself keeps only their tables, in its slots."""
        return [self.layout(i) for i in range(self.num_envs)]

    def _set_layout(self, i: int, seed: int) -> Layout | None:
        """Point env i at a slot holding layout ``seed``'s tables: the one that holds it already, or the free slot
        used longest ago, filled with them. Returns the layout if it had to be built (or found in the cache)."""
        lay = None
        if self.pinned is None:
            old = int(self.env_slot[i])  # -1 before the env's first layout
            if old >= 0 and self.slot_seed[old] == seed:  # already there
                slot = old
            else:
                if old >= 0:
                    self.slot_users[old] -= 1
                slot = self.slot_of.get(seed, -1)
                if slot < 0:
                    free = np.flatnonzero(self.slot_users == 0)  # never empty: N slots, N - 1 other envs
                    slot = int(free[np.argmin(self.slot_used[free])])
                    lay = seeded_layout(self.config, seed)
                    self._fill_slot(slot, lay, seed)
                self.slot_users[slot] += 1
            self._clock += 1
            self.slot_used[slot] = self._clock
            self.env_slot[i] = slot
        else:
            slot, lay = 0, self.pinned
        self.area[i] = self.slot_area[slot]
        self.target[i] = goal_cells(self.config.coverage_goal, int(self.slot_area[slot]))
        return lay

    def _fill_slot(self, slot: int, lay: Layout, seed: int) -> None:
        """Copy ``lay``'s tables into ``slot`` (the slot of layout seed ``seed`` from now on)."""
        if self.slot_seed[slot] is not None:
            del self.slot_of[self.slot_seed[slot]]
        self.sense_cm[slot] = lay.sensor_steps.T
        if self.band_cm is not self.sense_cm:
            self.band_cm[slot] = lay.band_steps.T
        nbytes = self.reach_bits.shape[1]
        self.reach_bits[slot] = np.packbits(lay.reach.ravel(), bitorder="little")[:nbytes]
        self.fresh_bits[slot, :nbytes] = np.packbits(lay.fresh_state == UNSWEPT, bitorder="little")[:nbytes]
        if self.blocked_bits is not None:
            self.blocked_bits[slot] = np.packbits(lay.blocked.ravel(), bitorder="little")[:nbytes]
        self.slot_start[slot] = lay.flat(*lay.start)
        self.slot_area[slot] = lay.working_area
        self.slot_seed[slot], self.slot_of[seed] = seed, slot

    def _reset_env(self, i: int, options: dict[str, Any] | None = None) -> None:
        """Episode start of env i, as SweepFieldEnv.reset does it (its layout seed by :func:`episode_seed`)."""
        cfg = self.config
        layout_seed = episode_seed(cfg, self._rngs[i], options)
        if not self._allocated:
            self._allocate(self.pinned or seeded_layout(cfg, layout_seed))
        self.layout_seed[i] = layout_seed
        self._set_layout(i, layout_seed)
        slot = int(self.env_slot[i])
        self._state[i] = np.unpackbits(self.fresh_bits[slot], count=self.ncells, bitorder="little")  # 1: unswept
        self.planes[i] = self.fresh_words[slot, :, None]  # unswept = working at the start
        start = int(self.slot_start[slot])
        row, col = divmod(start, self.stride)
        self.cell[i] = start
        self.x[i], self.y[i] = col - self.pad + 0.5, row - self.pad + 0.5
        self.heading[i] = cfg.start_heading
        self.angle[i] = 45.0 * cfg.start_heading
        self.steps[i] = 0
        if cfg.noisy:  # after the layout draw, as SweepFieldEnv.reset draws it
            self.noise_seed[i] = noise.draw_seed(self._rngs[i])
        if self.egos is not None:
            if not self.egos[i].bound:
                self.ego_batch.bind(i, self.egos[i])
            self.egos[i].reset(self.layout(i), self.body)
        self.swept[i] = 0
        self.swept[i] = self._sweep(np.array([i]), self.cell[i : i + 1])[0]
        self.lower[i] = lower_bound_steps(int(self.target[i]), int(self.swept[i]), self.body.max_gain)

    # ------------------------------------------------------------------ API
    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        """Reset every env. ``seed``: an int (env i gets seed + i), None, or a list of N; ``options``:
        ``{"layout_seed": k}`` for every env, or a list of N seeds (None: drawn as usual), unpinned envs only."""
        n = self.num_envs
        seeds = [None] * n if seed is None else [seed + i for i in range(n)] if isinstance(seed, int) else seed
        if len(seeds) != n:
            raise ValueError(f"seed must be an int, None or a list of {n} seeds, got {seed!r}")
        per_env: list[dict[str, Any] | None] = [options] * n
        if options and "layout_seed" in options and not isinstance(options["layout_seed"], int | np.integer):
            asked = options["layout_seed"]
            if isinstance(asked, str | bytes) or not hasattr(asked, "__len__") or len(asked) != n:
                raise ValueError(f"reset options: layout_seed must be an int or a sequence of {n}, got {asked!r}")
            per_env = [{**options, "layout_seed": k} if k is not None else None for k in asked]
        for i, s in enumerate(seeds):
            if s is not None:
                self._rngs[i] = seeding.np_random(s)[0]
        for i in range(n):
            self._reset_env(i, per_env[i])
        self._autoreset[:] = False
        self._pending = False
        zero = np.zeros(n, dtype=np.int64)
        return self._observe(zero, self.gain_max[self.heading], np.zeros(n, dtype=bool))

    def step(self, actions: Any) -> tuple[Any, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """One step of every env with ``actions`` (N action ids): observations, rewards (eq. 3, or ``reward_mode``'s),
        terminated, truncated and infos as arrays; an env whose episode ended is reset as its ``autoreset_mode``
        says."""
        if not self._allocated:
            raise RuntimeError("call reset() before step()")
        n = self.num_envs
        if self._continuous:
            return self._steer(actions)
        act = np.asarray(actions)
        if act.shape != (n,) or act.dtype.kind not in "iu":
            raise ValueError(f"actions must be {n} integers in {{0, 1, 2}}, got {actions!r}")
        act = act.astype(np.int64, copy=False)
        if self._fused:  # the kernel checks the actions itself when no env resets first
            if not self._pending or kernels.valid_actions(act, 3):
                out = self._step_fused(act)
                if out is not None:
                    return out
            raise ValueError(f"actions must be {n} integers in {{0, 1, 2}}, got {actions!r}")
        if not (kernels.valid_actions(act, 3) if self._fast else (act.view(np.uint64) <= 2).all()):
            raise ValueError(f"actions must be {n} integers in {{0, 1, 2}}, got {actions!r}")
        cfg = self.config
        reset = self._autoreset
        live = ~reset
        if reset.any():  # NEXT_STEP autoreset: this step resets them and ignores their actions
            for i in np.flatnonzero(reset):
                self._reset_env(i)
            act = np.where(live, act, 0)  # forward keeps the heading; live & (act == 0) moves only live envs
        self.steps += live
        draws = self._draws() if cfg.noisy else None  # this step's noise, every env at once
        h0 = self.heading  # replaced, not changed in place, below
        if cfg.reward_mode == "coverage_tv":
            self.tv_change[:] = 0
        gain_max = self.gain_max[h0]
        gain = None
        fwd = live & (act == 0)
        if cfg.noisy_motion:
            moved, gain, collided = self._forward_noisy(fwd, draws)
        elif self._fast:  # move, sweep and count in one compiled loop
            moved, gain = kernels.forward(self.tables, fwd, h0, self.cell, self.x, self.y, self.swept)
            collided = fwd ^ moved
        else:
            dest = self.cell + self.move_flat[h0]
            moved = fwd & ~self._blocked(h0)
            collided = fwd ^ moved
            np.copyto(self.cell, dest, where=moved)
            np.add(self.x, self.move_dx[h0], out=self.x, where=moved)
            np.add(self.y, self.move_dy[h0], out=self.y, where=moved)
        if gain is None:
            gain = np.zeros(n, dtype=np.int64)
            idx = np.flatnonzero(moved)
            if len(idx):
                gain[idx] = self._sweep(idx, self.cell[idx])
        self.heading = self.turn[act, h0]  # forward keeps it
        reward = rewards.reward(cfg, gain, gain_max, self.area, self.tv_change, collided)  # eq. (3) by default
        terminated = live & (self.swept >= self.target)
        truncated = live & (self.steps >= self.max_episode_steps) if self.max_episode_steps else np.zeros(n, bool)
        reward[reset] = 0.0
        obs, info = self._observe(gain, gain_max, collided, draws=draws)
        return self._done(obs, reward, terminated, truncated, info)

    def _step_fused(self, act: np.ndarray) -> tuple[Any, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]] | None:
        """:meth:`step` in one compiled pass (kernels.step): step counts, noise, moves, rewards, readings; None
        (nothing changed) if an action is out of range."""
        reset = self._autoreset
        if self._pending:  # NEXT_STEP autoreset: this step resets them and ignores their actions
            for i in np.flatnonzero(reset):
                self._reset_env(i)
        mv, r, ended = kernels.step(self._bound, act, reset, self.max_episode_steps or 0)
        self._stale = not self.tables.keep_state
        if ended < 0:
            return None
        obs, info = self._finish(r, mv.gain, mv.gain_max, mv.collided, ALL, (mv.coverage, mv.coverage_gain))
        return self._done(obs, mv.reward, mv.terminated, mv.truncated, info, ended)

    def _steer(self, actions: Any) -> tuple[Any, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """:meth:`step` under continuous steering: env by env with the single env's :func:`steered_pose`."""
        n, cfg = self.num_envs, self.config
        try:
            act = np.asarray(actions, dtype=np.float64)
        except (TypeError, ValueError):
            act = np.zeros(0)
        if act.shape != (n, 2) or not np.isfinite(act).all() or (np.abs(act) > 1.0).any():
            raise ValueError(f"actions must be {n} pairs (forward, turn) of numbers in [-1, 1], got {actions!r}")
        reset = self._autoreset
        live = ~reset
        for i in np.flatnonzero(reset):  # NEXT_STEP autoreset: this step resets them and ignores their actions
            self._reset_env(i)
        self.steps += live
        draws = self._draws() if cfg.noisy else None
        if cfg.reward_mode == "coverage_tv":
            self.tv_change[:] = 0
        moved = np.zeros(n, dtype=bool)
        collided = np.zeros(n, dtype=bool)
        gain_max = self.gain_max[self.heading]  # a reset env's
        for i in np.flatnonzero(live):
            z = (float(draws.z_len[i]), float(draws.z_ang[i])) if cfg.noisy_motion else (0.0, 0.0)
            a = (float(act[i, 0]), float(act[i, 1]))
            x, y, angle = float(self.x[i]), float(self.y[i]), float(self.angle[i])
            pose = steered_pose(cfg, self.body, self._steered_layout(i), x, y, angle, a, z)
            self.angle[i], self.heading[i], collided[i], moved[i] = pose.angle, pose.heading, pose.collided, pose.moved
            gain_max[i] = pose.gain_max
            if pose.moved:
                self.x[i], self.y[i], self.cell[i] = pose.x, pose.y, pose.cell
        gain = np.zeros(n, dtype=np.int64)
        idx = np.flatnonzero(moved)
        if len(idx):
            gain[idx] = self._sweep(idx, self.cell[idx])
        reward = rewards.reward(cfg, gain, gain_max, self.area, self.tv_change, collided)
        terminated = live & (self.swept >= self.target)
        truncated = live & (self.steps >= self.max_episode_steps) if self.max_episode_steps else np.zeros(n, bool)
        reward[reset] = 0.0
        obs, info = self._observe(gain, gain_max, collided, draws=draws)
        return self._done(obs, reward, terminated, truncated, info)

    def _done(
        self,
        obs: Any,
        reward: np.ndarray,
        terminated: np.ndarray,
        truncated: np.ndarray,
        info: dict[str, Any],
        ended: int | None = None,
    ) -> tuple[Any, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """The step's result, the envs that ended it (``ended`` of them, counted here if None) reset now
        (SAME_STEP) or marked to reset next (NEXT_STEP)."""
        done = terminated | truncated
        ended = np.count_nonzero(done) if ended is None else ended
        if self.autoreset_mode == AutoresetMode.SAME_STEP:
            if ended:
                obs, info = self._reset_now(np.flatnonzero(done), obs, info)
        else:
            self._autoreset, self._pending = done, ended > 0
        return obs, reward, terminated, truncated, info

    def _reset_now(self, ids: np.ndarray, obs: Any, info: dict[str, Any]) -> tuple[Any, dict[str, Any]]:
        """SAME_STEP autoreset: envs ``ids`` ended this step; their final observation and info go to
        ``info["final_obs"]`` and ``info["final_info"]`` (as SyncVectorEnv puts them), then they reset."""
        n = self.num_envs
        mask = np.zeros(n, dtype=bool)  # the envs that have a final observation and info
        mask[ids] = True
        mask.flags.writeable = False
        final_obs = np.full(n, None, dtype=object)
        for i in ids:
            final_obs[i] = self._one_obs(obs, i)
        final_info: dict[str, Any] = {}
        for key, value in info.items():
            if key.startswith("_"):
                continue
            part = np.full(n, None, dtype=object) if value.dtype == object else np.zeros_like(value)
            part[ids] = value[ids]
            final_info[key], final_info[f"_{key}"] = part, mask
        for i in ids:
            self._reset_env(int(i))
        new_obs, new_info = self._observe(np.zeros(len(ids), np.int64), self.gain_max[self.heading[ids]], None, ids)
        if isinstance(obs, dict):
            for k in obs:
                obs[k][ids] = new_obs[k]
        else:
            obs[ids] = new_obs
        info = dict(info)
        for key in new_info:
            if not key.startswith("_"):
                info[key] = info[key] if info[key].flags.writeable else info[key].copy()  # the shared family
                info[key][ids] = new_info[key]
        info.update(final_obs=final_obs, _final_obs=mask, final_info=final_info, _final_info=mask)
        return obs, info

    def _one_obs(self, obs: Any, i: int) -> Any:
        """Env i's observation as the single env returns it (a Python int in the discrete mode)."""
        if isinstance(obs, dict):
            return {k: v[i].copy() for k, v in obs.items()}
        return int(obs[i]) if self.config.obs_mode == "discrete" else obs[i].copy()

    # Gymnasium's vector API for sub-env attributes: what SweepFieldEnv would answer, env by env.
    _PER_ENV = {  # the common ones, read off the arrays without building sub_env(i)
        "np_random": lambda self, i: self._rngs[i],
        "layout": lambda self, i: self.layouts[i],
        "layout_seed": lambda self, i: int(self.layout_seed[i]),
        "coverage": lambda self, i: float(self.swept[i] / self.area[i]),
        "lower_bound_steps": lambda self, i: int(self.lower[i]),
        "observation_space": lambda self, i: self.single_observation_space,
        "action_space": lambda self, i: self.single_action_space,
    }

    _SHARED = ("config", "render_mode", "metadata", "spec", "max_episode_steps")

    def get_attr(self, name: str) -> tuple[Any, ...]:
        """The attribute ``name`` of each sub-env, as ``SyncVectorEnv.get_attr`` gives it: any attribute of a
        :class:`~sweep_env.SweepFieldEnv` holding that env's state (:meth:`sub_env`); a shared one (``config``,
        ``render_mode``, ``metadata``, ``spec``) once per env."""
        if name in self._PER_ENV:
            if not self._allocated and name not in ("np_random", "observation_space", "action_space"):
                raise RuntimeError(f"call reset() before get_attr({name!r})")
            return tuple(self._PER_ENV[name](self, i) for i in range(self.num_envs))
        if name in self._SHARED:
            return (getattr(self, name),) * self.num_envs
        if not self._allocated:
            raise RuntimeError(f"call reset() before get_attr({name!r})")
        views = [self.sub_env(i) for i in range(self.num_envs)]
        if not hasattr(views[0], name):
            raise AttributeError(f"get_attr: a sub-env (SweepFieldEnv) has no attribute {name!r}")
        return tuple(getattr(v, name) for v in views)

    def sub_env(self, i: int) -> Any:
        """Env ``i`` as a :class:`~sweep_env.SweepFieldEnv` holding its state now (layout, swept map, pose,
        generator, noise stream), for reading its attributes and calling its methods. The swept map is env i's
        row of the vector env's array, shared, not copied; step the vector env, not the sub-env."""
        check_int("i", i, 0, self.num_envs - 1)
        if not self._allocated:
            raise RuntimeError("call reset() before sub_env()")
        views = self.__dict__.setdefault("_views", {})  # made once per env; not pickled (__getstate__)
        if i not in views:
            from sweep_env.env import SweepFieldEnv

            views[i] = SweepFieldEnv(render_mode=self.render_mode, **self.config.keywords())
        env, lay = views[i], self.layouts[i]
        f = env.field
        f.use_layout(lay, int(self.layout_seed[i]))
        f.state = self.state[i]
        f.cell[0], f.heading[0], f.angle[0] = int(self.cell[i]), int(self.heading[i]), float(self.angle[i])
        f.x[0], f.y[0] = float(self.x[i]), float(self.y[i])
        f.swept, f.noise_seed, f.t = int(self.swept[i]), int(self.noise_seed[i]), int(self.steps[i])
        env.layout, env.np_random, env.lower_bound_steps, env._started = lay, self._rngs[i], int(self.lower[i]), True
        if self.egos is not None:
            env.ego = self.egos[i]
        env._t, env._return, env._reading = int(self.steps[i]), None, None  # the overlay's: step and coverage
        return env

    def set_attr(self, name: str, values: Any) -> None:
        """Set ``np_random`` of each sub-env (a list of N generators, or one for all); everything else of a
        sub-env follows from its frozen ``config`` and cannot be set."""
        if name != "np_random":
            raise AttributeError(f"set_attr: only 'np_random' can be set (the config is frozen), got {name!r}")
        gens = list(values) if isinstance(values, list | tuple) else [values] * self.num_envs
        if len(gens) != self.num_envs or not all(isinstance(g, np.random.Generator) for g in gens):
            raise ValueError(
                f"set_attr('np_random', ...) needs {self.num_envs} numpy Generators or one, got {values!r}"
            )
        self._rngs = gens

    def call(self, name: str, *args: Any, **kwargs: Any) -> tuple[Any, ...]:
        """Call method ``name`` of each sub-env with the arguments, or get its attribute if it is not callable
        (``SyncVectorEnv.call``'s rule); ``render`` gives the frames. ``reset`` and ``step`` are refused: a sub-env
        shares its swept map with the vector env, which would not see the change."""
        if name in ("reset", "step"):
            raise ValueError(f"call({name!r}) would change the sub-envs behind the vector env; use envs.{name}()")
        if name == "render":
            frames = self.render(*args, **kwargs)
            return frames if frames is not None else (None,) * self.num_envs
        return tuple(v(*args, **kwargs) if callable(v) else v for v in self.get_attr(name))

    def render(self) -> tuple[np.ndarray, ...] | None:
        if self.render_mode is None:
            return None
        from sweep_env import render

        frames = tuple(render.draw_field(self.sub_env(i).field, self.config) for i in range(self.num_envs))
        if self.config.render_overlay:  # coverage and step of each env (its return is the caller's sum)
            for i, frame in enumerate(frames):
                lines = render.overlay_lines(float(self.swept[i] / self.area[i]), int(self.steps[i]))
                render.draw_overlay(frame, lines, self.config.render_scale)
        return frames

    # ------------------------------------------------------------- internals
    def _blocked(self, h: np.ndarray, idx: Any = ALL) -> np.ndarray:
        """Field.blocked for the envs ``idx`` facing ``h``: the body would touch an obstacle along the move."""
        cell, slot = self.cell[idx], self.env_slot[idx]
        band = self.band_cm[slot, cell, h]
        return (band <= self.move_cells[h]) | ~bit_at(self.reach_bits, slot, cell + self.move_flat[h])

    def _forward_noisy(
        self, fwd: np.ndarray, draws: noise.Deviates
    ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
        """Forward moves of the envs ``fwd`` under motion noise (Field.forward's rule): returns (moved, gain or
        None when the moves are still to be swept, collided). Compiled, or env by env with the single env's
        functions."""
        cfg = self.config
        if self._fast:
            moved, gain = kernels.forward_noisy(
                self.tables, fwd, draws, cfg.motion_noise, self.heading, self.cell, self.x, self.y, self.swept
            )
            return moved, gain, fwd ^ moved
        moved = np.zeros(self.num_envs, dtype=bool)
        for i in np.flatnonzero(fwd):
            h, cell, lay = int(self.heading[i]), int(self.cell[i]), self.grid
            nx, ny = noisy_destination(
                float(self.x[i]),
                float(self.y[i]),
                self.body.move_length[h],
                45.0 * h,
                cfg.motion_noise,
                float(draws.z_len[i]),
                float(draws.z_ang[i]),
            )
            end, span = noisy_end(lay, cell, nx, ny)
            slot = self.env_slot[i]
            if self.band_cm[slot, cell, h] <= span or end < 0 or not bit_at(self.reach_bits, slot, end):
                continue
            self.x[i], self.y[i], self.cell[i] = nx, ny, end
            moved[i] = True
        return moved, None, fwd ^ moved

    def _draws(self, idx: Any = ALL) -> noise.Deviates:
        """This step's noise of the envs ``idx``, at each env's step index (:func:`sweep_env.noise.deviates`)."""
        return (kernels.deviates if self._fast else noise.deviates)(self.noise_seed[idx], self.steps[idx])

    def _sweep(self, idx: np.ndarray, cells: np.ndarray) -> np.ndarray:
        """Sweep the footprints of envs ``idx`` at ``cells``; return the cells each newly swept."""
        if self._fast:
            gain = kernels.sweep(self.tables, idx, cells)
            self._stale = not self.tables.keep_state
        else:
            where = (cells + self.base[idx])[:, None] + self.footprint
            fresh = self.flat_state[where] == UNSWEPT
            gain = fresh.sum(axis=1, dtype=np.int64)  # int64: a large footprint overflows int16
            if self.config.reward_mode == "coverage_tv":
                change = rewards.sweep_tv(self.flat_state, where[fresh], self.stride)
                self.tv_change[idx] = np.bincount(np.repeat(np.arange(len(idx)), gain), change, len(idx))
            self.flat_state[where] = SWEPT
            if self.egos is not None:
                for k, i in enumerate(idx):
                    if gain[k]:
                        self.egos[i].swept(where[k][fresh[k]] - self.base[i])
        self.swept[idx] += gain
        return gain

    def _sensor_steps(self, idx: Any = ALL) -> np.ndarray:
        dirs = sensors.SENSOR_DIRS[self.heading[idx]]
        return self.sense_cm[self.env_slot[idx][:, None], self.cell[idx][:, None], dirs]

    def _front_swept(self, idx: Any = ALL) -> np.ndarray:
        """S'_t of the envs ``idx``, as Field.front_swept (1 for a blocked move)."""
        h, cell, body = self.heading[idx], self.cell[idx], self.body
        if self._fast and not body.strip_upto:
            envs = self.all_envs[idx]  # the env indices, whatever form idx takes
            sweepable, unswept, blocked = kernels.front_counts(self.tables, envs, self.heading, self.cell)
            return _front_share(sweepable, unswept, blocked)
        blocked = self._blocked(h, idx)
        where = self.front[h]
        where += (self.base[idx] + cell)[:, None]
        if body.strip_upto:
            reach = self.band_cm[self.env_slot[idx], cell, h].astype(np.int64)
            count = self.strip_upto[h, np.minimum(self.strip_depth[h], reach - 1)]
            valid = self.front_cols[None, :] < count[:, None]
            # Clipped: past its kept part the strip can leave the array; those entries are masked out.
            v = self.flat_state[np.clip(where, 0, len(self.flat_state) - 1)]
            sweepable = ((v != 0) & valid).sum(axis=1)
            unswept = ((v == UNSWEPT) & valid).sum(axis=1)
        else:
            v = self.flat_state[where]
            # Cells are 0 (not working), 1 (unswept) or 2 (swept): the sum and the odd ones give both counts.
            total = v.sum(axis=1, dtype=np.int64)  # int64: a large front field overflows int16
            unswept = (v & 1).sum(axis=1, dtype=np.int64)
            sweepable = (total + unswept) // 2 - self.front_pad[h]
        return _front_share(sweepable, unswept, blocked)

    def _theta(self, envs: Any) -> Any:
        """theta_t of eq. (2) for the envs ``envs`` (Field.theta's rule, env by env unless fixed)."""
        cfg = self.config
        if cfg.theta_mode == "fixed":
            return cfg.theta
        out = np.empty(len(envs))
        for j, i in enumerate(envs):
            local = 0.0
            if cfg.theta_mode == "local":
                local = local_swept_share(self.state[i], self.shape, int(self.cell[i]), self.body.theta_radius)
            out[j] = theta_at(cfg, float(self.swept[i] / self.area[i]), local)
        return out

    def _readings(self, idx: Any, draws: noise.Deviates | None) -> kernels.Readings:
        """The sensor readings, S'_t, alpha and state codes of the envs ``idx`` with this step's noise ``draws``:
        compiled where the kernels know the rule (fixed theta, no strip front field), else in NumPy."""
        cfg = self.config
        envs = self.all_envs[idx]
        if self._fused:
            raw = draws.raw if draws is not None else self._no_draws[: len(envs)]
            return kernels.observe(self.tables, envs, self.heading, self.cell, self.observing, raw)
        heading = self.heading[idx]
        if cfg.continuous:  # env by env, with the single env's steered_readings
            ks = np.zeros((len(envs), 3), dtype=np.int64)
            body, x, y, angle = self.body, self.x.tolist(), self.y.tolist(), self.angle.tolist()
            d = [steered_readings(cfg, self._steered_layout(i), body, x[i], y[i], angle[i]) for i in envs]
            d = np.array(d).reshape(len(envs), 3)
        else:
            ks = self._sensor_steps(idx)
            d = sensors.distance(ks, self.dir_scale[heading], self.body.sensor_offset)
        if cfg.sensor_noise:
            d += cfg.sensor_noise * draws.sensor  # the single env's d + std * z, element for element
        rd = (d < cfg.close_range).astype(np.int64) + (d < cfg.far_range)
        fs = self._front_swept(idx)
        alpha = (fs >= self._theta(envs)).astype(np.int64)  # eq. (2)
        misread = np.zeros(len(envs), dtype=bool)
        if cfg.swept_flip_prob:
            misread = draws.flip < cfg.swept_flip_prob
            alpha ^= misread
        code = sensors.state_code(rd[:, 0], rd[:, 1], rd[:, 2], alpha)
        return kernels.Readings(ks, d, fs, alpha, misread, code)

    def _observe(
        self,
        gain: np.ndarray,
        gain_max: np.ndarray,
        collided: np.ndarray | None,
        idx: Any = ALL,
        draws: noise.Deviates | None = None,
    ) -> tuple[Any, dict[str, Any]]:
        """The observations and infos of the envs ``idx`` (all by default), with this step's noise ``draws``
        (computed here when not given)."""
        if draws is None and self.config.noisy:
            draws = self._draws(idx)
        return self._finish(self._readings(idx, draws), gain, gain_max, collided, idx)

    def _finish(
        self,
        r: kernels.Readings,
        gain: np.ndarray,
        gain_max: np.ndarray,
        collided: np.ndarray | None,
        idx: Any,
        coverage: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> tuple[Any, dict[str, Any]]:
        """The observations and infos of the envs ``idx`` from their readings ``r`` (and their coverage and its
        gain, computed here if None)."""
        cfg = self.config
        heading = self.heading[idx]
        n = len(r.code)
        if coverage is None:
            coverage = (self.swept[idx] / self.area[idx], gain / self.area[idx])
        values = (
            *(coverage[0], coverage[1], gain, gain_max, r.front_swept, self.pos[idx].copy(), heading.copy()),
            *(r.distances, np.zeros(n, dtype=bool) if collided is None else collided, self.lower[idx].copy()),
            *(self.layout_seed[idx].copy(), self.family[idx]),
        )
        # Gymnasium's vector infos: every key with its "_key" mask of the envs that have it (all of them here).
        info: dict[str, Any] = dict.fromkeys(_INFO_PAIRS, self._all[:n])  # the masks, in their keys' places
        info.update(zip(_INFO_KEYS, values, strict=True))
        if cfg.continuous:
            info["angle"], info["_angle"] = self.angle[idx].copy(), self._all[:n]
        if cfg.obs_mode == "discrete":
            return r.code, info
        angle = self.angle[idx] if cfg.continuous else None
        feats = observations.features(r.distances, r.front_swept, r.misread, heading, r.alpha, cfg.far_range, angle)
        if cfg.obs_mode == "features":
            return feats, info
        return {"maps": self._maps(r, idx), "features": feats}, info

    def _maps(self, r: kernels.Readings, idx: Any) -> np.ndarray:
        """The egocentric maps of the envs ``idx`` after sensing their readings ``r``."""
        cfg = self.config
        envs = self.all_envs[idx]
        heading, cells, ks, d = self.heading[idx], self.cell[idx], r.steps, r.distances
        rows = None if isinstance(idx, slice) else envs
        if self._fast:  # every sensor model, with or without noise, in the kernels
            steps = ks
            if cfg.sensor_noise:  # the maps are built from what the sensors reported (sensors.steps_of)
                scale = self.dir_scale[heading]
                steps = np.maximum(1, np.round((d + self.body.sensor_offset) / scale + 0.5)).astype(np.int64)
            band = cfg.sensor_model == "band"
            kernels.ego_sense(
                *(self.tables, envs, cells, heading, steps, self.body, band, self.blocked_bits),
                self.ego_batch.sensed,
            )
            maps = kernels.ego_crops(self.tables, envs, cells, heading)
        else:
            if cfg.continuous:  # env by env (EgoMaps.sense_steered)
                for j, i in enumerate(envs):
                    self.egos[i].sense_steered(float(self.x[i]), float(self.y[i]), float(self.angle[i]), d[j])
            elif cfg.sensor_noise or cfg.sensor_model != "band":  # env by env (EgoMaps.sense_reading)
                for j, i in enumerate(envs):
                    steps = tuple(int(k) for k in ks[j])  # the noise-free steps read above
                    self.egos[i].sense_reading(int(cells[j]), int(heading[j]), steps, d[j])
            else:
                slots = self.env_slot[idx]
                self.ego_batch.sense(cells, heading, ks, self.body, self.blocked_bits, slots, rows)
            self.ego_batch.refresh_frontier(self.state, self.egos)
            maps = self.ego_batch.crops(self.state[idx], cells, heading, rows)
        for j in np.flatnonzero(r.misread):  # the swept channel inverted in front: env by env
            i = envs[j]
            maps[j] = self.egos[i].crops(self.state[i], int(cells[j]), int(heading[j]), True)
        return maps


def _numpy_only(cfg: Any) -> str:
    """What of ``cfg`` only the NumPy path runs ('' if nothing): the kernels neither read the total variation of
    swept cells' neighbours nor walk steered segments."""
    if cfg.reward_mode == "coverage_tv":
        return "reward_mode='coverage_tv'"
    return "action_mode='continuous'" if cfg.continuous else ""


def _front_share(sweepable: np.ndarray, unswept: np.ndarray, blocked: np.ndarray) -> np.ndarray:
    """S'_t from the front field's counts: its swept share, 1 where the move is blocked or nothing is sweepable."""
    empty = blocked | (sweepable == 0)
    fs = (sweepable - unswept) / np.where(empty, 1, sweepable)
    fs[empty] = 1.0
    return fs
