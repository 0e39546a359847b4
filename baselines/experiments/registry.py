"""Every agent the experiments know, by name: adding an agent is one entry here."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from baselines.planners import BAStar, SpiralSTC
from baselines.policies import Heuristic, RandomBounce, RandomPolicy


@dataclass(frozen=True)
class AgentEntry:
    """How to build one agent. ``kind`` picks how the protocol runs it.

    * ``lcrs``: an LCRS variant (``target`` is the variant name), learning during its episodes;
    * ``fixed``: a fixed policy, ``target(seed)`` builds it;
    * ``planner``: an on-line coverage planner (``target`` its class), which also sees the robot's pose
      (:class:`baselines.planners.PoseObservation`) and is built with the robot's hardware (radius, step,
      sensor ranges) from the env's configuration;
    * ``sb3``: a Stable-Baselines3 algorithm (``target`` is 'dqn', 'ppo', 'ppo_egocentric' or 'sac'), trained on the
      step budget of the LCRS run of the same trial;
    * ``vector``: :class:`baselines.ppo_vector.PPOVector` on the native vector env (``target`` is its
      ``obs_mode``), on the same budget.
    """

    name: str
    kind: str
    target: str | Callable[[int], Any]
    description: str
    shared: bool = False
    """LCRS with several robots: one set of macros and values for the team (one robot: plain LCRS)."""
    env: dict[str, Any] = field(default_factory=dict)
    """SweepField-v0 keywords the agent brings (the adaptive-theta LCRS: its ``theta_mode``)."""
    config: dict[str, Any] = field(default_factory=dict)
    """Learner settings the agent brings (a ``vector`` agent: :class:`~baselines.ppo_vector.PPOVectorConfig`
    fields, such as ``cnn``); run-time ``agent_kwargs`` override them."""
    revision: int = 0
    """Bump when a change to this agent alone alters its results: its runs get new keys, the others keep theirs."""
    acting: str = ""
    """How it chooses actions when frozen (evaluation); empty: its kind's way (:data:`ACTING`)."""

    def __post_init__(self) -> None:
        if self.config and self.kind != "vector":
            raise ValueError(f"agent {self.name!r}: config applies to 'vector' agents, not kind {self.kind!r}")
        fixed = sorted({"obs_mode", "env_kwargs"} & set(self.config))
        if fixed:  # the target is the obs_mode; env keywords go in `env`
            raise ValueError(f"agent {self.name!r}: config cannot set {', '.join(fixed)} (use target and env)")

    @property
    def evaluation_policy(self) -> str:
        """How it acts in a frozen evaluation: its own ``acting``, else its kind's."""
        return self.acting or ACTING[self.kind]

    @property
    def learns_on_budget(self) -> bool:
        """A deep learner, trained for a budget of env steps rather than a number of episodes."""
        return self.kind in ("sb3", "vector")

    @property
    def learns(self) -> bool:
        """An agent that learns (LCRS variants and the deep learners), rather than a fixed policy or planner."""
        return self.kind == "lcrs" or self.learns_on_budget


ACTING = {
    "lcrs": "samples eq. (8)'s softmax (tau = 0.5) over its macros, from its own RNG",
    "fixed": "its fixed rule",
    "planner": "its plan, deterministic (the fallback bounce turns from its own RNG)",
    "sb3": "samples its policy (SB3's predict, deterministic=False)",
    "vector": "samples its policy (its own torch generator)",
}
"""How each kind of agent acts when frozen; every stochastic choice draws from an RNG that ``seed_actions`` (or
the agent's seed) sets, so evaluations are reproducible."""

REGISTRY: dict[str, AgentEntry] = {
    e.name: e
    for e in (
        AgentEntry("lcrs", "lcrs", "lcrs", "LCRS: SARSA with macro actions, 54 states"),
        AgentEntry("lcrs_shared", "lcrs", "lcrs", "LCRS, several robots sharing one set of macros and values", True),
        AgentEntry(
            "lcrs_theta_local",
            "lcrs",
            "lcrs",
            "LCRS, theta from the swept share around the robot (theta_mode='local')",
            env={"theta_mode": "local"},
        ),
        AgentEntry(
            "lcrs_theta_schedule",
            "lcrs",
            "lcrs",
            "LCRS, theta from the coverage S_t (theta_mode='schedule')",
            env={"theta_mode": "schedule"},
        ),
        AgentEntry("lcrs_robust", "lcrs", "lcrs_robust", "LCRS on a belief over the noisy swept flag"),
        AgentEntry("sarsa_s", "lcrs", "sarsa_s", "SARSA, 54 states, no macros"),
        AgentEntry("sarsa_m", "lcrs", "sarsa_m", "SARSA with macros, 27 states (no alpha)"),
        AgentEntry("sarsa", "lcrs", "sarsa", "SARSA, 27 states, no macros"),
        AgentEntry(
            "lcrs_copycombine", "lcrs", "lcrs_copycombine", "LCRS, Step 3 combines into a copy of a primitive rule"
        ),
        AgentEntry("heuristic", "fixed", lambda seed: Heuristic(), "paper's rule: obstacle in front -> left"),
        AgentEntry(
            "random_bounce",
            "fixed",
            lambda seed: RandomBounce(seed=seed),
            "forward, random turn at obstacles",
            acting="its rule; the turns from its own RNG",
        ),
        AgentEntry(
            "random", "fixed", lambda seed: RandomPolicy(seed=seed), "uniform random actions", acting="uniform, own RNG"
        ),
        # revision 1: backtracking past the fringe of the swept area; guessed obstacles a reading clears;
        # Spiral-STC's backtracking to new trees and lattices. ba_star revision 2: robot-wide lanes by default.
        # ba_star 3, spiral_stc 2: backtracking counts only what an unknown point adds of known field.
        # ba_star 4, spiral_stc 3: a move into a visited cell that bumps is walled, not taken for another robot.
        # ba_star 5, spiral_stc 4: every bump walls its move, never tried again; under motion noise a trail that
        # allows for drift, walls that expire, bumps a reading clears, and a plan that starts again.
        AgentEntry(
            "ba_star", "planner", BAStar, "on-line BA*: boustrophedon + backtracking (knows its pose)", revision=5
        ),
        AgentEntry("spiral_stc", "planner", SpiralSTC, "on-line Spiral-STC (knows its pose)", revision=4),
        AgentEntry(
            "dqn",
            "sb3",
            "dqn",
            "Stable-Baselines3 DQN",
            acting="epsilon-greedy on its Q-network, epsilon = 0.04 (its schedule's end; SB3's predict)",
        ),
        AgentEntry("ppo", "sb3", "ppo", "Stable-Baselines3 PPO"),
        AgentEntry("ppo_egocentric", "sb3", "ppo_egocentric", "SB3 PPO, MultiInputPolicy on obs_mode='egocentric'"),
        AgentEntry(
            "sac",
            "sb3",
            "sac",
            "Stable-Baselines3 SAC, continuous steering (action_mode='continuous', obs_mode='features')",
            env={"action_mode": "continuous", "obs_mode": "features"},
        ),
        AgentEntry("ppo_vector", "vector", "features", "CleanRL-style PPO on the vector env, obs_mode='features'"),
        # ppo_vector_egocentric revision 1: the scale-grouped CNN by default (PPOVectorConfig.cnn), chosen by
        # the rule "cnn" on the 10x runs; the network before it is ppo_vector_egocentric_plain.
        AgentEntry(
            "ppo_vector_egocentric",
            "vector",
            "egocentric",
            "CleanRL-style PPO on the vector env, obs_mode='egocentric' (the scale-grouped CNN, cnn='scales')",
            revision=1,
        ),
        AgentEntry(
            "ppo_vector_egocentric_plain",
            "vector",
            "egocentric",
            "CleanRL-style PPO on the vector env, obs_mode='egocentric', the plain CNN (cnn='plain', before 0.5)",
            config={"cnn": "plain"},
        ),
        AgentEntry(
            "ppo_vector_egocentric_2ep",
            "vector",
            "egocentric",
            "CleanRL-style PPO on the vector env, obs_mode='egocentric', 2 update epochs (update_epochs=2): the "
            "candidate default for the trainer's speed (issue 31, the rule 'epochs')",
            config={"update_epochs": 2},
        ),
        AgentEntry(
            "ppo_vector_egocentric_narrow",
            "vector",
            "egocentric",
            "CleanRL-style PPO on the vector env, obs_mode='egocentric', the scale-grouped CNN's second convolution "
            "at 8 channels per scale (scale_channels=8): the candidate default for the trainer's speed (issue 31, "
            "the rule 'narrow')",
            config={"scale_channels": 8},
        ),
    )
}


def entry(name: str) -> AgentEntry:
    try:
        return REGISTRY[name]
    except KeyError:
        raise ValueError(f"unknown agent {name!r}; choose from {', '.join(REGISTRY)}") from None
