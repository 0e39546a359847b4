"""Validated configuration of ``SweepField-v0``: every keyword of ``gym.make``."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, fields
from numbers import Integral, Real
from typing import Any

import numpy as np

from sweep_env.maps import parse_layout

DEFAULT_FIELD_SIZE = 400


def _is_int(v: Any) -> bool:
    return isinstance(v, Integral) and not isinstance(v, bool)


def _is_real(v: Any) -> bool:
    return isinstance(v, Real) and not isinstance(v, bool) and math.isfinite(float(v))


def check_int(name: str, v: Any, lo: int, hi: int | None = None) -> int:
    """Return ``v`` as int or raise ValueError naming ``name`` and the range [lo, hi]."""
    rng = f"[{lo}, {hi}]" if hi is not None else f">= {lo}"
    if not _is_int(v) or v < lo or (hi is not None and v > hi):
        raise ValueError(f"{name} must be an integer {rng}, got {v!r}")
    return int(v)


def check_real(name: str, v: Any, lo: float, hi: float | None = None, *, lo_open: bool = False) -> float:
    """Return ``v`` as float or raise ValueError naming ``name`` and the range."""
    left = "(" if lo_open else "["
    rng = f"in {left}{lo}, {hi}]" if hi is not None else (f"> {lo}" if lo_open else f">= {lo}")
    ok = _is_real(v) and (v > lo if lo_open else v >= lo) and (hi is None or v <= hi)
    if not ok:
        raise ValueError(f"{name} must be a finite number {rng}, got {v!r}")
    return float(v)


def check_choice(name: str, v: Any, choices: tuple[str, ...]) -> str:
    """Return ``v`` or raise ValueError naming ``name`` and the allowed values."""
    if not (isinstance(v, str) and v in choices):
        raise ValueError(f"{name} must be one of {', '.join(map(repr, choices))}, got {v!r}")
    return v


def split_of(seed: int) -> str | None:
    """The split a layout seed lies in: 'train' ([0, 2**31)), 'test' (TEST_LAYOUT_SEEDS: 2**31 .. 2**31 + 99), or
    None (neither)."""
    if 0 <= seed < TRAIN_SEEDS:
        return "train"
    return "test" if TRAIN_SEEDS <= seed < TRAIN_SEEDS + TEST_SEEDS else None


def check_split(name: str, seed: int, split: str | None) -> None:
    """A ValueError naming ``name`` if ``split`` is given and layout seed ``seed`` does not lie in it."""
    if split is not None and split_of(seed) != split:
        where = split_of(seed)
        raise ValueError(
            f"{name}={seed} lies {'in the ' + where + ' split' if where else 'in neither split'}, but "
            f"layout_split={split!r}: the train split is the seeds [0, 2**31), the test split TEST_LAYOUT_SEEDS "
            f"(2**31 .. 2**31 + {TEST_SEEDS - 1}); leave layout_split out to pin any seed"
        )


FRONT_FIELDS = ("crescent", "footprint", "strip")
LAYOUT_SPLITS = ("train", "test")
THETA_MODES = ("fixed", "local", "schedule")
LAYOUT_FAMILIES = ("rects", "rooms", "corridors", "clutter", "floorplans")
TRAIN_SEEDS = 2**31
"""The train split is the layout seeds [0, TRAIN_SEEDS); the test split lies above it."""
TEST_SEEDS = 100
"""The test split: the TEST_SEEDS layout seeds TRAIN_SEEDS, TRAIN_SEEDS + 1, ... (sweep_env.TEST_LAYOUT_SEEDS)."""
MAX_LAYOUT_SEED = 2**63 - 1
OBS_MODES = ("discrete", "features", "egocentric")
REWARD_MODES = ("paper", "coverage", "coverage_tv")  # sweep_env.rewards
EGO_CHANNEL_SETS = (("swept", "obstacle", "unknown"), ("swept", "obstacle", "unknown", "frontier"))
SENSOR_MODELS = ("band", "ray")
ACTION_MODES = ("discrete", "continuous")  # sweep_env.steering


@dataclass(frozen=True)
class SweepConfig:
    """Parameters of the sweeping task (paper section IV; docs/paper-notes.md for the open ones).

    Lengths are in pixels (raster cells). Every field is validated at
    construction and a bad value raises ``ValueError`` naming the parameter
    and its allowed range.
    """

    field_size: int | None = None
    """Side of the square free field inside the walls; 400 unless ``layout`` fixes it."""
    layout_family: str = "rects"
    """What random layouts look like: 'rects' (the paper's rectangles), 'rooms', 'corridors', 'clutter' or
    'floorplans' (:mod:`sweep_env.families`); ``n_obstacles`` and ``obstacle_size`` shape 'rects' only."""
    n_obstacles: int = 11
    """Random rectangles of a 'rects' layout (they may overlap)."""
    obstacle_size: tuple[int, int] = (20, 80)
    """Inclusive range of each obstacle side, drawn uniformly as integers."""
    robot_radius: int = 10
    """The disk robot's radius in px."""
    step_length: int = 10
    """Forward move in px: ``step_length`` cells on an axis, ``round(step_length / sqrt 2)`` per axis on a
    diagonal (the robot's centre stays on a cell centre). An integer in [1, 2 * robot_radius]."""
    start_heading: int = 0
    """0 = east (+x), counter-clockwise in 45 degree steps (2 = north, up on screen)."""
    close_range: float = 20.0
    """A reading below this many px is 'close'."""
    far_range: float = 60.0
    """A reading below this many px (and not close) is 'far'; beyond it, 'none'."""
    theta: float = 1.0
    """Eq. (2): alpha = 1 when the swept fraction S'_t of the front field is >= theta (with ``theta_mode``
    "local", the value in a neighbourhood swept whole)."""
    theta_mode: str = "fixed"
    """The paper's future work 1, a theta that adapts (docs/paper-notes.md): 'fixed' (eq. 2 as written),
    'local' (theta_t = theta_low + (theta - theta_low) L_t, L_t the swept share of the working cells within
    ``theta_radius`` of the robot, a square window) or 'schedule' (theta_t from ``theta_schedule`` at S_t)."""
    theta_low: float = 0.5
    """'local': theta_t in a neighbourhood with nothing swept yet."""
    theta_radius: float | None = None
    """'local': half the side of the window, px (>= 1, rounded to whole cells); None: ``far_range``."""
    theta_schedule: tuple[tuple[float, float], ...] = ((0.0, 1.0), (0.5, 0.75))
    """'schedule': (S_t from, theta) pairs, the first from 0, S_t rising: theta_t is the last pair's whose S_t
    has been reached."""
    front_field: str = "crescent"
    """The front field of S'_t: 'crescent' (what a forward move would add to the current footprint),
    'footprint' (the whole footprint after the move) or 'strip' (the band ahead, far_range deep)."""
    obs_mode: str = "discrete"
    """'discrete' (the paper's Discrete(54)), 'features' (Box(7)) or 'egocentric' (maps and features):
    :mod:`sweep_env.observations`."""
    ego_channels: tuple[str, ...] = ("swept", "obstacle", "unknown")
    """The egocentric maps' channels at each scale: ``("swept", "obstacle", "unknown")``, or with ``"frontier"``
    after them (the free, known, unswept cells beside swept ones; docs/observations.md). Egocentric mode only."""
    sensor_model: str = "band"
    """'band': distance the robot's body can travel before touching an obstacle; 'ray': distance from
    the robot's edge to the first obstacle on its centre line."""
    action_mode: str = "discrete"
    """'discrete' (the paper's Discrete(3): forward, rotate 45 degrees left or right) or 'continuous'
    (``Box(-1, 1, (2,))``: turn by ``action[1] * max_turn`` degrees, then move ``(action[0] + 1) / 2`` of
    ``step_length`` along the new heading; :mod:`sweep_env.steering`). Continuous steering needs ``obs_mode``
    'features' or 'egocentric' (the 54-state code reads along the 8 lattice headings)."""
    max_turn: float = 45.0
    """'continuous': the largest turn of one step, degrees in (0, 180]."""
    coverage_goal: float = 0.8
    """The episode terminates when the swept share S_t of the working field reaches this (the paper: 80 %)."""
    layout_seed: int | None = None
    """Pin the env to this one layout (the paper's protocol: learn in one field). None: a layout per reset, drawn
    with the env's generator from ``layout_seeds`` or else from the ``layout_split``."""
    layout_split: str | None = None
    """The split an env keeps to: 'train' (seeds [0, 2**31)) or 'test' (``TEST_LAYOUT_SEEDS``). An unpinned env
    draws its layouts from it; with a split given, every layout seed the env is asked for (``layout_seed``,
    ``layout_seeds``, ``reset(options=...)``) must lie in it. None: an unpinned env draws from the train split,
    and a pinned or asked-for seed may be any."""
    layout_seeds: tuple[int, ...] | None = None
    """A set of layout seeds to draw from at each reset (uniformly, with the env's generator)."""
    num_layouts: int | None = None
    """Procgen-style: the ``num_layouts`` seeds ``start_layout``, ``start_layout + 1``, ... of the train split."""
    start_layout: int = 0
    """The first seed of the ``num_layouts`` range."""
    layout: Any = field(default=None, compare=False)
    """Custom map: ASCII string ('#' obstacle, '.' free) or 2-D bool array, one entry per cell."""
    layout_cell_size: int = 10
    """Pixels per character/element of a custom ``layout``."""
    sensor_noise: float = 0.0
    """Std (px) of Gaussian noise added to each sensor distance."""
    motion_noise: float | tuple[float, float] = 0.0
    """(step-length std in px, heading-drift std in degrees); a number s means (s, s)."""
    swept_flip_prob: float = 0.0
    """Probability that the observed alpha is the opposite of the true one."""
    reward_mode: str = "paper"
    """The step reward (:mod:`sweep_env.rewards`): ``"paper"`` (eq. 3), ``"coverage"`` (newly swept area over the
    working area) or ``"coverage_tv"`` (that, less ``tv_weight`` times the change of the swept map's total
    variation over the working area)."""
    tv_weight: float = 1.0
    """Weight of the total-variation term of ``reward_mode="coverage_tv"`` (swept cells per cell edge of
    boundary); only that mode takes another value."""
    collision_penalty: float = 0.0
    """Subtracted from the reward of a step whose forward move was blocked, in any ``reward_mode``."""
    max_layout_attempts: int = 20
    """Random layouts drawn before giving up with a LayoutError."""
    min_working_fraction: float = 0.25
    """Random layouts whose working field is below this fraction of the field are redrawn."""
    render_scale: int = 1
    """Screen pixels per field pixel of the rendered frames."""
    render_fps: int = 30
    """Frames per second of ``render_mode='human'`` and of recorded videos."""
    render_overlay: bool = False
    """Draw coverage, step, S'_t / alpha and the episode return in a corner of every rendered frame."""
    layout_pool: Sequence[int] | None = field(default=None, init=False, repr=False, compare=False)
    """The seeds a reset draws from when not pinned: ``layout_seeds``, the ``num_layouts`` range, or None (the
    whole ``layout_split``)."""
    obstacle_grid: np.ndarray | None = field(default=None, init=False, repr=False, compare=False)
    """Parsed ``layout`` as a bool array in pixels (True = obstacle), or None."""

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        if self.layout is not None:
            cell = check_int("layout_cell_size", self.layout_cell_size, 1, 100)
            grid = parse_layout(self.layout, cell)
            h, w = grid.shape
            if self.field_size is not None and self.field_size != w:
                raise ValueError(
                    f"field_size={self.field_size!r} contradicts layout, which is {w} px wide "
                    f"({w // cell} cells of layout_cell_size={cell}); leave field_size unset"
                )
            if self.layout_family != "rects":
                raise ValueError("layout_family cannot be combined with layout (a custom map is its own family)")
            for name in ("layout_seed", "layout_seeds", "num_layouts"):
                if getattr(self, name) is not None:
                    raise ValueError(f"{name} cannot be combined with layout (a custom map is fixed)")
            if self.n_obstacles != 11 or tuple(self.obstacle_size) != (20, 80):
                raise ValueError("n_obstacles and obstacle_size cannot be combined with layout")
            set_(self, "obstacle_grid", grid)
            set_(self, "field_size", w)
        else:
            fs = DEFAULT_FIELD_SIZE if self.field_size is None else self.field_size
            set_(self, "field_size", check_int("field_size", fs, 50, 4000))
            check_int("layout_cell_size", self.layout_cell_size, 1, 100)
        fs = self.field_size
        set_(self, "n_obstacles", check_int("n_obstacles", self.n_obstacles, 0, 10_000))
        try:
            lo, hi = self.obstacle_size
        except (TypeError, ValueError):
            raise ValueError(
                f"obstacle_size must be a pair (min, max) of integers, got {self.obstacle_size!r}"
            ) from None
        if self.obstacle_grid is None and self.layout_family == "rects":  # random rectangles must fit in the field
            lo = check_int("obstacle_size[0]", lo, 1, fs)
            hi = check_int("obstacle_size[1]", hi, lo, fs)
        set_(self, "obstacle_size", (lo, hi))
        r = check_int("robot_radius", self.robot_radius, 1, fs // 4)
        # A step longer than the robot's diameter could jump over a thin obstacle.
        step = self.step_length
        if _is_real(step) and float(step).is_integer():
            step = int(step)  # 10.0 is 10; 10.5 is refused below, not rounded
        set_(self, "step_length", check_int("step_length", step, 1, 2 * r))
        set_(self, "start_heading", check_int("start_heading", self.start_heading, 0, 7))
        cr = check_real("close_range", self.close_range, 0.0, lo_open=True)
        check_real("far_range", self.far_range, cr, lo_open=True)
        set_(self, "close_range", cr)
        set_(self, "far_range", float(self.far_range))
        set_(self, "theta", check_real("theta", self.theta, 0.0, 1.0))
        check_choice("theta_mode", self.theta_mode, THETA_MODES)
        set_(self, "theta_low", check_real("theta_low", self.theta_low, 0.0, 1.0))
        if self.theta_radius is not None:
            set_(self, "theta_radius", check_real("theta_radius", self.theta_radius, 1.0))
        try:
            pairs = tuple((float(s), float(t)) for s, t in self.theta_schedule)
        except (TypeError, ValueError):
            raise ValueError(f"theta_schedule must be (coverage, theta) pairs, got {self.theta_schedule!r}") from None
        starts = [s for s, _ in pairs]
        if not pairs or starts[0] != 0.0 or starts != sorted(set(starts)) or not all(0 <= s < 1 for s in starts):
            raise ValueError(f"theta_schedule's coverages must start at 0 and rise within [0, 1), got {starts}")
        for k, (_, t) in enumerate(pairs):
            check_real(f"theta_schedule[{k}] theta", t, 0.0, 1.0)
        set_(self, "theta_schedule", pairs)
        check_choice("front_field", self.front_field, FRONT_FIELDS)
        check_choice("sensor_model", self.sensor_model, SENSOR_MODELS)
        check_choice("obs_mode", self.obs_mode, OBS_MODES)
        chans = self.ego_channels
        chans = tuple(chans) if isinstance(chans, list | tuple) else chans
        if chans not in EGO_CHANNEL_SETS:
            allowed = " or ".join(map(repr, EGO_CHANNEL_SETS))
            raise ValueError(f"ego_channels must be {allowed}, got {self.ego_channels!r}")
        if chans != EGO_CHANNEL_SETS[0] and self.obs_mode != "egocentric":
            raise ValueError(f"ego_channels={chans!r} are channels of obs_mode='egocentric', not {self.obs_mode!r}")
        set_(self, "ego_channels", chans)
        check_choice("action_mode", self.action_mode, ACTION_MODES)
        set_(self, "max_turn", check_real("max_turn", self.max_turn, 0.0, 180.0, lo_open=True))
        if self.action_mode == "continuous" and self.obs_mode == "discrete":
            raise ValueError(
                "action_mode='continuous' needs obs_mode='features' or 'egocentric': the discrete 54-state code "
                "reads its sensors along the 8 lattice headings"
            )
        if self.max_turn != 45.0 and self.action_mode != "continuous":
            raise ValueError(f"max_turn={self.max_turn!r} is the turn of action_mode='continuous', not 'discrete'")
        set_(self, "coverage_goal", check_real("coverage_goal", self.coverage_goal, 0.0, 1.0, lo_open=True))
        if self.layout_seed is not None:
            set_(self, "layout_seed", check_int("layout_seed", self.layout_seed, 0, MAX_LAYOUT_SEED))
        if self.layout_split is not None:
            check_choice("layout_split", self.layout_split, LAYOUT_SPLITS)
        check_choice("layout_family", self.layout_family, LAYOUT_FAMILIES)
        if self.layout_seed is not None:
            check_split("layout_seed", self.layout_seed, self.layout_split)
        set_(self, "start_layout", check_int("start_layout", self.start_layout, 0, TRAIN_SEEDS - 1))
        seeds = self.layout_seeds
        if self.num_layouts is not None:
            if self.layout_split == "test":
                raise ValueError(
                    "num_layouts takes the first seeds of the train split: it cannot be combined with "
                    "layout_split='test' (give layout_seeds from TEST_LAYOUT_SEEDS for a part of the test split)"
                )
            n = check_int("num_layouts", self.num_layouts, 1, TRAIN_SEEDS - self.start_layout)
            if seeds is not None:
                raise ValueError("give layout_seeds or num_layouts (with start_layout), not both")
            set_(self, "num_layouts", n)
            set_(self, "layout_pool", range(self.start_layout, self.start_layout + n))
        elif self.start_layout:
            raise ValueError(
                "start_layout needs num_layouts (the seeds start_layout .. start_layout + num_layouts - 1)"
            )
        if seeds is not None:
            if isinstance(seeds, str | bytes) or not hasattr(seeds, "__len__") or not len(seeds):
                raise ValueError(f"layout_seeds must be a non-empty sequence of integers, got {seeds!r}")
            seeds = tuple(check_int(f"layout_seeds[{k}]", s, 0, MAX_LAYOUT_SEED) for k, s in enumerate(seeds))
            for k, s in enumerate(seeds):
                check_split(f"layout_seeds[{k}]", s, self.layout_split)
            set_(self, "layout_seeds", seeds)
            set_(self, "layout_pool", seeds)
        if self.layout_pool is not None and self.layout_seed is not None:
            raise ValueError("layout_seed pins one layout: it cannot be combined with layout_seeds or num_layouts")
        set_(self, "sensor_noise", check_real("sensor_noise", self.sensor_noise, 0.0))
        mn = self.motion_noise
        if _is_real(mn):
            mn = (mn, mn)
        try:
            a, b = mn
        except (TypeError, ValueError):
            raise ValueError(
                f"motion_noise must be a number >= 0 or a pair (length_std_px, heading_std_deg), got {mn!r}"
            ) from None
        set_(
            self,
            "motion_noise",
            (check_real("motion_noise[0]", a, 0.0), check_real("motion_noise[1]", b, 0.0, 180.0)),
        )
        set_(self, "swept_flip_prob", check_real("swept_flip_prob", self.swept_flip_prob, 0.0, 1.0))
        check_choice("reward_mode", self.reward_mode, REWARD_MODES)
        set_(self, "tv_weight", check_real("tv_weight", self.tv_weight, 0.0, 1e6))
        if self.tv_weight != 1.0 and self.reward_mode != "coverage_tv":
            raise ValueError(
                f"tv_weight={self.tv_weight!r} weighs the total-variation term of reward_mode='coverage_tv', "
                f"but reward_mode is {self.reward_mode!r}"
            )
        set_(self, "collision_penalty", check_real("collision_penalty", self.collision_penalty, 0.0, 1e6))
        if not isinstance(self.render_overlay, bool | np.bool_):
            raise ValueError(f"render_overlay must be True or False, got {self.render_overlay!r}")
        set_(self, "render_overlay", bool(self.render_overlay))
        set_(self, "max_layout_attempts", check_int("max_layout_attempts", self.max_layout_attempts, 1, 10_000))
        set_(self, "min_working_fraction", check_real("min_working_fraction", self.min_working_fraction, 0.0, 1.0))
        set_(self, "render_scale", check_int("render_scale", self.render_scale, 1, 16))
        set_(self, "render_fps", check_int("render_fps", self.render_fps, 1, 1000))

    def keywords(self) -> dict[str, Any]:
        """The keywords that make this configuration: ``SweepConfig(**cfg.keywords()) == cfg``."""
        return {f.name: getattr(self, f.name) for f in fields(self) if f.init}

    def __reduce__(self) -> tuple:
        """Pickled as its keywords: a custom map is parsed again, not stored in pixels."""
        return _config, (self.keywords(),)

    @property
    def noisy_motion(self) -> bool:
        """Whether forward moves have ``motion_noise``."""
        return self.motion_noise != (0.0, 0.0)

    @property
    def continuous(self) -> bool:
        """Whether the robot steers continuously (``action_mode="continuous"``)."""
        return self.action_mode == "continuous"

    @property
    def noisy(self) -> bool:
        """Whether any noise is on (motion, sensor or swept flag): an episode then draws a noise seed at reset."""
        return self.noisy_motion or bool(self.sensor_noise) or bool(self.swept_flip_prob)


MAKE_KEYWORDS = frozenset({"max_episode_steps"})
"""Keywords of ``gym.make`` itself, not of the env: a keyword list passed to both holds them."""


def config_keywords(kwargs: dict[str, Any]) -> dict[str, Any]:
    """``kwargs`` without :data:`MAKE_KEYWORDS`, gym.make's own keywords."""
    return {k: v for k, v in kwargs.items() if k not in MAKE_KEYWORDS}


ENV_KEYWORDS: tuple[str, ...] = (*(f.name for f in fields(SweepConfig) if f.init), *sorted(MAKE_KEYWORDS))
"""Every keyword ``gym.make("SweepField-v0", ...)`` takes: the SweepConfig fields and the time limit."""


def _config(kwargs: dict[str, Any]) -> SweepConfig:
    return SweepConfig(**kwargs)


RANDOM_LAYOUT_KEYWORDS = ("field_size", "n_obstacles", "obstacle_size", "layout_family")
"""The keywords of random layouts, which a custom ``layout`` replaces."""


def config_from(kwargs: dict[str, Any]) -> SweepConfig:
    """The SweepConfig of an env's keywords. ``preset``, set by a preset id (:data:`sweep_env.PRESETS`), holds the
    keywords the preset gave: a custom ``layout`` replaces its random-layout ones (those still at the preset's
    values), so every keyword applies on top of a preset."""
    kwargs = dict(kwargs)
    preset = kwargs.pop("preset", None) or {}
    if kwargs.get("layout") is not None:
        for k in RANDOM_LAYOUT_KEYWORDS:
            if k in preset and k in kwargs and kwargs[k] == preset[k]:
                del kwargs[k]
    return SweepConfig(**kwargs)
