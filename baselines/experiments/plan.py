"""The paper's three experiments (sections IV-V) as runs for :mod:`baselines.experiments.jobs`, and their analysis.

Experiment 1: LCRS at theta = 0, 5, ..., 100 % (Fig. 4), and for theta = 100 %
vs 50 % the ratio of the steps needed to reach each sweeping rate (Fig. 5).
Experiment 2: LCRS, sarsa_s, sarsa_m, sarsa at theta = 100 % (Table IV).
Experiment 3: LCRS vs Heuristics over episodes 0-199 (Fig. 9), with
RandomBounce, DQN and PPO on the same budget and the zero-overlap lower bound.
Fig. 6: the field at task completion of a trained LCRS agent.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from baselines.experiments.jobs import RunSpec, check_budget_factor
from baselines.experiments.protocol import TrialRecord
from baselines.experiments.registry import entry
from sweep_env.files import read_json

# The paper's own numbers (docs/paper-notes.md, "The paper's figures").
PAPER_TABLE4 = {"lcrs": 4490, "sarsa_s": 6000, "sarsa_m": 6360, "sarsa": 7320}
PAPER_FIG4_MIN = 4470  # mean steps, episodes 100-199, at theta = 100 %
PAPER_HEURISTICS = 5560  # mean steps, episodes 0-199
PAPER_LCRS_0_199 = 4490
VARIANTS = ("lcrs", "sarsa_s", "sarsa_m", "sarsa")
HEURISTICS = ("heuristic", "random_bounce")
PLANNERS = ("ba_star", "spiral_stc")
DEEP = ("dqn", "ppo")
FIG5_MARKS = tuple(round(0.05 * k, 2) for k in range(1, 17))  # 5 % ... 80 %


@dataclass(frozen=True)
class Reading:
    """One reading of the choices the paper leaves open, for Experiment 4 (sensitivity).

    ``env`` holds SweepField-v0 keywords for every run of the reading, ``agent``
    LCRSConfig fields per variant. The default reading is the package's choice.
    """

    name: str
    choice: str
    """What the reading is, in words."""
    env: dict[str, Any] = field(default_factory=dict)
    agent: dict[str, dict[str, Any]] = field(default_factory=dict)


READINGS: dict[str, Reading] = {
    r.name: r
    for r in (
        Reading(
            "default",
            "the package's choices: crescent front field, 10 px step, 400 px field, band sensors, "
            "per-step sarsa and sarsa_s, max_repeats 2 for LCRS and sarsa_m",
        ),
        Reading(
            "front_field=footprint",
            "front field: the whole footprint after the move (the paper's sentence read literally); at theta "
            "0 and 100 % it is the default reading, since the part of that footprint the robot stands on is "
            "always swept",
            env={"front_field": "footprint"},
        ),
        Reading(
            "front_field=strip",
            "front field: the band ahead of the robot, as deep as the far sensor range (60 px)",
            env={"front_field": "strip"},
        ),
        Reading("step_length=20", "forward step 20 px (= 2r) instead of 10 px (= r)", env={"step_length": 20}),
        Reading(
            "field_size=800",
            "an 800 px field, 22 obstacles of 28-113 px (the same obstacle share), time limit 120k steps",
            env={"field_size": 800, "n_obstacles": 22, "obstacle_size": (28, 113), "max_episode_steps": 120_000},
        ),
        Reading(
            "sensor_model=ray",
            "sensors read the centre ray (edge to the first obstacle on the centre line), not the swept band",
            env={"sensor_model": "ray"},
        ),
        Reading(
            "step3_sarsa",
            "sarsa and sarsa_s repeat a rule while the state stays the same (Step 3, max_repeats 2)",
            agent={"sarsa": {"max_repeats": 2}, "sarsa_s": {"max_repeats": 2}},
        ),
        Reading(
            "max_repeats=0",
            "LCRS and sarsa_m without Step 3 repetition (max_repeats 0)",
            agent={"lcrs": {"max_repeats": 0}, "sarsa_m": {"max_repeats": 0}},
        ),
        Reading(
            "max_repeats=8",
            "LCRS and sarsa_m repeat a rule up to 8 times (max_repeats 8)",
            agent={"lcrs": {"max_repeats": 8}, "sarsa_m": {"max_repeats": 8}},
        ),
    )
}
DEFAULT_READING = READINGS["default"]


@dataclass(frozen=True)
class Plan:
    """What a reproduction runs. ``FULL`` is the paper's protocol; ``QUICK`` a first look."""

    name: str = "full"
    trials: int = 20
    """Trials of experiments 1-3 and 7 (trial i: layout seed i, agent seed i): 20, so that no one trial moves
    a verdict (the paper ran 10)."""
    episodes: int = 200
    thetas: tuple[float, ...] = tuple(round(0.05 * i, 2) for i in range(21))
    variant_agents: tuple[str, ...] = ("lcrs_copycombine",)
    """Experiment 1's extra curves: LCRS variants that change one rule of the paper, at ``variant_thetas``."""
    variant_thetas: tuple[float, ...] = tuple(round(0.1 * i, 1) for i in range(11))
    deep_trials: int = 3
    deep_steps: int | None = None
    """SB3 budget per trial; None: the steps of the LCRS (theta = 100 %) run of the same trial."""
    deep_long_agents: tuple[str, ...] = (
        "ppo_vector_egocentric_plain",
        "ppo_vector_egocentric",
        "ppo_vector_egocentric_2ep",
        "ppo_vector_egocentric_narrow",
    )
    """Deep learners that also train on ``deep_long_factors`` times the LCRS run's steps, ``deep_long_trials``
    trials: does a deep learner catch up with more experience than LCRS had? The report applies the verdict rules
    "cnn", "epochs" and "narrow" to each later egocentric agent against the nearest earlier one it is a candidate
    against (one setting apart: another CNN, other update epochs, other channels)."""
    deep_long_factors: tuple[float, ...] = (1.0, 10.0)
    deep_long_trials: int = 3
    env_kwargs: dict[str, Any] = field(default_factory=lambda: {"max_episode_steps": 30_000})
    """30k steps truncate only policies that never finish (the deterministic Heuristic loops for ever)."""
    readings: tuple[str, ...] = tuple(READINGS)
    """Experiment 4: the readings of the open choices, each run at ``sens_thetas`` with ``sens_trials`` trials."""
    sens_trials: int = 5
    sens_thetas: tuple[float, ...] = (0.0, 0.25, 0.5, 0.75, 1.0)
    multi_agents: tuple[str, ...] = ("lcrs", "lcrs_shared", "random_bounce")
    """Experiment 5: teams of ``multi_robots`` robots of each of these, ``multi_trials`` trials, theta = 100 %."""
    multi_robots: tuple[int, ...] = (1, 2, 3, 4)
    multi_trials: int = 5
    adaptive_agents: tuple[str, ...] = ("lcrs_theta_local", "lcrs_theta_schedule")
    """Experiment 7: the adaptive-theta designs, the paper's protocol (``trials``, ``episodes``), against
    experiment 1's theta = 100 % and best fixed theta."""
    noise_agents: tuple[str, ...] = ("lcrs", "lcrs_robust", "sarsa_s", "ppo_vector", "random_bounce", "ba_star")
    """Experiment 8: these agents under each noise setting, ``noise_trials`` trials, theta = 100 %; PPO trains on
    the steps of the LCRS run of its trial and setting (the planners take the true pose from info). The PPO is
    ``ppo_vector``: SB3's ``ppo`` takes about 200 s a run on 2 cores, over 2 h for the stage's 40 runs."""
    noise_trials: int = 5
    noise_flips: tuple[float, ...] = (0.0, 0.05, 0.1, 0.2, 0.3)
    noise_motion: tuple[float, ...] = (1.0, 2.0)
    """``motion_noise`` levels (a number s: step-length std s px and heading std s degrees)."""
    noise_sensor: tuple[float, ...] = (5.0,)
    gen_learners: tuple[str, ...] = ("lcrs", "sarsa_s", "ppo_vector", "ppo", "dqn", "ppo_vector_egocentric")
    """Experiment 6 and the leaderboard: these learners, ``gen_seeds`` seeds each (SB3's: ``gen_sb3_seeds``), on
    every suite of ``gen_suites`` (SB3's: ``gen_sb3_suites``), at ``gen_budget`` env steps (None: the suite's,
    1M); ``gen_fixed`` with ``gen_seeds`` seeds, a planner with one (its only random choice is a rare fallback
    bounce)."""
    gen_fixed: tuple[str, ...] = ("random_bounce", "ba_star", "spiral_stc")
    gen_seeds: int = 3
    gen_sb3_seeds: int = 3
    gen_suites: tuple[str, ...] = ("heldout-v1", "indist-v1")
    gen_sb3_suites: tuple[str, ...] = ("heldout-v1",)
    """SB3's PPO trains about 900 steps/s on one core: indist-v1's five training sets at 1M steps each would take
    it past 7 h for three seeds."""
    gen_slow: tuple[str, ...] = ("ppo_vector_egocentric",)
    """Learners of ``gen_learners`` that train about as slowly as SB3's (the egocentric PPO's CNN: 2-4k env
    steps/s): they too take ``gen_sb3_seeds`` seeds on ``gen_sb3_suites``."""
    gen_budget: int | None = None
    gen_limit: int | None = None
    """The first ``gen_limit`` layouts of each track (a quick look), None: every layout."""
    levels_agents: tuple[str, ...] = ("lcrs", "ppo_vector")
    """Experiment 9 (levels-v1): these learners, ``levels_seeds`` seeds, on ``levels_families``, at
    ``levels_budget`` env steps (None: the suite's, 500k)."""
    levels_families: tuple[str, ...] = ("rects", "rooms")
    levels_seeds: int = 3
    levels_budget: int | None = None

    def __post_init__(self) -> None:
        for name in (
            "variant_agents",
            "multi_agents",
            "adaptive_agents",
            "noise_agents",
            "gen_learners",
            "gen_fixed",
            "gen_slow",
            "levels_agents",
        ):
            for a in getattr(self, name):
                try:
                    entry(a)
                except ValueError as err:
                    raise ValueError(f"{name}: {err}") from None
        for a in self.deep_long_agents:
            if not entry(a).learns_on_budget:
                raise ValueError(f"deep_long_agents: {a!r} is not a deep learner (a 'sb3' or 'vector' agent)")
        for f in self.deep_long_factors:
            check_budget_factor("deep_long_factors", f)
        for name in ("gen_seeds", "gen_sb3_seeds", "levels_seeds"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)!r}")
        from sweep_env.benchmark import get_suite

        for name in ("gen_suites", "gen_sb3_suites"):
            for suite in getattr(self, name):
                try:
                    get_suite(suite)
                except ValueError as err:
                    raise ValueError(f"{name}: {err}") from None
        get_suite("levels-v1").select(families=list(self.levels_families))

    def gen_slow_of(self, agent: str) -> bool:
        """Whether ``agent`` trains on experiment 6's SB3 terms: an SB3 learner or one of ``gen_slow``."""
        return entry(agent).kind == "sb3" or agent in self.gen_slow

    def gen_seeds_of(self, agent: str) -> int:
        """Experiment 6's seeds of ``agent``: ``gen_sb3_seeds`` for SB3's and ``gen_slow``, one for a planner,
        else ``gen_seeds``."""
        if self.gen_slow_of(agent):
            return self.gen_sb3_seeds
        return 1 if entry(agent).kind == "planner" else self.gen_seeds

    def gen_suites_of(self, agent: str) -> tuple[str, ...]:
        """Experiment 6's suites of ``agent``: ``gen_sb3_suites`` for SB3's and ``gen_slow``, else ``gen_suites``."""
        return self.gen_sb3_suites if self.gen_slow_of(agent) else self.gen_suites

    @property
    def window(self) -> tuple[int, int]:
        """The episodes Fig. 4, Fig. 5 and Table IV average over: the second half (100-199)."""
        return self.episodes // 2, self.episodes

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def load(cls, path: Path) -> Plan:
        """The plan a reproduction folder was started with (its plan.json); a corrupt or foreign file is a
        ValueError naming it."""
        remedy = "it belongs to no reproduction of this package: use another folder"
        data = read_json(path, "reproduction plan", remedy)
        defaults = cls()
        if not isinstance(data, dict) or not set(data) <= {f.name for f in fields(cls)} | OBSOLETE:
            raise ValueError(f"{path} is not a reproduction plan: {remedy}")
        data = {k: v for k, v in data.items() if k not in OBSOLETE}
        for k, v in data.items():
            want = type(getattr(defaults, k))
            ok = (
                isinstance(v, list | tuple)
                if want is tuple
                else isinstance(v, want) or (want in (float, type(None)) and isinstance(v, int | float | type(None)))
            )
            if not ok or isinstance(v, bool):
                raise ValueError(f"{path} is not a valid reproduction plan ({k}={v!r}): {remedy}")
        # Fields added since the folder was started take the defaults of the plan it was started with, or the
        # value that its runs had: before gen_sb3_seeds, SB3's learners had gen_seeds; before gen_slow, every
        # learner but SB3's had gen_seeds on gen_suites.
        base = {"quick": QUICK}.get(data.get("name"), defaults).to_dict()
        data.setdefault("gen_slow", [])
        try:
            return cls.from_dict({**base, **data})
        except ValueError as err:  # e.g. an agent this version no longer has
            raise ValueError(f"{path} is not a plan this version can run: {err}") from None

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Plan:
        tuples = {
            k: tuple(d[k])
            for k in (
                "thetas",
                "variant_agents",
                "variant_thetas",
                "readings",
                "sens_thetas",
                "multi_agents",
                "multi_robots",
                "adaptive_agents",
                "noise_agents",
                "noise_flips",
                "noise_motion",
                "noise_sensor",
                "gen_learners",
                "gen_fixed",
                "gen_slow",
                "gen_suites",
                "gen_sb3_suites",
                "levels_agents",
                "levels_families",
                "deep_long_agents",
                "deep_long_factors",
            )
            if k in d
        }
        return cls(**{**d, **tuples})


OBSOLETE = frozenset({"gen_layouts", "gen_max_steps"})
"""Plan fields of earlier versions (experiment 6 before the benchmark's suites): a plan.json with them loads
without them."""
FULL = Plan()
QUICK = Plan(
    name="quick",
    trials=2,
    episodes=60,
    thetas=(0.0, 0.5, 1.0),
    variant_thetas=(0.0, 1.0),
    deep_trials=2,
    deep_steps=20_000,
    deep_long_agents=(),
    env_kwargs={"max_episode_steps": 10_000},
    readings=("default", "front_field=footprint"),
    sens_trials=2,
    sens_thetas=(0.0, 0.5, 1.0),
    multi_agents=("lcrs", "random_bounce"),
    multi_robots=(1, 2),
    multi_trials=2,
    noise_agents=("lcrs", "lcrs_robust"),
    noise_trials=2,
    noise_flips=(0.2,),
    noise_motion=(),
    noise_sensor=(),
    gen_learners=("lcrs", "ppo_vector"),
    gen_fixed=("ba_star",),
    gen_seeds=1,
    gen_suites=("heldout-v1",),
    gen_budget=20_000,
    gen_limit=2,
    levels_agents=("lcrs",),
    levels_families=("rects",),
    levels_seeds=1,
    levels_budget=20_000,
)
"""A first look in under 3 minutes on 2 cores: 2 trials, 60 episodes cut at 10 000 steps (the full plan's
30 000 only ever cut the Heuristic, which never finishes), theta in {0, 50, 100 %}, one reading of each other
stage."""


def lcrs_spec(
    plan: Plan, theta: float, trial: int, variant: str = "lcrs", reading: Reading = DEFAULT_READING
) -> RunSpec:
    """The run of an LCRS variant at ``theta``; the default reading's runs are those of experiments 1-2."""
    # The LCRS run at theta = 1, trial 0 also draws Fig. 6 (a picture, no video).
    media = "fig6" if variant == "lcrs" and theta == 1.0 and trial == 0 and reading is DEFAULT_READING else None
    return RunSpec(
        variant,
        trial,
        plan.episodes,
        {**plan.env_kwargs, **reading.env, "theta": theta},
        agent_kwargs=dict(reading.agent.get(variant, {})),
        media=media,
        video=False,
    )


def heuristic_spec(plan: Plan, agent: str, trial: int, reading: Reading = DEFAULT_READING) -> RunSpec:
    """The run of a fixed policy (at theta = 100 %, which only alpha depends on)."""
    return RunSpec(agent, trial, plan.episodes, {**plan.env_kwargs, **reading.env, "theta": 1.0})


def deep_spec(plan: Plan, agent: str, trial: int, factor: float = 1.0) -> RunSpec:
    """A deep learner's run at theta = 100 %, on ``factor`` times the steps of the LCRS run of its trial (or of
    ``plan.deep_steps``)."""
    budget_from = None if plan.deep_steps else lcrs_spec(plan, 1.0, trial).key
    return RunSpec(
        agent,
        trial,
        plan.episodes,
        {**plan.env_kwargs, "theta": 1.0},
        budget_from=budget_from,
        budget_factor=factor if budget_from else 1.0,
        sb3_steps=round(plan.deep_steps * factor) if plan.deep_steps else None,
    )


def sensitivity_runs(plan: Plan) -> list[tuple[Reading, str, float, RunSpec]]:
    """Experiment 4: per reading, LCRS at each of ``sens_thetas``, the other variants and RandomBounce at 100 %."""
    out = []
    for name in plan.readings:
        reading = READINGS[name]
        for t in range(plan.sens_trials):
            for theta in plan.sens_thetas:
                out.append((reading, "lcrs", theta, lcrs_spec(plan, theta, t, "lcrs", reading)))
            for v in VARIANTS[1:]:
                out.append((reading, v, 1.0, lcrs_spec(plan, 1.0, t, v, reading)))
            out.append((reading, "random_bounce", 1.0, heuristic_spec(plan, "random_bounce", t, reading)))
    return out


STAGES = ("paper", "deep", "sensitivity", "multi", "generalize", "adaptive", "noise", "levels")


def noise_settings(plan: Plan) -> dict[str, dict[str, Any]]:
    """Experiment 8's settings by name: the env keywords each adds (none for the noise-free one, whose runs are
    then experiments 1-3's)."""
    out: dict[str, dict[str, Any]] = {}
    for p in plan.noise_flips:
        out[f"flip {p:.2f}"] = {"swept_flip_prob": p} if p else {}
    for m in plan.noise_motion:
        out[f"motion {m:g}"] = {"motion_noise": m}
    for s in plan.noise_sensor:
        out[f"sensor {s:g}"] = {"sensor_noise": s}
    return out


def noise_spec(plan: Plan, agent: str, setting: dict[str, Any], trial: int) -> RunSpec:
    """One run of experiment 8: ``agent`` at theta = 100 % under ``setting``'s noise."""
    env = {**plan.env_kwargs, **setting, "theta": 1.0}
    if entry(agent).learns_on_budget:
        budget = None if plan.deep_steps else noise_spec(plan, "lcrs", setting, trial).key
        return RunSpec(agent, trial, plan.episodes, env, budget_from=budget, sb3_steps=plan.deep_steps)
    if not setting and agent in VARIANTS:  # the noise-free runs are experiments 1-2's
        return lcrs_spec(plan, 1.0, trial, agent)
    return RunSpec(agent, trial, plan.episodes, env)


def team_spec(plan: Plan, agent: str, robots: int, trial: int) -> RunSpec:
    """A team's run at theta = 100 %; a team of one is the single robot's run of experiments 1-3 (shared LCRS
    with one robot is LCRS)."""
    if robots == 1:
        return lcrs_spec(plan, 1.0, trial) if agent.startswith("lcrs") else heuristic_spec(plan, agent, trial)
    return RunSpec(agent, trial, plan.episodes, {**plan.env_kwargs, "theta": 1.0}, robots=robots)


def suite_specs(
    agent: str, seed: int, suite: str, budget: int | None, limit: int | None, **select: Any
) -> list[RunSpec]:
    """The benchmark runs of ``agent`` with ``seed`` on ``suite`` (``select``: families or tracks), one per
    training set."""
    from baselines.experiments.generalize import suite_runs

    return [
        RunSpec(agent, seed, 0, suite=run.to_dict()) for run in suite_runs(suite, budget=budget, limit=limit, **select)
    ]


def generalize_runs(plan: Plan) -> list[tuple[str, str, int, RunSpec]]:
    """Experiment 6's runs as (suite, agent, seed, run): every agent of ``gen_learners`` and ``gen_fixed`` with
    each of its seeds on each of its suites. A fixed policy's indist-v1 episodes are its heldout-v1 episodes
    (the same cases, and it does not train): it runs on the first of ``gen_suites`` only."""
    out = []
    for a in (*plan.gen_learners, *plan.gen_fixed):
        suites = plan.gen_suites_of(a) if entry(a).learns else plan.gen_suites[:1]
        for suite in suites:
            for seed in range(plan.gen_seeds_of(a)):
                out += [(suite, a, seed, r) for r in suite_specs(a, seed, suite, plan.gen_budget, plan.gen_limit)]
    return out


def levels_runs(plan: Plan) -> list[tuple[str, int, RunSpec]]:
    """Experiment 9's runs as (agent, seed, run): each of ``levels_agents`` with each seed on levels-v1's tracks
    of ``levels_families``, one run per training-set size."""
    return [
        (a, seed, r)
        for a in plan.levels_agents
        for seed in range(plan.levels_seeds)
        for r in suite_specs(
            a, seed, "levels-v1", plan.levels_budget, plan.gen_limit, families=list(plan.levels_families)
        )
    ]


def plan_runs(plan: Plan) -> dict[str, list[tuple[str, RunSpec]]]:
    """(setting label, run) per stage: 'paper' (experiments 1-3 without SB3), 'deep' (DQN, PPO),
    'sensitivity' (experiment 4), 'multi' (experiment 5, several robots), 'generalize' (experiment 6: the
    leaderboard's runs), 'adaptive' (experiment 7), 'noise' (experiment 8) and 'levels' (experiment 9)."""
    paper: list[tuple[str, RunSpec]] = []
    for theta in plan.thetas:
        paper += [(f"exp1 theta={theta:.2f}", lcrs_spec(plan, theta, t)) for t in range(plan.trials)]
    for v in plan.variant_agents:
        for theta in plan.variant_thetas:
            paper += [(f"exp1 {v} theta={theta:.2f}", lcrs_spec(plan, theta, t, v)) for t in range(plan.trials)]
    for v in VARIANTS:
        paper += [(f"exp2 {v}", lcrs_spec(plan, 1.0, t, v)) for t in range(plan.trials)]
    for h in HEURISTICS + PLANNERS:
        paper += [(f"exp3 {h}", heuristic_spec(plan, h, t)) for t in range(plan.trials)]
    deep = [(f"exp3 {d}", deep_spec(plan, d, t)) for d in DEEP for t in range(plan.deep_trials)]
    deep += [
        (f"budget {a} x{f:g}", deep_spec(plan, a, t, f))
        for a in plan.deep_long_agents
        for f in plan.deep_long_factors
        for t in range(plan.deep_long_trials)
    ]
    sens = [(f"exp4 {r.name} {v} theta={th:.2f}", spec) for r, v, th, spec in sensitivity_runs(plan)]
    multi = [
        (f"exp5 {a} robots={k}", team_spec(plan, a, k, t))
        for a in plan.multi_agents
        for k in plan.multi_robots
        for t in range(plan.multi_trials)
    ]
    adaptive = [(f"exp7 {a}", lcrs_spec(plan, 1.0, t, a)) for a in plan.adaptive_agents for t in range(plan.trials)]
    noise = [
        (f"exp8 {a} {name}", noise_spec(plan, a, setting, t))
        for name, setting in noise_settings(plan).items()
        for a in plan.noise_agents
        for t in range(plan.noise_trials)
    ]
    if any(entry(a).learns_on_budget for a in plan.noise_agents):  # the LCRS runs the deep budgets come from
        noise += [
            (f"exp8 budget {name}", noise_spec(plan, "lcrs", setting, t))
            for name, setting in noise_settings(plan).items()
            for t in range(plan.noise_trials)
        ]
    return {
        "paper": paper,
        "deep": deep,
        "sensitivity": sens,
        "multi": multi,
        "generalize": [(f"exp6 {suite} {a}", s) for suite, a, _, s in generalize_runs(plan)],
        "levels": [(f"exp9 {a}", s) for a, _, s in levels_runs(plan)],
        "adaptive": adaptive,
        "noise": noise,
    }


# ---------------------------------------------------------------- analysis
def steps_to_marks(rec: TrialRecord, lo: int, hi: int, marks: tuple[float, ...] = FIG5_MARKS) -> dict[float, float]:
    """Mean over episodes lo..hi-1 of the first step at which S_t reached each mark (episodes that did)."""
    out = {}
    for m in marks:
        vals = [e["coverage_steps"][f"{m:.2f}"] for e in rec.episodes[lo:hi] if f"{m:.2f}" in e["coverage_steps"]]
        out[m] = float(np.mean(vals)) if vals else float("nan")
    return out


def fig5_ratio(
    high: list[TrialRecord], low: list[TrialRecord], lo: int, hi: int
) -> dict[float, tuple[float, float, float]]:
    """Fig. 5: per S_t mark, the IQM over the ``high`` runs of :func:`steps_to_marks` divided by that over the
    ``low`` runs, with its 95 % CI: (ratio, low, high). A run whose window never reached a mark does not count
    for it; a mark no run of a side reached is left out."""
    from sweep_env import stats

    per_high = [steps_to_marks(r, lo, hi) for r in high]
    per_low = [steps_to_marks(r, lo, hi) for r in low]
    out = {}
    for m in FIG5_MARKS:
        a = [p[m] for p in per_high if np.isfinite(p[m])]
        b = [p[m] for p in per_low if np.isfinite(p[m])]
        if a and b:
            out[m] = stats.ratio_of_iqms(a, b)
    return out
