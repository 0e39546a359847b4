"""One evaluation protocol for every agent: N trials x E episodes, trial i on layout seed i with agent seed i.

A trial's record is plain data (JSON-able), so results can cross process
boundaries and be written to disk: per-episode steps, return, completion,
final coverage and the first step at each 5 % of coverage, for the learning
episodes and for optional frozen-evaluation episodes afterwards.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

import sweep_env
from baselines.experiments.registry import entry
from sweep_env.runner import EpisodeResult, episode_seed, run_episode

CURVE_EVERY = 100  # steps between the points of a coverage curve
CURVE_EPISODES = 20  # learning episodes, the last ones of a run, whose coverage curves are kept
VIDEO_MAX_STEPS = 20_000  # a looping policy's video is cut here
VIDEO_EVERY = 10  # frames: one per 10 steps
EVAL_SEED_OFFSET = 1_000_000  # frozen evaluation episodes use other reset seeds than learning


@dataclass
class TrialRecord:
    """Everything one (agent, trial) run produced."""

    agent: str
    trial: int
    layout_seed: int | None
    seed: int
    episodes: list[dict[str, Any]]
    """Per-episode records while learning (all episodes of a fixed policy)."""
    eval_episodes: list[dict[str, Any]] = field(default_factory=list)
    """Frozen evaluation after learning (learners only)."""
    lower_bound_steps: int | None = None
    budget_steps: int = 0
    """Env steps spent learning: the episodes' steps; SB3 also counts its last, unfinished episode
    and rounds up to whole rollouts (PPO: multiples of n_steps)."""
    seconds: float = 0.0
    made: dict[str, Any] = field(default_factory=dict)
    """Where a benchmark run was made: ``sweep_env.benchmark.machine()`` and ``package_version`` (its result
    file's provenance, not the report's machine); empty in other runs and in files before 0.5.1."""

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def _episode(res: EpisodeResult, curve: bool) -> dict[str, Any]:
    """An EpisodeResult (or LCRS EpisodeRecord) as plain data; the coverage curve only if ``curve``."""
    out = {
        "steps": res.steps,
        "ret": res.ret,
        "terminated": res.terminated,
        "coverage": res.coverage,
        "coverage_steps": {f"{k:.2f}": v for k, v in res.coverage_steps.items()},
        "forward": res.forward,
        "path_px": None if res.path_px is None else round(res.path_px, 2),
        "rotations": res.rotations,
        "blocked": res.blocked,
        "overlap": None if res.overlap is None else round(res.overlap, 5),
    }
    if hasattr(res, "applications"):
        out["applications"] = res.applications
    if hasattr(res, "robot_overlap"):
        out["robot_overlap"] = round(res.robot_overlap, 5)
    if curve and res.curve is not None:
        out["curve"] = [round(c, 5) for c in res.curve]
    return out


def _episodes(results: list[EpisodeResult], curves_from: int) -> list[dict[str, Any]]:
    """Plain data of every episode, with coverage curves for those from index ``curves_from`` on."""
    return [_episode(r, i >= curves_from) for i, r in enumerate(results)]


def trial_env_kwargs(env_kwargs: dict[str, Any], trial: int) -> dict[str, Any]:
    """The env keywords of trial ``trial``: layout seed = trial (unless a custom map fixes the field)."""
    if "layout_seed" in env_kwargs:
        raise ValueError("layout_seed is set by the protocol (trial i uses layout seed i); do not pass it")
    if env_kwargs.get("layout") is not None:
        return dict(env_kwargs)
    return {**env_kwargs, "layout_seed": trial}


def _write_media(player: Any, kwargs: dict[str, Any], media: tuple[Path, str], seed: int, video: bool) -> None:
    """One frozen episode of ``player``, rendered: ``name.mp4`` (unless not ``video``) and its last frame."""
    from sweep_env.render import save_png

    folder, name = media
    cap = min(kwargs.get("max_episode_steps") or VIDEO_MAX_STEPS, VIDEO_MAX_STEPS)  # a looping policy is cut here
    env = player.make_env(**{**kwargs, "render_mode": "rgb_array", "max_episode_steps": cap})
    if video:
        from lcrs_agent.video import record_episode

        _, last = record_episode(env, player, folder / f"{name}.mp4", seed=seed, every=VIDEO_EVERY)
    else:
        run_episode(env, player, seed=seed)
        last = env.render()
    env.close()
    save_png(last, str(folder / f"final_field_{name}.png"))


def run_trial(
    agent: str,
    trial: int,
    episodes: int,
    env_kwargs: dict[str, Any] | None = None,
    *,
    agent_kwargs: dict[str, Any] | None = None,
    robots: int = 1,
    eval_episodes: int = 0,
    budget_steps: int | None = None,
    media: tuple[Path, str] | None = None,
    video: bool = True,
) -> TrialRecord:
    """Run trial ``trial`` of ``agent``: ``episodes`` learning episodes (a deep learner: ``budget_steps`` steps),
    then ``eval_episodes`` of the frozen agent.

    ``agent_kwargs`` are LCRSConfig fields of an LCRS variant or hyperparameters
    of a deep learner. ``media=(folder, name)`` also writes ``name.mp4`` (unless
    ``video`` is False) and ``final_field_name.png`` of one episode of the
    trained (frozen) agent, cut at VIDEO_MAX_STEPS.
    """
    spec = entry(agent)
    kwargs = trial_env_kwargs(env_kwargs or {}, trial)
    if robots != 1:
        if agent_kwargs and not spec.learns:
            raise ValueError(f"{agent} takes no agent_kwargs, got {sorted(agent_kwargs)}")
        return _run_team_trial(spec, trial, episodes, {**kwargs, **spec.env}, dict(agent_kwargs or {}), robots)
    from baselines.experiments import agents

    t0 = time.perf_counter()
    seed = trial
    eval_seed = seed + EVAL_SEED_OFFSET
    player = agents.make(agent, seed, agent_kwargs)
    if spec.learns_on_budget and not budget_steps:
        raise ValueError(f"{agent} needs budget_steps (the LCRS run's steps in the same trial)")
    results = player.learn(kwargs, budget=budget_steps, episodes=episodes, curve_every=CURVE_EVERY)
    evals = player.frozen_episodes(kwargs, eval_episodes, eval_seed, CURVE_EVERY) if eval_episodes else []
    if media is not None:  # its actions go on from the RNG's state after learning and evaluation
        _write_media(player, kwargs, media, episode_seed(eval_seed, 10**6), video)
    lower = next((r.lower_bound_steps for r in [*results, *evals] if r.lower_bound_steps is not None), None)
    return TrialRecord(
        agent=agent,
        trial=trial,
        layout_seed=kwargs.get("layout_seed"),
        seed=seed,
        episodes=_episodes(results, len(results) - CURVE_EPISODES),
        eval_episodes=_episodes(evals, 0),
        lower_bound_steps=lower,
        budget_steps=player.steps_trained if spec.learns_on_budget else sum(r.steps for r in results),
        seconds=time.perf_counter() - t0,
    )


def window_mean(rec: TrialRecord, lo: int, hi: int) -> float:
    """Mean steps over episodes lo..hi-1 of one run."""
    return float(np.mean([e["steps"] for e in rec.episodes[lo:hi]]))


def _run_team_trial(
    spec: Any, trial: int, episodes: int, kwargs: dict[str, Any], agent_kwargs: dict[str, Any], robots: int
) -> TrialRecord:
    """Trial ``trial`` of a team of ``robots`` (the multi-robot stage): the same protocol through the team runner."""
    from baselines.planners.pose import with_pose
    from lcrs_agent.team import make_lcrs_team, robot_seed, run_team_episode, train_team

    t0 = time.perf_counter()
    seed = trial
    env_kwargs = dict(kwargs)
    if "max_episode_steps" in env_kwargs:  # the team's step limit
        env_kwargs["max_cycles"] = env_kwargs.pop("max_episode_steps")
    views = None
    if spec.kind == "lcrs":
        env, policies = make_lcrs_team(
            spec.target, robots, shared=spec.shared, seed=seed, agent_config=agent_kwargs, **env_kwargs
        )
    elif spec.kind in ("fixed", "planner"):
        env = sweep_env.parallel_env(robots, **env_kwargs)
        if spec.kind == "planner":
            policies = [spec.target.for_config(env.config, seed=robot_seed(seed, i)) for i in range(robots)]
            views = [with_pose] * robots
        else:
            policies = [spec.target(robot_seed(seed, i)) for i in range(robots)]
    else:
        raise ValueError(f"{spec.name} has no multi-robot version (robots={robots})")
    if views is None:
        results = train_team(env, policies, episodes, seed=seed, curve_every=CURVE_EVERY)
    else:
        results = [
            run_team_episode(env, policies, seed=episode_seed(seed, e), curve_every=CURVE_EVERY, views=views)
            for e in range(episodes)
        ]
    return TrialRecord(
        agent=spec.name,
        trial=trial,
        layout_seed=kwargs.get("layout_seed"),
        seed=seed,
        episodes=_episodes(results, len(results) - CURVE_EPISODES),
        lower_bound_steps=results[0].lower_bound_steps if results else None,
        budget_steps=sum(r.steps for r in results),
        seconds=time.perf_counter() - t0,
    )
