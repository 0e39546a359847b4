"""Every registry agent behind one protocol, so that no runner branches on the kind of agent.

:func:`make` builds an :class:`Agent` from a registry name and a seed. Each kind is one subclass: an LCRS variant
learns by episodes (or up to a budget of steps), a deep learner for a budget of env steps, a fixed policy or a
planner does not learn (its "learning" episodes are episodes it plays). Every agent:

* ``learn(env_kwargs, budget=None, episodes=None, curve_every=None)``: its training (or play) on envs made with
  those keywords; returns the episodes it ran;
* ``make_env(**kwargs)`` and ``make_vec(num_envs, **kwargs)``: SweepField-v0 as the agent sees it (a planner's
  pose, a variant's states, a deep learner's observation mode);
* the runner's Policy protocol (``begin_episode``, ``act``, ``observe``), ``act_batch`` where the agent has one,
  and ``seed_actions(seed)``: every random choice it makes when frozen comes from an RNG that this reseeds.

:func:`resolve` is the resolver of the ``sweepfield.agents`` entry point: ``sweep_env.benchmark.evaluate`` takes a
registry name or a saved Stable-Baselines3 model (``*.zip``) through it.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym

import sweep_env
from baselines.experiments.registry import AgentEntry, entry
from sweep_env.runner import EpisodeResult, episode_seed, run_episode

CURVE_EVERY = 100  # steps between the points of a coverage curve (the reproduction's records)


class Agent:
    """A registry entry built with a seed: the protocol of the module docstring. This base plays a fixed policy."""

    learns = False

    def __init__(self, spec: AgentEntry, seed: int, agent_kwargs: dict[str, Any] | None = None) -> None:
        self.spec, self.seed = spec, seed
        self.agent_kwargs = dict(agent_kwargs or {})
        if self.agent_kwargs and not spec.learns:
            raise ValueError(f"{spec.name} takes no agent_kwargs, got {sorted(self.agent_kwargs)}")
        self.name, self.description = spec.name, spec.description
        self.policy: Any = None
        self.steps_trained = 0
        self.obs_mode: str | None = None

    # -------------------------------------------------------------- the envs it acts in
    def make_env(self, **kwargs: Any) -> gym.Env:
        """SweepField-v0 with ``kwargs`` as this agent sees it (its policy built on the first)."""
        env = self._wrap(gym.make(sweep_env.ENV_ID, **self._keywords(kwargs)))
        self._build(env)
        return env

    def _wrap(self, env: gym.Env) -> gym.Env:
        return env

    def make_vec(self, num_envs: int, **kwargs: Any) -> gym.vector.VectorEnv:
        """The native vector env with ``kwargs`` as this agent sees it."""
        return gym.make_vec(sweep_env.ENV_ID, num_envs=num_envs, **self._keywords(kwargs))

    def _keywords(self, kwargs: dict[str, Any]) -> dict[str, Any]:
        kw = {**kwargs, **self.spec.env}
        return kw if self.obs_mode is None else {**kw, "obs_mode": self.obs_mode}

    # -------------------------------------------------------------- learning
    def learn(
        self,
        env_kwargs: dict[str, Any],
        budget: int | None = None,
        episodes: int | None = None,
        curve_every: int | None = CURVE_EVERY,
    ) -> list[EpisodeResult]:
        """A fixed policy does not learn: it plays ``episodes`` episodes (none without), reset seeds from its seed."""
        env = self.make_env(**env_kwargs)
        self._build(env)
        out = [
            run_episode(env, self, seed=episode_seed(self.seed, e), curve_every=curve_every)
            for e in range(episodes or 0)
        ]
        env.close()
        return out

    def _build(self, env: gym.Env) -> None:
        if self.policy is None:
            self.policy = self.spec.target(self.seed)

    def frozen_episodes(
        self, env_kwargs: dict[str, Any], episodes: int, seed: int, curve_every: int | None = CURVE_EVERY
    ) -> list[EpisodeResult]:
        """``episodes`` episodes of the frozen agent: its action RNG seeded ``seed`` once, episode e's reset seed
        ``episode_seed(seed, e)`` (the reproduction's frozen evaluation)."""
        env = self.make_env(**env_kwargs)
        self.seed_actions(seed)
        out = [run_episode(env, self, seed=episode_seed(seed, e), curve_every=curve_every) for e in range(episodes)]
        env.close()
        return out

    # -------------------------------------------------------------- the Policy protocol
    def begin_episode(self, obs: Any) -> None:
        self.policy.begin_episode(obs)

    def act(self, obs: Any) -> int:
        return self.policy.act(obs)

    def observe(self, reward: float, next_obs: Any, terminated: bool, truncated: bool) -> None:
        self.policy.observe(reward, next_obs, terminated, truncated)

    def seed_actions(self, seed: int) -> None:
        """Reseed every RNG its frozen actions draw from (none for a deterministic policy)."""
        if hasattr(self.policy, "seed_actions"):
            self.policy.seed_actions(seed)


class PlannerAgent(Agent):
    """An on-line planner: built with the robot's hardware from the env's configuration, sees its pose."""

    def _wrap(self, env: gym.Env) -> gym.Env:
        from baselines.planners import PoseObservation

        return PoseObservation(env)

    def _build(self, env: gym.Env) -> None:
        if self.policy is None:
            self.policy = self.spec.target.for_config(env.unwrapped.config, seed=self.seed)


class LCRSAgentAdapter(Agent):
    """An LCRS variant: learns by episodes (the paper's protocol) or up to a budget of env steps."""

    learns = True

    def make_env(self, **kwargs: Any) -> gym.Env:
        from lcrs_agent.variants import make_variant_env

        env = make_variant_env(self.spec.target, **self._keywords(kwargs))
        self._build(env)
        return env

    def make_vec(self, num_envs: int, **kwargs: Any) -> gym.vector.VectorEnv:
        raise NotImplementedError(f"{self.name} acts on one env at a time (no act_batch)")

    def _build(self, env: gym.Env) -> None:
        if self.policy is None:
            from lcrs_agent import LCRSAgent
            from lcrs_agent.variants import variant_config

            self.policy = LCRSAgent.for_env(env, variant_config(self.spec.target, **self.agent_kwargs), seed=self.seed)

    def learn(
        self,
        env_kwargs: dict[str, Any],
        budget: int | None = None,
        episodes: int | None = None,
        curve_every: int | None = CURVE_EVERY,
    ) -> list[EpisodeResult]:
        """``episodes`` learning episodes, or (with ``budget``) episodes until ``budget`` env steps are spent."""
        from lcrs_agent import train

        env = self.make_env(**env_kwargs)
        spent = [0]

        def until_budget(rec: Any, _agent: Any) -> bool:
            spent[0] += rec.steps
            return budget is None or spent[0] < budget

        results = train(
            env, self.policy, episodes or 10**9, seed=self.seed, callback=until_budget, curve_every=curve_every
        )
        self.policy.learning = False
        self.steps_trained += spent[0]
        env.close()
        return results

    def frozen_episodes(
        self, env_kwargs: dict[str, Any], episodes: int, seed: int, curve_every: int | None = CURVE_EVERY
    ) -> list[EpisodeResult]:
        """LCRS's own frozen evaluation (``lcrs_agent.evaluate``: its records count macro applications)."""
        from lcrs_agent import evaluate

        env = self.make_env(**env_kwargs)
        out = evaluate(env, self.policy, episodes, seed=seed, curve_every=curve_every)
        env.close()
        return out


class DeepAgent(Agent):
    """A deep learner (Stable-Baselines3's or the package's PPO on the vector env): learns for a budget of steps."""

    learns = True

    def __init__(self, spec: AgentEntry, seed: int, agent_kwargs: dict[str, Any] | None = None) -> None:
        super().__init__(spec, seed, agent_kwargs)
        if spec.kind == "sb3":
            from baselines.sb3 import ENV_KWARGS

            self.obs_mode = ENV_KWARGS.get(spec.target, {}).get("obs_mode")
        else:
            self.obs_mode = spec.target

    def learn(
        self,
        env_kwargs: dict[str, Any],
        budget: int | None = None,
        episodes: int | None = None,
        curve_every: int | None = CURVE_EVERY,
    ) -> list[EpisodeResult]:
        """Train for ``budget`` env steps (``episodes`` does not apply: a deep learner's budget is in steps)."""
        if not budget:
            raise ValueError(f"{self.name} learns for a budget of env steps: give budget")
        if self.spec.kind == "sb3":
            from baselines.sb3 import SB3Agent

            env = gym.make(sweep_env.ENV_ID, **self._keywords(env_kwargs))
            self.policy = SB3Agent(self.spec.target, env, seed=self.seed, curve_every=curve_every, **self.agent_kwargs)
        else:
            from baselines.ppo_vector import PPOVector, PPOVectorConfig

            kwargs = {**env_kwargs, **self.spec.env}
            settings = {**self.spec.config, **self.agent_kwargs}
            config = PPOVectorConfig(obs_mode=self.spec.target, env_kwargs=kwargs, **settings)
            self.policy = PPOVector(config, seed=self.seed)
        results = self.policy.learn(int(budget))
        self.steps_trained = self.policy.num_timesteps
        return results

    @property
    def act_batch(self) -> Any:
        """The learner's own batched act (PPO on the vector env), for evaluating on the native vector env."""
        if not hasattr(self.policy, "act_batch"):
            raise AttributeError("act_batch")
        return self.policy.act_batch


KINDS: dict[str, type[Agent]] = {
    "fixed": Agent,
    "planner": PlannerAgent,
    "lcrs": LCRSAgentAdapter,
    "sb3": DeepAgent,
    "vector": DeepAgent,
}


def make(name: str, seed: int, agent_kwargs: dict[str, Any] | None = None) -> Agent:
    """Registry agent ``name`` built with ``seed`` (a clear error for an unknown name)."""
    spec = entry(name)
    return KINDS[spec.kind](spec, seed, agent_kwargs)


class LoadedModel(Agent):
    """A saved Stable-Baselines3 model (a ``.zip``), ready to act; nothing to learn."""

    def __init__(self, path: Path) -> None:
        from stable_baselines3 import DQN, PPO, SAC

        for cls in (PPO, DQN, SAC):
            try:
                self.model = cls.load(path, device="cpu")
                break
            except Exception:  # noqa: BLE001 - SB3 raises many kinds for a file of another algorithm
                continue
        else:
            raise ValueError(f"{path} is not a Stable-Baselines3 PPO, DQN or SAC model this version can load")
        self.name, self.description = path.stem, f"Stable-Baselines3 {type(self.model).__name__} from {path.name}"
        self.steps_trained = int(self.model.num_timesteps)
        self.policy = None
        space = self.model.observation_space
        self.obs_mode = "egocentric" if isinstance(space, gym.spaces.Dict) else "discrete"
        if isinstance(space, gym.spaces.Box):
            self.obs_mode = "features"
        # its env keywords: none, or continuous steering for a model that acts in a box (SAC)
        self.spec = entry("sac" if isinstance(self.model.action_space, gym.spaces.Box) else "ppo")

    def _build(self, env: gym.Env) -> None:
        pass  # the model is built

    def begin_episode(self, obs: Any) -> None:
        pass

    def act(self, obs: Any) -> Any:
        import numpy as np

        action, _ = self.model.predict(obs if isinstance(obs, dict) else np.asarray(obs), deterministic=False)
        return int(action) if np.ndim(action) == 0 else np.asarray(action, dtype=np.float32)

    def observe(self, reward: float, next_obs: Any, terminated: bool, truncated: bool) -> None:
        pass

    def seed_actions(self, seed: int) -> None:
        from baselines.sb3 import seed_everything

        seed_everything(seed)
        self.model.action_space.seed(seed)


def resolve(spec: str) -> Any:
    """The ``sweepfield.agents`` resolver: for a registry name or a saved SB3 model, a factory of
    ``sweep_env.benchmark.Player`` s (one per seed); None for anything else."""
    from sweep_env.benchmark import Player

    path = Path(spec)
    if spec.endswith(".zip") and path.exists():
        model = LoadedModel(path)
        return lambda seed: Player(model, model.name, model.description, budget=model.steps_trained)
    try:
        e = entry(spec)
    except ValueError:
        return None

    def factory(seed: int) -> Player:
        agent = make(e.name, seed)
        return Player(agent, e.name, e.description, learns=agent.learns, budget=None if agent.learns else 0)

    return factory
