"""Several robots: the one team runner (any number of robots, one included) and LCRS teams.

``run_team_episode(env, policies)`` drives a PettingZoo parallel env (``sweep_env.parallel_env``) with one
:class:`~sweep_env.runner.Policy` per robot, through the same per-robot bookkeeping as
:func:`~sweep_env.runner.run_episode`; with one robot it gives exactly what ``run_episode`` gives on
SweepField-v0 (a test checks it). LCRS teams are *independent* (one agent per robot, each with its own macros
and values) or *shared* (every robot updates one set of macros and values; each keeps its own application and
history, so that eq. (11)'s consecutive experiences are one robot's).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from lcrs_agent.agent import LCRSAgent
from lcrs_agent.variants import variant_config
from sweep_env.runner import EpisodeResult, EpisodeTracker, Policy, episode_seed

MOTION = ("forward", "path_px", "rotations", "blocked", "gained", "gain_max_sum")


@dataclass(kw_only=True)
class TeamEpisodeResult(EpisodeResult):
    """A team episode: team steps, team coverage, the motion metrics summed over robots, the robots' own results."""

    robot_overlap: float
    """Share of the swept cells that more than one robot swept."""
    robots: list[EpisodeResult]


def robot_seed(seed: int, i: int) -> int:
    """Robot ``i``'s seed in a team seeded ``seed``: robot 0 keeps ``seed`` (a team of one is the single robot)."""
    return seed if i == 0 else int(np.random.SeedSequence([seed, i]).generate_state(1)[0])


def _own(obs: Any, info: dict[str, Any]) -> int:
    return int(obs)


def run_team_episode(
    env: Any,
    policies: list[Policy],
    seed: int | None = None,
    curve_every: int | None = None,
    views: list[Callable[[Any, dict[str, Any]], Any]] | None = None,
) -> TeamEpisodeResult:
    """Run one episode of a team: ``policies[i]`` drives ``env.possible_agents[i]``, from ``env.reset(seed=seed)``.

    ``views[i](obs, info)`` is what policy i is shown of its robot's observation and info (default: the
    observation as an int; the planners get their pose this way).
    """
    names = env.possible_agents
    if len(policies) != len(names):
        raise ValueError(f"need one policy per robot ({len(names)}), got {len(policies)}")
    shows = views or [_own] * len(names)

    def view(i: int, obs: dict, infos: dict) -> Any:
        return shows[i](obs[names[i]], infos[names[i]])

    obs, infos = env.reset(seed=seed)
    for i, p in enumerate(policies):
        p.begin_episode(view(i, obs, infos))
    trackers = [EpisodeTracker(infos[a], curve_every if i == 0 else None) for i, a in enumerate(names)]
    terminated = truncated = False
    while not (terminated or truncated):
        actions = {a: p.act(view(i, obs, infos)) for i, (a, p) in enumerate(zip(names, policies, strict=True))}
        obs, rewards, terms, truncs, infos = env.step(actions)
        terminated, truncated = terms[names[0]], truncs[names[0]]
        for i, (a, p) in enumerate(zip(names, policies, strict=True)):
            trackers[i].step(actions[a], rewards[a], infos[a])
            p.observe(rewards[a], view(i, obs, infos), terminated, truncated)
    robots = [t.result(terminated, truncated, infos[a]) for t, a in zip(trackers, names, strict=True)]
    team = robots[0]
    sums = {k: sum(getattr(r, k) for r in robots) if team.forward is not None else None for k in MOTION}
    return TeamEpisodeResult(
        steps=team.steps,
        ret=float(sum(r.ret for r in robots)),
        terminated=team.terminated,
        truncated=team.truncated,
        coverage=team.coverage,
        coverage_steps=team.coverage_steps,
        lower_bound_steps=team.lower_bound_steps,
        seconds=team.seconds,
        curve=team.curve,
        robot_overlap=float(infos[names[0]]["robot_overlap"]),
        robots=robots,
        **sums,
    )


def make_lcrs_team(
    variant: str, n_robots: int, *, shared: bool = False, seed: int = 0, agent_config: dict | None = None, **env_kwargs
) -> tuple[Any, list[LCRSAgent]]:
    """A ``sweep_env.parallel_env`` of ``n_robots`` and one LCRS agent of ``variant`` per robot.

    ``shared``: every robot's agent uses robot 0's macros (their Q values included). Variants without alpha
    (sarsa, sarsa_m) are not offered here: the team env has no HideSweptFlag.
    """
    import sweep_env

    if variant not in ("lcrs", "sarsa_s"):
        raise ValueError(f"team variants are 'lcrs' and 'sarsa_s' (54 states), got {variant!r}")
    config = variant_config(variant, **(agent_config or {}))
    env = sweep_env.parallel_env(n_robots, **env_kwargs)
    agents = [LCRSAgent(54, 3, config, seed=robot_seed(seed, i)) for i in range(n_robots)]
    if shared:
        for a in agents[1:]:
            a.macros = agents[0].macros
    for i, a in enumerate(agents):
        a.metadata = {"variant": variant, "robot": i, "shared": shared}
    return env, agents


def train_team(
    env: Any, agents: list[Policy], episodes: int, *, seed: int = 0, curve_every: int | None = None
) -> list[TeamEpisodeResult]:
    """``episodes`` team episodes; episode e resets with ``episode_seed(seed, e)``, as :func:`lcrs_agent.train`."""
    return [run_team_episode(env, agents, seed=episode_seed(seed, e), curve_every=curve_every) for e in range(episodes)]
