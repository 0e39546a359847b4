"""The benchmark as a protocol anyone can run: frozen, versioned suites; one :func:`evaluate` for any agent; a
result file with a documented schema (docs/benchmark.md).

```python
from sweep_env.benchmark import evaluate
result = evaluate(policy, suite="heldout-v1", num_envs=16, seed=0)
result.save("results/mine.json")
```

A suite is a tuple of tracks: each names the layouts its episodes run on (a family, a split and layout seeds, one
or more episodes per layout, a step cut) and what an agent trains on before them (a family's train split, all of
it or its first ``train_layouts`` seeds, or given layout seeds). A suite's definition never changes once
released; a change makes a new version (``-v2``).

``policy`` may be a callable ``obs -> action``; an object with ``act(obs)`` (and, if it has them,
``begin_episode``, ``observe``, ``seed_actions``: the runner's Policy protocol, each called at its time); an object
with ``act_batch(obs_batch)``, run batched on the native vector env when ``num_envs > 1``; ``"module:attr"``
(the attribute, called with no arguments if it takes none); or a name an installed resolver knows: the package's
registry agents and saved Stable-Baselines3 models (``baselines.experiments.agents``, through the entry point
group ``sweepfield.agents``). A registry agent is trained first on each track's train split for ``budget`` env
steps (the suite's budget unless given); a ready policy's ``budget`` is only recorded.

Each episode's action seed is a function of (seed, split, family, layout seed, episode): the agent's
``seed_actions`` gets it before the episode, so a result does not depend on the order of the cases (batched
policies are seeded once per batch: see :func:`evaluate`).
"""

from __future__ import annotations

import importlib
import importlib.metadata
import inspect
import os
import platform
import sys
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from sweep_env import stats
from sweep_env.config import LAYOUT_FAMILIES, check_int
from sweep_env.files import read_json, write_json
from sweep_env.layout import TEST_LAYOUT_SEEDS
from sweep_env.runner import EpisodeResult, EpisodeTracker, run_episode

FORMAT = "sweepfield-result"
SCHEMA = 1
"""The result file's schema version (docs/benchmark.md); a reader refuses other versions."""
RESULT_VERSION = 4
"""The version of what the env's dynamics produce (noise, the move rule): runs of another version are not
comparable. ``baselines.experiments.jobs`` keys its runs by it."""
BUDGETS = (1, 2, 4)
"""Step budgets, as multiples of an episode's zero-overlap lower bound, at which a result records the coverage."""
ENTRY_POINTS = "sweepfield.agents"


@dataclass(frozen=True)
class Track:
    """One set of evaluation layouts and what an agent trains on before it."""

    name: str
    """Unique in its suite: the family, and for levels-v1 the training-set size and the split."""
    family: str
    seeds: tuple[int, ...]
    """The evaluation layouts' seeds."""
    split: str
    """Which split ``seeds`` lie in ('train' or 'test')."""
    train_family: str
    train_layouts: int | None = None
    """The first ``train_layouts`` seeds of ``train_family``'s train split; None: all of it."""
    train_seeds: tuple[int, ...] | None = None
    """Given training layouts instead (paper-v1: the field itself)."""
    episodes: int = 1
    """Episodes per evaluation layout."""
    max_steps: int = 20_000
    """An evaluation episode is cut here (it counts as not completed, with these steps)."""

    def __post_init__(self) -> None:
        for f in (self.family, self.train_family):
            if f not in LAYOUT_FAMILIES:
                raise ValueError(f"family {f!r} is not a layout family; choose from {', '.join(LAYOUT_FAMILIES)}")
        check_int("episodes", self.episodes, 1, 1000)
        check_int("max_steps", self.max_steps, 1)

    @property
    def train_key(self) -> tuple:
        """Tracks with the same key share one training run."""
        return self.train_family, self.train_layouts, self.train_seeds

    def train_kwargs(self) -> dict[str, Any]:
        """SweepField-v0 keywords of the env the agent trains on: its train split, nothing of the test split."""
        kw: dict[str, Any] = {"layout_family": self.train_family}
        if self.train_seeds is not None:
            return {**kw, "layout_seeds": self.train_seeds, "layout_split": "train"}
        if self.train_layouts is not None:
            return {**kw, "num_layouts": self.train_layouts, "layout_split": "train"}
        return {**kw, "layout_split": "train"}


LAYOUT_REVISIONS_V1 = (("rects", 1), ("rooms", 3), ("corridors", 2), ("clutter", 3), ("floorplans", 3))
"""The family revisions of every -v1 suite."""


@dataclass(frozen=True)
class Suite:
    """A frozen benchmark definition: its tracks, the env keywords of every episode and the default budget."""

    name: str
    version: int
    description: str
    tracks: tuple[Track, ...]
    budget: int
    """Env steps a registry agent trains for on each training set (docs/benchmark.md)."""
    env: tuple[tuple[str, Any], ...] = ()
    """SweepField-v0 keywords of every episode, training and evaluation."""
    layout_revisions: tuple[tuple[str, int], ...] = LAYOUT_REVISIONS_V1
    """The layout generators' revisions (``sweep_env.families.REVISIONS``) the suite was released with: a later
    revision draws other layouts, so it needs a new suite version."""

    def check_layouts(self) -> None:
        """A ValueError if this version of the package draws other layouts than the suite was released with."""
        from sweep_env.families import REVISIONS

        for family, rev in self.layout_revisions:
            if REVISIONS[family] != rev:
                raise ValueError(
                    f"suite {self.id} was released with {family} layouts of revision {rev}; this version draws "
                    f"revision {REVISIONS[family]}: its results would not be comparable (a new suite version is due)"
                )

    @property
    def id(self) -> str:
        return f"{self.name}-v{self.version}"

    def select(
        self,
        families: Sequence[str] | None = None,
        limit: int | None = None,
        tracks: Sequence[str] | None = None,
    ) -> list[Track]:
        """The tracks of ``families`` (all by default), or those named in ``tracks``, each cut to its first
        ``limit`` layouts (quick checks)."""
        for what, given, known in (
            ("families", families, list(dict.fromkeys(t.family for t in self.tracks))),
            ("tracks", tracks, [t.name for t in self.tracks]),
        ):
            if isinstance(given, str):
                raise ValueError(f"{what} must be a list of names, got the string {given!r}")
            bad = [g for g in given or () if g not in known]
            if bad:
                raise ValueError(f"{what}: {bad[0]!r} is not in suite {self.id}; it has {', '.join(known)}")
        out = [
            t
            for t in self.tracks
            if (families is None or t.family in families) and (tracks is None or t.name in tracks)
        ]
        if not out:
            raise ValueError(f"families {list(families or [])} and tracks {list(tracks or [])} select no track")
        tracks = out
        if limit is not None:
            check_int("limit", limit, 1)
            tracks = [_replace(t, seeds=t.seeds[:limit]) for t in tracks]
        return tracks


TRAIN_ENV = (("max_episode_steps", 30_000),)
"""Every suite's env keywords: a training episode is cut at 30 000 steps (an evaluation episode at its track's
``max_steps``)."""


def _replace(track: Track, **changes: Any) -> Track:
    return Track(**{**asdict(track), **changes})


def _heldout() -> Suite:
    tracks = tuple(Track(f, f, TEST_LAYOUT_SEEDS, "test", "rects") for f in LAYOUT_FAMILIES)
    return Suite(
        "heldout",
        1,
        "train on the train split of rects; one episode on each of the 100 test layouts of every family",
        tracks,
        1_000_000,
        TRAIN_ENV,
    )


def _indist() -> Suite:
    tracks = tuple(Track(f, f, TEST_LAYOUT_SEEDS, "test", f) for f in LAYOUT_FAMILIES)
    return Suite(
        "indist",
        1,
        "train on each family's train split; one episode on each of its 100 test layouts",
        tracks,
        1_000_000,
        TRAIN_ENV,
    )


LEVELS = (1, 10, 100, 1000, None)
"""levels-v1's training-set sizes (None: the whole train split, 2**31 layouts)."""


def _levels() -> Suite:
    tracks = []
    for f in ("rects", "rooms"):
        for n in LEVELS:
            size = "all" if n is None else str(n)
            train = tuple(range(min(n or 20, 20)))  # the train-set layouts it is measured on: up to 20 of them
            tracks.append(Track(f"{f}/N={size}/test", f, TEST_LAYOUT_SEEDS[:20], "test", f, train_layouts=n))
            tracks.append(Track(f"{f}/N={size}/train", f, train, "train", f, train_layouts=n))
    return Suite(
        "levels",
        1,
        "Procgen's protocol for coverage: train on the first N layouts of a family's train split (N = 1, 10, 100, "
        "1000, all), then one episode on 20 test layouts and on up to 20 of the N training layouts",
        tuple(tracks),
        500_000,
        TRAIN_ENV,
    )


def _paper() -> Suite:
    tracks = tuple(
        Track(f"rects/{s}", "rects", (s,), "train", "rects", train_seeds=(s,), episodes=10, max_steps=30_000)
        for s in range(10)
    )
    return Suite(
        "paper",
        1,
        "the paper's protocol: learn in one field (layout seeds 0-9, each its own run), then 10 frozen episodes there",
        tracks,
        600_000,
        TRAIN_ENV,
    )


SUITES: dict[str, Suite] = {s.id: s for s in (_paper(), _heldout(), _indist(), _levels())}
"""Every suite by its name and version ("heldout-v1", ...): frozen definitions whose results never change."""


def get_suite(name: str | Suite) -> Suite:
    """The suite ``name`` (a clear error naming the known ones)."""
    if isinstance(name, Suite):
        return name
    try:
        return SUITES[name]
    except KeyError:
        raise ValueError(f"suite must be one of {', '.join(SUITES)}, got {name!r}") from None


def train_env(
    suite_name: str | Suite, family: str, num_envs: int = 16, obs_mode: str = "discrete", **kwargs: Any
) -> gym.vector.VectorEnv:
    """The native vector env a suite's ``family`` track trains on (its train split only), for your own trainer."""
    s = get_suite(suite_name)
    track = next((t for t in s.tracks if t.family == family), None)
    if track is None:
        raise ValueError(f"family {family!r} has no track in suite {s.id}")
    import sweep_env  # noqa: F401  (registers the ids)

    keywords = {**dict(s.env), **track.train_kwargs(), "obs_mode": obs_mode, **kwargs}
    return gym.make_vec("SweepField-v0", num_envs=num_envs, **keywords)


# ----------------------------------------------------------------------------------------------- the player
class Player:
    """Any policy behind the runner's Policy protocol, with what evaluate needs to know of it: how it acts, the env
    it acts in (its ``make_env`` / ``make_vec``, or SweepField-v0 with its ``obs_mode`` if it names one) and, for a
    learner a resolver built, how it learns."""

    def __init__(
        self, policy: Any, name: str, description: str = "", learns: bool = False, budget: int | None = None
    ) -> None:
        self.policy, self.name, self.description, self.learns = policy, name, description, learns
        self.budget = budget
        """What a ready policy's maker states it trained (0: it does not learn); None: not stated."""
        if not (hasattr(policy, "act") or hasattr(policy, "act_batch") or callable(policy)) and not learns:
            raise TypeError(
                f"policy must be a callable obs -> action or have act(obs) or act_batch(obs_batch), got {policy!r}"
            )
        self.begin_episode = getattr(policy, "begin_episode", lambda obs: None)
        self.observe = getattr(policy, "observe", lambda reward, obs, terminated, truncated: None)
        self.seed_actions = getattr(policy, "seed_actions", None)

    @property
    def batched(self) -> bool:
        """Whether it acts on a batch of observations (``act_batch``)."""
        return hasattr(self.policy, "act_batch")

    def act(self, obs: Any) -> int:
        p = self.policy
        if hasattr(p, "act"):
            return p.act(obs)
        if self.batched:
            return _one(p.act_batch(_batch(obs)))
        return p(obs)

    def _keywords(self, kwargs: dict[str, Any]) -> dict[str, Any]:
        """``kwargs`` with the ``obs_mode`` and ``action_mode`` the policy names, if it names them."""
        named = {k: getattr(self.policy, k, None) for k in ("obs_mode", "action_mode")}
        return {**kwargs, **{k: v for k, v in named.items() if v is not None}}

    def make_env(self, **kwargs: Any) -> gym.Env:
        """SweepField-v0 with ``kwargs`` as the policy sees it."""
        if hasattr(self.policy, "make_env"):
            return self.policy.make_env(**kwargs)
        return gym.make("SweepField-v0", **self._keywords(kwargs))

    def make_vec(self, num_envs: int, **kwargs: Any) -> gym.vector.VectorEnv:
        if hasattr(self.policy, "make_vec"):
            return self.policy.make_vec(num_envs, **kwargs)
        return gym.make_vec("SweepField-v0", num_envs=num_envs, **self._keywords(kwargs))

    def learn(self, env_kwargs: dict[str, Any], budget: int) -> int:
        """Train on ``env_kwargs`` for ``budget`` env steps; the steps trained."""
        self.policy.learn(env_kwargs, budget=budget)
        return int(self.policy.steps_trained)


def _batch(obs: Any) -> Any:
    return {k: np.asarray(v)[None] for k, v in obs.items()} if isinstance(obs, dict) else np.asarray(obs)[None]


def _one(actions: Any) -> Any:
    """The first action of a batch: an int, or under continuous steering a (forward, turn) row."""
    a = np.asarray(actions)
    return int(a.reshape(-1)[0]) if a.ndim <= 1 else a[0]


def resolve(policy: Any, seed: int = 0) -> tuple[Callable[[int], Player], str]:
    """A factory of fresh :class:`Player` s (one per training set) and the agent's name, for any ``policy``
    :func:`evaluate` takes."""
    if isinstance(policy, str | os.PathLike):
        spec = os.fspath(policy)
        if ":" in spec and not Path(spec).exists():
            module, _, attr = spec.partition(":")
            try:
                obj = getattr(importlib.import_module(module), attr)
            except (ImportError, AttributeError) as err:
                raise ValueError(f"policy {spec!r}: cannot import it ({err})") from None
            if callable(obj) and not hasattr(obj, "act") and _takes_no_arguments(obj):
                obj = obj()
            name = getattr(obj, "name", None) if isinstance(getattr(obj, "name", None), str) else spec
            return (lambda s: Player(obj, name, getattr(obj, "description", ""))), name
        for ep in importlib.metadata.entry_points(group=ENTRY_POINTS):
            factory = ep.load()(spec)
            if factory is not None:
                return factory, spec
        raise ValueError(
            f"policy {spec!r} is not 'module:attr', a registry agent or a saved model that an installed resolver "
            f"({ENTRY_POINTS}) knows"
        )
    player = Player(policy, getattr(policy, "name", type(policy).__name__), getattr(policy, "description", ""))
    return (lambda s: player), player.name


def _takes_no_arguments(fn: Callable) -> bool:
    try:
        params = inspect.signature(fn).parameters.values()
    except (TypeError, ValueError):
        return False
    return all(p.default is not p.empty or p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD) for p in params)


def action_seed(seed: int, split: str, family: str, layout_seed: int, episode: int) -> int:
    """The action seed of one evaluation episode: a function of the case alone, not of the order of the cases."""
    words = [seed, 0 if split == "train" else 1, LAYOUT_FAMILIES.index(family), layout_seed, episode]
    return int(np.random.SeedSequence(words).generate_state(1)[0])  # < 2**32: every library's seeding takes it


# ------------------------------------------------------------------------------------------------ the result
@dataclass
class Result:
    """What an evaluation found: one row per episode and the aggregates (docs/benchmark.md, the schema)."""

    suite: str
    agent: dict[str, Any]
    """``name``, ``description``."""
    budget: int | None
    """Env steps trained per training set (a ready policy: what its maker stated, or None)."""
    seed: int
    episodes: list[dict[str, Any]]
    summary: dict[str, Any] = field(default_factory=dict)
    limited: bool = False
    """Whether ``families``, ``tracks`` or ``limit`` cut the suite: such a result does not enter a leaderboard."""
    num_envs: int = 1
    """Episodes run at a time (a batched policy's action seeds depend on it: see :func:`evaluate`)."""
    package_version: str = ""
    result_version: int = RESULT_VERSION
    machine: dict[str, Any] = field(default_factory=dict)
    schema: int = SCHEMA

    def to_dict(self) -> dict[str, Any]:
        return {"format": FORMAT, **asdict(self)}

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write the JSON atomically (a reader sees the old file or the new one)."""
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        write_json(path, self.to_dict())


def load_result(path: str | os.PathLike[str]) -> Result:
    """A result file :meth:`Result.save` wrote; a ValueError naming the file if it is not one of this schema."""
    data = read_json(path, "result file", "it is not a sweepfield result: evaluate again")
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise ValueError(f"{os.fspath(path)} is not a sweepfield result file (no {FORMAT!r} format)")
    if data.get("schema") != SCHEMA:
        raise ValueError(f"{os.fspath(path)} has result schema {data.get('schema')!r}; this version reads {SCHEMA}")
    data = {k: v for k, v in data.items() if k != "format"}
    try:
        return Result(**data)
    except TypeError as err:
        raise ValueError(f"{os.fspath(path)} is not a result of schema {SCHEMA} ({err})") from None


def summarize(episodes: Sequence[dict[str, Any]], key: str) -> dict[str, dict[str, Any]]:
    """Per value of ``key`` (``track`` or ``family``) and over all (``"all"``): the IQM of T80 / lower bound with
    its 95 % CI (bootstrap over the episodes: the layouts), the median, the mean, the completion share and the
    count. A cut episode counts with its steps at the cut."""
    groups: dict[str, list[dict[str, Any]]] = {}
    for e in episodes:
        groups.setdefault(e[key], []).append(e)
    groups["all"] = list(episodes)
    out = {}
    for g, rows in groups.items():
        agg = stats.aggregate([r["t80_lb"] for r in rows])
        out[g] = {
            "iqm": agg.iqm,
            "ci": [agg.low, agg.high],
            "median": agg.median,
            "mean": agg.mean,
            "completed": float(np.mean([r["completed"] for r in rows])),
            "episodes": len(rows),
        }
    return out


def _row(track: Track, layout_seed: int, episode: int, res: EpisodeResult) -> dict[str, Any]:
    lb = int(res.lower_bound_steps)
    t80 = int(res.steps) if res.terminated else None
    return {
        "track": track.name,
        "family": track.family,
        "split": track.split,
        "layout_seed": int(layout_seed),
        "episode": episode,
        "t80": t80,
        "completed": bool(res.terminated),
        "steps": res.steps,
        "lower_bound": lb,
        "t80_lb": round(res.steps / lb, 6),
        **{f"coverage_{k}x": _round(res.coverage_at.get(k * lb)) for k in BUDGETS},
        "coverage": _round(res.coverage),
        "path_px": None if res.path_px is None else round(res.path_px, 2),
        "turns": res.rotations,
        "overlap": None if res.overlap is None else round(res.overlap, 5),
    }


def _round(x: float | None) -> float | None:
    return None if x is None else round(float(x), 6)


def machine() -> dict[str, Any]:
    """Where a result was made (speeds differ 2-3x between machines)."""
    return {
        "platform": platform.platform(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "gymnasium": gym.__version__,
        "cpus": os.cpu_count(),
    }


def _package_version() -> str:
    try:
        return importlib.metadata.version("sweepfield")
    except importlib.metadata.PackageNotFoundError:  # pragma: no cover - a source tree never installed
        return "0+unknown"


# ----------------------------------------------------------------------------------------------- evaluate
def evaluate(
    policy: Any,
    suite: str | Suite = "heldout-v1",
    *,
    families: Sequence[str] | None = None,
    limit: int | None = None,
    budget: int | None = None,
    num_envs: int = 1,
    seed: int = 0,
    progress: bool = True,
    tracks: Sequence[str] | None = None,
) -> Result:
    """Score ``policy`` (module docstring: what it may be) on a suite: train where it learns, then every
    evaluation episode of every track, each with its own action seed.

    ``families`` picks some of the suite's families, ``tracks`` some of its tracks by name, ``limit`` its first
    k layouts per track (a limited result says so, and the leaderboard refuses it). With ``num_envs > 1`` a
    policy with ``act_batch`` runs on the native vector env, ``num_envs`` episodes at a time; its
    ``seed_actions`` (if any) is then called once per batch with the first case's seed, so a stochastic batched
    policy's per-layout figures depend on ``num_envs`` (the result records it).
    """
    s = get_suite(suite)
    s.check_layouts()
    check_int("num_envs", num_envs, 1, 4096)
    check_int("seed", seed, 0, 2**63 - 1)
    if budget is not None:
        check_int("budget", budget, 1)
    chosen = s.select(families, limit, tracks)
    factory, name = resolve(policy, seed)
    rows: list[dict[str, Any]] = []
    description, learns, trained, stated = "", False, [], budget
    by_key: dict[tuple, list[Track]] = {}
    for t in chosen:
        by_key.setdefault(t.train_key, []).append(t)
    bar = _progress(progress, sum(len(t.seeds) * t.episodes for t in chosen))
    for group in by_key.values():
        player = factory(seed)
        name, description, learns = player.name, player.description, player.learns
        stated = budget if budget is not None else player.budget
        if learns:
            trained.append(player.learn({**dict(s.env), **group[0].train_kwargs()}, budget or s.budget))
        for track in group:
            if bar is not None:
                bar.set_description(f"{s.id} {track.name}")
            cases = [(ls, ep) for ls in track.seeds for ep in range(track.episodes)]
            if num_envs > 1 and player.batched:
                rows += _run_batched(player, s, track, cases, num_envs, seed, bar)
            else:
                rows += [_run_one(player, s, track, ls, ep, seed, bar) for ls, ep in cases]
    if bar is not None:
        bar.close()
    full = {t.name: len(t.seeds) for t in s.tracks}
    limited = len(chosen) < len(s.tracks) or any(len(t.seeds) < full[t.name] for t in chosen)
    return Result(
        suite=s.id,
        agent={"name": name, "description": description},
        budget=(max(trained) if trained else None) if learns else stated,
        seed=seed,
        episodes=rows,
        summary={"tracks": summarize(rows, "track"), "families": summarize(rows, "family")},
        limited=limited,
        num_envs=num_envs,
        package_version=_package_version(),
        machine=machine(),
    )


def _progress(on: bool, total: int) -> Any:
    if not on:
        return None
    try:
        from tqdm import tqdm
    except ImportError:  # the plot extra brings tqdm; without it, no bar
        return None
    return tqdm(total=total, unit="episode", file=sys.stderr)


def _env_kwargs(s: Suite, track: Track) -> dict[str, Any]:
    return {**dict(s.env), "layout_family": track.family, "max_episode_steps": track.max_steps}


def _lower_bounds(info: dict[str, Any]) -> tuple[int, ...]:
    lb = int(info["lower_bound_steps"])
    return tuple(k * lb for k in BUDGETS)


def _run_one(player: Player, s: Suite, track: Track, layout_seed: int, ep: int, seed: int, bar: Any) -> dict:
    import sweep_env  # noqa: F401  (registers the ids)

    env = player.make_env(layout_seed=layout_seed, **_env_kwargs(s, track))
    a = action_seed(seed, track.split, track.family, layout_seed, ep)
    if player.seed_actions is not None:
        player.seed_actions(a)
    res = run_episode(env, player, seed=a, at_steps=_lower_bounds)
    env.close()
    if bar is not None:
        bar.update(1)
    return _row(track, layout_seed, ep, res)


def _run_batched(
    player: Player, s: Suite, track: Track, cases: list[tuple[int, int]], num_envs: int, seed: int, bar: Any
) -> list[dict]:
    """The cases ``num_envs`` at a time on the native vector env: each env's first episode is its case's."""
    import sweep_env  # noqa: F401  (registers the ids)

    rows = []
    for start in range(0, len(cases), num_envs):
        chunk = cases[start : start + num_envs]
        k = len(chunk)
        envs = player.make_vec(k, **_env_kwargs(s, track))
        seeds = [action_seed(seed, track.split, track.family, ls, ep) for ls, ep in chunk]
        if player.seed_actions is not None:
            player.seed_actions(seeds[0])
        obs, info = envs.reset(seed=seeds, options={"layout_seed": [ls for ls, _ in chunk]})
        trackers = [EpisodeTracker(_info(info, i), at_steps=_lower_bounds(_info(info, i))) for i in range(k)]
        done: dict[int, EpisodeResult] = {}
        steering = isinstance(envs.single_action_space, gym.spaces.Box)  # (forward, turn) per env
        while len(done) < k:
            actions = np.asarray(player.policy.act_batch(obs))
            actions = actions.reshape(k, -1) if steering else actions.reshape(k)
            obs, reward, term, trunc, info = envs.step(actions)
            for i in range(k):
                if i in done:
                    continue
                one = _info(info, i)
                trackers[i].step(actions[i] if steering else int(actions[i]), float(reward[i]), one)
                if term[i] or trunc[i]:
                    done[i] = trackers[i].result(bool(term[i]), bool(trunc[i]), one)
        envs.close()
        for i, (ls, ep) in enumerate(chunk):
            rows.append(_row(track, ls, ep, done[i]))
        if bar is not None:
            bar.update(k)
    return rows


_INFO_KEYS = ("coverage", "gain_cells", "gain_max", "collided", "position", "lower_bound_steps")


def _info(info: dict[str, Any], i: int) -> dict[str, Any]:
    """Env i's part of a vector env's infos, as the runner's tracker reads it."""
    return {k: info[k][i] for k in _INFO_KEYS}
