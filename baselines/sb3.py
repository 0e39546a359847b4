"""Stable-Baselines3 DQN and PPO on SweepField-v0's Discrete(54) observation (SB3 one-hot encodes it), and SAC
on continuous steering.

Hyperparameters live in ``HYPERPARAMS`` and nowhere else. They start from
rl-baselines3-zoo's values for CartPole-v1 (a small discrete task) and change
only what this task's size forces (see docs/baselines.md):

* one env instead of 8 (every trial learns in its own fixed field, as LCRS
  does), so PPO's rollout is ``n_steps=1024`` rather than 8 x 32;
* a 64 x 64 network instead of 256 x 256, and fewer gradient steps per DQN
  update (32 per 256 env steps instead of 128) and PPO epochs (4 instead of
  20): the input is a one-hot of 54 states, and the zoo's values cost about
  ten times more CPU per env step at budgets of ~10^6 steps;
* gamma 0.99 for both (the zoo's PPO value is 0.98).

Models are saved with SB3's own ``save`` (a zip). Those zip files contain
pickled Python objects: never load one from a source you do not trust.
"""

from __future__ import annotations

from os import PathLike
from typing import Any

import gymnasium as gym
import numpy as np

from sweep_env.runner import EpisodeResult, TrackEpisodes

HYPERPARAMS: dict[str, dict[str, Any]] = {
    "dqn": {
        "learning_rate": 2.3e-3,
        "batch_size": 64,
        "buffer_size": 100_000,
        "learning_starts": 1000,
        "gamma": 0.99,
        "target_update_interval": 10,
        "train_freq": 256,
        "gradient_steps": 32,
        "exploration_fraction": 0.16,
        "exploration_final_eps": 0.04,
        "policy_kwargs": {"net_arch": [64, 64]},
    },
    # SAC on continuous steering (action_mode="continuous", obs_mode="features"): SB3's defaults (those of the
    # SAC paper) but a 64 x 64 network and a 100k buffer, as DQN's, for the CPU.
    "sac": {
        "learning_rate": 3e-4,
        "buffer_size": 100_000,
        "learning_starts": 1000,
        "batch_size": 256,
        "tau": 0.005,
        "gamma": 0.99,
        "train_freq": 1,
        "gradient_steps": 1,
        "policy_kwargs": {"net_arch": [64, 64]},
    },
    "ppo": {
        "learning_rate": 1e-3,
        "n_steps": 1024,
        "batch_size": 256,
        "n_epochs": 4,
        "gamma": 0.99,
        "gae_lambda": 0.8,
        "clip_range": 0.2,
        "ent_coef": 0.0,
        "policy_kwargs": {"net_arch": [64, 64]},
    },
}
# PPO on obs_mode="egocentric" (maps and features) with SB3's MultiInputPolicy: NatureCNN on the maps,
# the features as they are. The PPO values, with a smaller learning rate for the CNN and a
# CNN output of 128 instead of 256 (CPU cost).
HYPERPARAMS["ppo_egocentric"] = {
    **HYPERPARAMS["ppo"],
    "learning_rate": 3e-4,
    "policy_kwargs": {"net_arch": [64, 64], "features_extractor_kwargs": {"cnn_output_dim": 128}},
}
POLICIES = {"dqn": "MlpPolicy", "ppo": "MlpPolicy", "ppo_egocentric": "MultiInputPolicy", "sac": "MlpPolicy"}
ENV_KWARGS = {
    "ppo_egocentric": {"obs_mode": "egocentric"},
    "sac": {"action_mode": "continuous", "obs_mode": "features"},
}
"""What an algorithm needs of SweepField-v0 beyond the run's keywords."""


def _algo(name: str):
    import torch
    from stable_baselines3 import DQN, PPO, SAC

    torch.set_num_threads(1)
    try:
        return {"dqn": DQN, "ppo": PPO, "ppo_egocentric": PPO, "sac": SAC}[name]
    except KeyError:
        raise ValueError(f"algo must be one of {', '.join(POLICIES)}, got {name!r}") from None


class SB3Agent:
    """An SB3 model behind the runner's Policy protocol.

    ``learn`` trains through SB3's own loop and returns the episodes it ran
    (the learning curve); ``act`` serves frozen evaluation through
    :func:`lcrs_agent.run_episode`. ``deterministic=False`` (default) samples
    actions as in training: a greedy reactive policy can loop for ever in a
    fixed field.
    """

    def __init__(
        self,
        algo: str,
        env: gym.Env,
        seed: int = 0,
        deterministic: bool = False,
        curve_every: int | None = None,
        **overrides: Any,
    ) -> None:
        cls = _algo(algo)
        self.algo = algo
        self.env = TrackEpisodes(env, curve_every)
        params = {**HYPERPARAMS[algo], **overrides}
        self.model = cls(POLICIES[algo], self.env, seed=seed, device="cpu", verbose=0, **params)
        # A logger with no outputs: SB3's default one makes an empty SB3-<time> folder in /tmp per model.
        from stable_baselines3.common.logger import Logger

        self.model.set_logger(Logger(folder=None, output_formats=[]))
        self.deterministic = deterministic

    def learn(self, total_timesteps: int) -> list[EpisodeResult]:
        """Train for ``total_timesteps`` env steps; return every episode completed meanwhile.

        SB3 stops at the first whole rollout at or past the budget: PPO may run
        up to ``n_steps - 1`` steps more; ``model.num_timesteps`` says how many.
        """
        if not (isinstance(total_timesteps, int) and total_timesteps >= 1):
            raise ValueError(f"total_timesteps must be an integer >= 1, got {total_timesteps!r}")
        start = len(self.env.results)
        self.model.learn(total_timesteps=total_timesteps, reset_num_timesteps=False)
        return self.env.results[start:]

    def begin_episode(self, obs: int) -> None:
        pass

    def act(self, obs: Any) -> Any:
        """The model's action for ``obs``: an int, or a (forward, turn) float32 pair under continuous steering."""
        action, _ = self.model.predict(
            obs if isinstance(obs, dict) else np.asarray(obs), deterministic=self.deterministic
        )
        return int(action) if np.ndim(action) == 0 else np.asarray(action, dtype=np.float32)

    def observe(self, reward: float, next_obs: int, terminated: bool, truncated: bool) -> None:
        pass

    @property
    def num_timesteps(self) -> int:
        """Env steps trained so far."""
        return int(self.model.num_timesteps)

    def seed_actions(self, seed: int) -> None:
        """Seed the RNGs ``act`` draws from: SB3's ``predict`` uses the global ones (numpy for DQN's epsilon,
        torch for PPO's sampling) and, for DQN's random actions, the action space's own."""
        seed_everything(seed)
        self.model.action_space.seed(seed)

    def save(self, path: str | PathLike[str]) -> None:
        """SB3's own zip format (holds pickles: load only files you trust)."""
        self.model.save(path)


def seed_everything(seed: int) -> None:
    """Seed the global RNGs SB3's ``predict`` draws from (numpy for DQN's epsilon, torch for PPO)."""
    from stable_baselines3.common.utils import set_random_seed

    set_random_seed(seed)


def _vec_env_base() -> type:
    from stable_baselines3.common.vec_env import VecEnv

    return VecEnv


class SB3VecEnv(_vec_env_base()):
    """The native ``SweepFieldVectorEnv`` as a Stable-Baselines3 ``VecEnv``, keeping its NumPy batching.

    ``SB3VecEnv(gym.make_vec("SweepField-v0", num_envs=16, autoreset_mode=AutoresetMode.SAME_STEP))``, or
    ``SB3VecEnv.make("SweepField-v0", 16, **keywords)``. SB3 wants a done env reset in the same step with its
    last observation in ``infos[i]["terminal_observation"]``, which the vector env's SAME_STEP mode gives.
    Each env's info holds the env's info values as plain numbers, and ``TimeLimit.truncated``.
    """

    def __init__(self, envs: Any) -> None:
        from gymnasium.vector import AutoresetMode

        self.envs = envs
        base = envs.unwrapped
        if getattr(base, "autoreset_mode", None) != AutoresetMode.SAME_STEP:
            raise ValueError(
                "SB3VecEnv needs the vector env made with autoreset_mode=AutoresetMode.SAME_STEP "
                "(or use SB3VecEnv.make): SB3 resets a done env in the same step"
            )
        super().__init__(envs.num_envs, envs.single_observation_space, envs.single_action_space)
        self.render_mode = base.render_mode
        self._actions: np.ndarray | None = None

    @classmethod
    def make(cls, env_id: str, num_envs: int, **kwargs: Any) -> SB3VecEnv:
        from gymnasium.vector import AutoresetMode

        return cls(gym.make_vec(env_id, num_envs=num_envs, autoreset_mode=AutoresetMode.SAME_STEP, **kwargs))

    def reset(self) -> Any:
        seeds = self._seeds if any(s is not None for s in self._seeds) else None
        obs, info = self.envs.reset(seed=seeds, options=self._vector_options())
        self._reset_seeds()
        self._reset_options()
        self.reset_infos = self._per_env(info, None)
        return obs

    def _vector_options(self) -> dict[str, Any] | None:
        """SB3's per-env reset options (``set_options``) as the vector env's: one dict for all when they agree,
        else ``{"layout_seed": [one per env, None where not asked]}``, its only per-env option."""
        opts = [o or {} for o in self._options]
        if not any(opts):
            return None
        if all(o == opts[0] for o in opts):
            return opts[0]
        keys = set().union(*opts)
        if keys != {"layout_seed"}:
            raise ValueError(
                f"SB3VecEnv: reset options that differ between envs can only be layout_seed, got keys {sorted(keys)}"
            )
        return {"layout_seed": [o.get("layout_seed") for o in opts]}

    def step_async(self, actions: np.ndarray) -> None:
        if isinstance(self.action_space, gym.spaces.Box):  # continuous steering: (forward, turn) per env
            self._actions = np.asarray(actions, dtype=np.float32).reshape(self.num_envs, -1)
        else:
            self._actions = np.asarray(actions, dtype=np.int64).reshape(self.num_envs)

    def step_wait(self) -> Any:
        obs, rewards, terminated, truncated, info = self.envs.step(self._actions)
        dones = terminated | truncated
        infos = self._per_env(info, dones)
        for i, d in enumerate(infos):
            d["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
        done = np.flatnonzero(dones)
        if len(done):
            fresh = self._per_env(info, None)  # the reset envs' first infos
            for i in done:
                infos[i]["terminal_observation"] = info["final_obs"][i]
                self.reset_infos[i] = fresh[i]
        return obs, rewards.astype(np.float32), dones, infos

    def _per_env(self, info: dict[str, Any], dones: np.ndarray | None) -> list[dict[str, Any]]:
        """One info dict per env: at a done env, its final info (the episode's last step)."""
        out = []
        final = info.get("final_info", {})
        for i in range(self.num_envs):
            src = final if dones is not None and dones[i] else info
            d = {}
            for k, v in src.items():
                if not k.startswith("_") and isinstance(v, np.ndarray) and k != "final_obs":
                    x = v[i]
                    d[k] = x.item() if isinstance(x, np.generic) else x
            out.append(d)
        return out

    def close(self) -> None:
        self.envs.close()

    def get_images(self) -> list[np.ndarray | None]:
        return list(self.envs.call("render"))

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        values = self.envs.get_attr(attr_name)
        return [values[i] for i in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        values = list(self.envs.get_attr(attr_name))
        for i in self._get_indices(indices):
            values[i] = value
        self.envs.set_attr(attr_name, values)

    def env_method(self, method_name: str, *method_args: Any, indices: Any = None, **method_kwargs: Any) -> list:
        """Call method ``method_name`` of the sub-envs ``indices`` (DummyVecEnv's rule: an attribute that is not
        a method is an error)."""
        methods = self.envs.get_attr(method_name)
        out = []
        for i in self._get_indices(indices):
            if not callable(methods[i]):
                raise AttributeError(f"env_method: {method_name!r} is not a method of the sub-envs (use get_attr)")
            out.append(methods[i](*method_args, **method_kwargs))
        return out

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]  # the native env has no sub-env wrappers
