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

import gymnasium as gym
import numpy as np

import sweep_env
from baselines.experiments.registry import entry
from baselines.planners import PoseObservation
from lcrs_agent.runner import EpisodeResult, Policy, episode_seed, run_episode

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


def _write_media(policy: Policy, env: gym.Env, media: tuple[Path, str], seed: int, video: bool) -> None:
    from sweep_env.render import save_png

    folder, name = media
    if video:
        from lcrs_agent.video import record_episode

        _, last = record_episode(env, policy, folder / f"{name}.mp4", seed=seed, every=VIDEO_EVERY)
    else:
        run_episode(env, policy, seed=seed)
        last = env.render()
    save_png(last, str(folder / f"final_field_{name}.png"))


def _video_kwargs(kwargs: dict[str, Any]) -> dict[str, Any]:
    """The env keywords of the media episode: rendered, cut at VIDEO_MAX_STEPS."""
    cap = min(kwargs.get("max_episode_steps") or VIDEO_MAX_STEPS, VIDEO_MAX_STEPS)
    return {**kwargs, "render_mode": "rgb_array", "max_episode_steps": cap}


def agent_env(spec: Any, kwargs: dict[str, Any]) -> gym.Env:
    """The env an agent of the registry acts in: its variant's (LCRS), with its pose (planners), or plain."""
    if spec.kind == "lcrs":
        from lcrs_agent import make_variant_env

        return make_variant_env(spec.target, **kwargs)
    env = gym.make(sweep_env.ENV_ID, **kwargs)
    return PoseObservation(env) if spec.kind == "planner" else env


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
    """Run trial ``trial`` of ``agent``: ``episodes`` learning episodes (SB3: ``budget_steps`` steps).

    ``agent_kwargs`` are LCRSConfig fields of an LCRS variant or hyperparameters
    of an SB3 agent. ``media=(folder, name)`` also writes ``name.mp4`` (unless
    ``video`` is False) and ``final_field_name.png`` of one episode of the
    trained (frozen) agent, cut at VIDEO_MAX_STEPS.
    """
    spec = entry(agent)
    agent_kwargs = dict(agent_kwargs or {})
    if agent_kwargs and not spec.learns:
        raise ValueError(f"{agent} takes no agent_kwargs, got {sorted(agent_kwargs)}")
    kwargs = {**trial_env_kwargs(env_kwargs or {}, trial), **spec.env}
    if robots != 1:
        return _run_team_trial(spec, trial, episodes, kwargs, agent_kwargs, robots)
    t0 = time.perf_counter()
    seed = trial
    eval_seed = seed + EVAL_SEED_OFFSET
    results: list[Any]
    evals: list[Any] = []
    if spec.kind == "lcrs":
        from lcrs_agent import evaluate, make_variant, train

        env, policy = make_variant(spec.target, seed=seed, agent_config=agent_kwargs, **kwargs)
        results = train(env, policy, episodes, seed=seed, curve_every=CURVE_EVERY)
        evals = evaluate(env, policy, eval_episodes, seed=eval_seed, curve_every=CURVE_EVERY)
        policy.learning = False
    elif spec.kind in ("fixed", "planner"):
        env = agent_env(spec, kwargs)
        policy = (
            spec.target.for_config(env.unwrapped.config, seed=seed) if spec.kind == "planner" else spec.target(seed)
        )
        results = [
            run_episode(env, policy, seed=episode_seed(seed, e), curve_every=CURVE_EVERY) for e in range(episodes)
        ]
    elif spec.learns_on_budget:
        if not budget_steps:
            raise ValueError(f"{agent} needs budget_steps (the LCRS run's steps in the same trial)")
        policy, kwargs = deep_learner(spec, kwargs, seed, agent_kwargs)
        results = policy.learn(int(budget_steps))
        policy.seed_actions(eval_seed)
        eval_env = agent_env(spec, kwargs)
        evals = [
            run_episode(eval_env, policy, seed=episode_seed(eval_seed, e), curve_every=CURVE_EVERY)
            for e in range(eval_episodes)
        ]
    else:  # pragma: no cover - the registry holds only these kinds
        raise ValueError(f"unknown agent kind {spec.kind!r}")
    if media is not None:
        _write_media(policy, agent_env(spec, _video_kwargs(kwargs)), media, episode_seed(eval_seed, 10**6), video)
    lower = next((r.lower_bound_steps for r in [*results, *evals] if r.lower_bound_steps is not None), None)
    return TrialRecord(
        agent=agent,
        trial=trial,
        layout_seed=kwargs.get("layout_seed"),
        seed=seed,
        episodes=_episodes(results, len(results) - CURVE_EPISODES),
        eval_episodes=_episodes(evals, 0),
        lower_bound_steps=lower,
        budget_steps=policy.num_timesteps if spec.learns_on_budget else sum(r.steps for r in results),
        seconds=time.perf_counter() - t0,
    )


def deep_learner(
    spec: Any, kwargs: dict[str, Any], seed: int, agent_kwargs: dict[str, Any]
) -> tuple[Any, dict[str, Any]]:
    """A deep learner of the registry (SB3 or ppo_vector) and the env keywords it runs on."""
    if spec.kind == "sb3":
        from baselines.sb3 import ENV_KWARGS, SB3Agent

        kwargs = {**kwargs, **ENV_KWARGS.get(spec.target, {})}
        agent = SB3Agent(
            spec.target, gym.make(sweep_env.ENV_ID, **kwargs), seed=seed, curve_every=CURVE_EVERY, **agent_kwargs
        )
        return agent, kwargs
    from baselines.ppo_vector import PPOVector, PPOVectorConfig

    config = PPOVectorConfig(obs_mode=spec.target, env_kwargs=kwargs, **agent_kwargs)
    return PPOVector(config, seed=seed), config.env()


def window_mean(rec: TrialRecord, lo: int, hi: int) -> float:
    """Mean steps over episodes lo..hi-1 of one run."""
    return float(np.mean([e["steps"] for e in rec.episodes[lo:hi]]))


def _run_team_trial(
    spec: Any, trial: int, episodes: int, kwargs: dict[str, Any], agent_kwargs: dict[str, Any], robots: int
) -> TrialRecord:
    """Trial ``trial`` of a team of ``robots`` (the multi-robot stage): the same protocol through the team runner."""
    import sweep_env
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
