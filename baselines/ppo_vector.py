"""PPO on the native vector env (``gym.make_vec("SweepField-v0", N)``), CleanRL style: one file, top to bottom.

The reference deep-RL trainer of the package. It follows CleanRL's ``ppo.py`` (Huang et al., "The 37
implementation details of PPO"): N envs step together, a rollout of ``num_steps`` steps per env, GAE(lambda)
advantages, ``update_epochs`` epochs of clipped-surrogate minibatch updates, a linearly annealed learning rate,
normalised advantages, a clipped gradient norm. Two observation modes:

* ``features``: the 7 numbers of ``obs_mode="features"`` into two 64-64 tanh MLPs (actor, critic);
* ``egocentric``: the maps of ``obs_mode="egocentric"`` through a small CNN (``cnn``: per scale by default, or
  plain), joined with the features, then the same heads.

Autoreset. The vector env runs in ``AutoresetMode.NEXT_STEP``: after a step that ends an episode in env i,
the next step of env i returns that env's reset observation and ignores the action. That step is not a
transition, so it is masked out of the loss (``valid``), and the GAE recursion stops at the episode's end
(``1 - done``). A truncated episode is bootstrapped with the value of its last observation, which NEXT_STEP
returns as the step's observation; a terminated one (80 % coverage) is not.

Models are saved with ``torch.save`` of plain data (a state dict, the config, the env keywords) and loaded
with ``weights_only=True``, so loading runs no pickled code. Saves are atomic.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import sys
import time
from collections.abc import Iterator
from dataclasses import asdict, dataclass, field
from os import PathLike
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from gymnasium.vector import AutoresetMode
from torch import nn

import sweep_env
from sweep_env.config import check_choice, check_int, check_real
from sweep_env.files import write_bytes
from sweep_env.observations import EGO_SCALES
from sweep_env.runner import EpisodeResult

OBS_MODES = ("features", "egocentric")
CNNS = ("auto", "scales", "plain")
DEVICES = ("auto", "cpu", "cuda")
FORMAT = "sweepfield-ppo-vector"
VERSION = 1
SCALE_CHANNELS = 16
"""The scale-grouped CNN's second convolution's channels per scale by default (``PPOVectorConfig.scale_channels``)."""
INIT_THREADS = 2
"""torch threads the initial weights are drawn on. Orthogonal init's QR rounds differently on 1 and 2 threads
(MKL), so the weights followed the process's count: a ``torch.set_num_threads(1)`` before (or an SB3 run earlier
in the same worker) gave other weights. Fixed at the count this package's results were made with (torch's
default on their 2-core machines); the weights are still those of one CPU kind and MKL build."""


@dataclass(frozen=True)
class PPOVectorConfig:
    """Hyperparameters (CleanRL's classic-control defaults unless noted), validated at construction."""

    obs_mode: str = "features"
    num_envs: int = 16
    num_steps: int = 128
    """Rollout length per env: a batch of ``num_envs * num_steps`` steps per update."""
    learning_rate: float = 2.5e-4
    anneal_lr: bool = True
    gamma: float = 0.99
    gae_lambda: float = 0.95
    num_minibatches: int = 4
    update_epochs: int = 4
    clip_coef: float = 0.2
    ent_coef: float = 0.01
    vf_coef: float = 0.5
    max_grad_norm: float = 0.5
    hidden: int = 64
    cnn: str = "auto"
    """The egocentric maps' encoder. ``"scales"`` (what ``"auto"``, the default, means for the maps): each
    scale's channels through one small CNN of their own (4x4 patches, then a 3x3 convolution; the same weights
    for every scale, as one batch), the scales then merged by a linear layer: the scale-grouped design of
    Jonnarth et al.'s rl-cpp, sized for a CPU: 1.3-1.6x the trainer's env-steps/s on one torch thread, 1.7-2.6x
    on two (docs/design.md), and it learns as well as ``"plain"`` on the 10x run (the rule "cnn",
    docs/REPRODUCTION.md). ``"plain"``: two 3x3 stride-2 convolutions over all 9 channels (CleanRL's Atari
    encoder made small; the default before 0.5). :attr:`encoder` is the network ``"auto"`` stands for; a saved
    model records that, so a later default does not change it."""
    scale_channels: int = SCALE_CHANNELS
    """The channels of the scale-grouped CNN's second convolution (``cnn="scales"``), per scale: the merge layer
    takes 3 x 16 x this many inputs. 16 by default. 8 (``ppo_vector_egocentric_narrow``, 1.24x the trainer's rate)
    did not learn as well by the rule "narrow" (docs/REPRODUCTION.md)."""
    device: str = "cpu"
    """Where the network runs: ``"cpu"`` (default), ``"auto"`` (CUDA where present, else the CPU) or ``"cuda"``
    (an error without it). Rollout buffers, GAE and the sampling generator stay on the CPU. Bit-identical
    training holds on one machine and the CPU; on CUDA, rounding and nondeterministic kernels make runs
    differ. :meth:`PPOVector.load` takes a ``device`` of its own."""
    threads: int = 1
    """torch threads while ``learn`` and ``act_batch`` run (the process's count is restored after them). One by
    default: the reproduction runs one trainer per core, and on a busy core torch's extra threads cost more
    than they give (measured: 9x slower egocentric updates with 2 threads on 2 loaded cores). A single trainer
    on an idle 2-core machine may set 2 (the egocentric default CNN's rate 1.59x and 0.94x in two idle runs of
    ``benchmarks/train_throughput.py``). The count is part of the training: with the scale-grouped CNN, runs on
    1 and 2 threads gave equal weights after 4 096 steps and different weights after 8 192 (oneDNN's reduction
    for the first convolution's weight gradient, and MKL's products at some batch sizes, 5 and 7 rows among them,
    round differently on two threads). The initial weights do not depend on it (:data:`INIT_THREADS`)."""
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    """SweepField-v0 keywords of the training envs (``obs_mode`` is set from the mode above)."""

    def __post_init__(self) -> None:
        check_choice("obs_mode", self.obs_mode, OBS_MODES)
        check_int("num_envs", self.num_envs, 1, 4096)
        check_int("num_steps", self.num_steps, 1, 100_000)
        check_real("learning_rate", self.learning_rate, 0.0, 1.0, lo_open=True)
        check_real("gamma", self.gamma, 0.0, 1.0)
        check_real("gae_lambda", self.gae_lambda, 0.0, 1.0)
        check_int("num_minibatches", self.num_minibatches, 1, self.num_envs * self.num_steps)
        check_int("update_epochs", self.update_epochs, 1, 1000)
        check_real("clip_coef", self.clip_coef, 0.0, 10.0, lo_open=True)
        check_real("ent_coef", self.ent_coef, 0.0, 10.0)
        check_real("vf_coef", self.vf_coef, 0.0, 10.0)
        check_real("max_grad_norm", self.max_grad_norm, 0.0, 1e6, lo_open=True)
        check_int("hidden", self.hidden, 1, 4096)
        check_choice("cnn", self.cnn, CNNS)
        check_int("scale_channels", self.scale_channels, 1, 256)
        check_choice("device", self.device, DEVICES)
        if self.cnn == "scales" and self.obs_mode != "egocentric":
            raise ValueError(f"cnn={self.cnn!r} encodes the egocentric maps: it needs obs_mode='egocentric'")
        if self.scale_channels != SCALE_CHANNELS and self.encoder != "scales":
            raise ValueError(
                f"scale_channels={self.scale_channels} sizes the scale-grouped CNN: it needs obs_mode='egocentric' "
                f"with cnn 'auto' or 'scales' (here obs_mode={self.obs_mode!r}, cnn={self.cnn!r})"
            )
        if self.device == "cuda" and not torch.cuda.is_available():
            raise ValueError("device='cuda' but torch finds no CUDA device here; use device='auto' or 'cpu'")
        check_int("threads", self.threads, 1, 1024)
        if not isinstance(self.anneal_lr, bool):
            raise ValueError(f"anneal_lr must be a bool, got {self.anneal_lr!r}")
        if "obs_mode" in self.env_kwargs and self.env_kwargs["obs_mode"] != self.obs_mode:
            raise ValueError(f"env_kwargs['obs_mode'] must match obs_mode={self.obs_mode!r} (or be left out)")
        if self.env_kwargs.get("action_mode", "discrete") != "discrete":
            raise ValueError(
                "env_kwargs['action_mode'] must be 'discrete' (or be left out): PPOVector's policy is categorical "
                "over Discrete(3); for action_mode='continuous' use a continuous-action learner such as sac"
            )
        mode = self.env_kwargs.get("autoreset_mode", AutoresetMode.NEXT_STEP)
        if mode not in (AutoresetMode.NEXT_STEP, AutoresetMode.NEXT_STEP.value):
            raise ValueError(
                f"env_kwargs['autoreset_mode'] must be AutoresetMode.NEXT_STEP (or be left out), got {mode!r}: "
                "the trainer masks NEXT_STEP's reset steps and bootstraps a truncation from the episode's last "
                "observation, which SAME_STEP replaces with the reset one"
            )

    @property
    def encoder(self) -> str:
        """The maps' encoder ``cnn`` names: ``"auto"`` is ``"scales"`` on the maps (``"plain"``, unused, for the
        features)."""
        if self.cnn != "auto":
            return self.cnn
        return "scales" if self.obs_mode == "egocentric" else "plain"

    def resolved(self) -> dict[str, Any]:
        """The fields as a dict with ``cnn`` as the network it stands for (:attr:`encoder`, not ``"auto"``): what
        a saved model records, and what tells two configs' networks and training apart."""
        return {**asdict(self), "cnn": self.encoder}

    @property
    def batch_size(self) -> int:
        return self.num_envs * self.num_steps

    @property
    def minibatch_size(self) -> int:
        return self.batch_size // self.num_minibatches

    def env(self) -> dict[str, Any]:
        """The env keywords with this mode's ``obs_mode``."""
        return {**self.env_kwargs, "obs_mode": self.obs_mode}


def _layer(layer: nn.Module, std: float = float(np.sqrt(2)), bias: float = 0.0) -> nn.Module:
    """Orthogonal weights, constant bias (CleanRL's ``layer_init``)."""
    nn.init.orthogonal_(layer.weight, std)
    nn.init.constant_(layer.bias, bias)
    return layer


class ActorCritic(nn.Module):
    """An encoder of the observation, then an actor MLP (3 logits) and a critic MLP (one value)."""

    def __init__(
        self, obs_space: gym.Space, hidden: int = 64, cnn: str = "scales", scale_channels: int = SCALE_CHANNELS
    ) -> None:
        super().__init__()
        if isinstance(obs_space, gym.spaces.Dict):  # egocentric: maps (C, H, W) uint8 and the features
            c, h, w = obs_space["maps"].shape
            self.cnn = ScaleEncoder(c, h, w, scale_channels) if cnn == "scales" else _plain_encoder(c, h, w)
            width = 128 + obs_space["features"].shape[0]
        else:
            self.cnn = None
            width = obs_space.shape[0]

        def mlp(out: int, std: float) -> nn.Sequential:
            return nn.Sequential(
                _layer(nn.Linear(width, hidden)),
                nn.Tanh(),
                _layer(nn.Linear(hidden, hidden)),
                nn.Tanh(),
                _layer(nn.Linear(hidden, out), std=std),
            )

        self.actor = mlp(3, 0.01)
        self.critic = mlp(1, 1.0)

    def encode(self, obs: Any, scaled: bool = False) -> torch.Tensor:
        """The heads' input. ``scaled``: the maps are already float32 in [0, 1] (``maps / 255``), not uint8."""
        if self.cnn is None:
            return obs
        maps = obs["maps"] if scaled else _scaled(obs["maps"])
        return torch.cat([self.cnn(maps), obs["features"]], dim=1)

    def value(self, obs: Any, scaled: bool = False) -> torch.Tensor:
        return self.critic(self.encode(obs, scaled)).squeeze(-1)

    def logits_value(self, obs: Any, scaled: bool = False) -> tuple[torch.Tensor, torch.Tensor]:
        z = self.encode(obs, scaled)
        return self.actor(z), self.critic(z).squeeze(-1)


def _scaled(maps: torch.Tensor, out: torch.Tensor | None = None) -> torch.Tensor:
    """The uint8 maps divided by 255, in [0, 1] (in place on the float copy: the same values as ``maps / 255``),
    into the first rows of ``out`` when given."""
    if out is None:
        return maps.to(torch.float32).div_(255.0)
    return out[: len(maps)].copy_(maps).div_(255.0)


def _plain_encoder(c: int, h: int, w: int) -> nn.Sequential:
    """Two 3x3 stride-2 convolutions over all channels, then 128 units (``cnn="plain"``)."""
    net = nn.Sequential(
        _layer(nn.Conv2d(c, 16, 3, stride=2)),
        nn.ReLU(),
        _layer(nn.Conv2d(16, 32, 3, stride=2)),
        nn.ReLU(),
        nn.Flatten(),
    )
    with torch.no_grad():
        n = net(torch.zeros(1, c, h, w)).shape[1]
    net.append(_layer(nn.Linear(n, 128)))
    net.append(nn.ReLU())
    return net


class ScaleEncoder(nn.Module):
    """``cnn="scales"``: the maps as one image per scale (its swept, obstacle and unknown channels), all scales
    through one small CNN as a batch (``channels`` in its second convolution), then merged by a linear layer into
    128 units."""

    def __init__(self, c: int, h: int, w: int, channels: int = SCALE_CHANNELS) -> None:
        super().__init__()
        self.scales = len(EGO_SCALES)
        if c % self.scales:
            raise ValueError(f"maps of {c} channels do not split into {self.scales} scales")
        self.per = c // self.scales
        self.conv = nn.Sequential(
            _layer(nn.Conv2d(self.per, 8, 4, stride=4)),
            nn.ReLU(),
            _layer(nn.Conv2d(8, channels, 3, stride=2)),
            nn.ReLU(),
        )
        with torch.no_grad():
            n = self.conv(torch.zeros(1, self.per, h, w)).numel()
        self.merge = nn.Sequential(_layer(nn.Linear(self.scales * n, 128)), nn.ReLU())

    def forward(self, maps: torch.Tensor) -> torch.Tensor:
        b, _, h, w = maps.shape
        z = self.conv(maps.reshape(b * self.scales, self.per, h, w))  # scale-major channels: one image per scale
        return self.merge(z.reshape(b, -1))


def _tensor(obs: Any, device: torch.device) -> Any:
    """An observation batch (array or dict of arrays) as tensors on ``device`` (without copying on the CPU)."""
    if isinstance(obs, dict):
        return {k: torch.from_numpy(np.ascontiguousarray(v)).to(device) for k, v in obs.items()}
    return torch.from_numpy(np.ascontiguousarray(obs, dtype=np.float32)).to(device)


def _cuda() -> bool:
    return torch.cuda.is_available()


def _sample(logits: torch.Tensor, gen: torch.Generator) -> torch.Tensor:
    """One action per row from Categorical(logits), drawn from ``gen`` (reproducible, global RNG untouched)."""
    return torch.multinomial(torch.softmax(logits, dim=-1), 1, generator=gen).squeeze(-1)


@dataclass
class Timing:
    """Where a ``learn`` call spent its time (seconds)."""

    env: float = 0.0
    forward: float = 0.0
    """Rollout forward passes (action sampling and values)."""
    update: float = 0.0
    """GAE and the gradient updates."""


def gae(
    rewards: torch.Tensor, values: torch.Tensor, dones: torch.Tensor, terms: torch.Tensor, cfg: PPOVectorConfig
) -> torch.Tensor:
    """GAE(lambda) advantages of a (T, N) rollout; ``values`` has T + 1 rows (the last: after the rollout).

    delta_t = r_t + gamma V(s_{t+1}) (1 - term_t) - V(s_t);  A_t = delta_t + gamma lambda (1 - done_t) A_{t+1}.
    A truncated step (done, not term) bootstraps from V(s_{t+1}), its episode's last observation under
    NEXT_STEP autoreset; the recursion never crosses an episode's end.
    """
    adv = torch.zeros_like(rewards)
    last = torch.zeros(rewards.shape[1])
    for t in reversed(range(rewards.shape[0])):
        delta = rewards[t] + cfg.gamma * values[t + 1] * (1.0 - terms[t]) - values[t]
        last = delta + cfg.gamma * cfg.gae_lambda * (1.0 - dones[t]) * last
        adv[t] = last
    return adv


class PPOVector:
    """PPO on ``gym.make_vec(env_id, num_envs)``; ``learn`` trains, ``act`` serves the runner's Policy protocol.

    ``act`` samples from the policy (``deterministic=False``, as SB3Agent): a greedy reactive policy can loop
    for ever in a fixed field. Same seed, same config: the same training, bit for bit, on one thread.

    The process's torch state is left as it was: the initial weights come from a forked RNG seeded with
    ``seed`` (on :data:`INIT_THREADS` threads), the sampling and shuffling from the agent's own generator, and
    the thread count is set to ``config.threads`` only while ``learn`` and ``act_batch`` run.
    """

    def __init__(
        self,
        config: PPOVectorConfig | None = None,
        seed: int = 0,
        env_id: str = sweep_env.ENV_ID,
        deterministic: bool = False,
        progress: bool = False,
    ) -> None:
        self.config = cfg = config or PPOVectorConfig()
        self.seed = check_int("seed", seed, 0, 2**63 - 1)
        self.env_id = env_id
        self.deterministic = deterministic
        self.progress = progress
        self.envs = gym.make_vec(env_id, num_envs=cfg.num_envs, **cfg.env())
        # The initial weights, without touching the global RNG, on INIT_THREADS whatever the process's count.
        with torch.random.fork_rng(devices=[]), _threads(INIT_THREADS):
            torch.manual_seed(seed)
            self.net = ActorCritic(self.envs.single_observation_space, cfg.hidden, cfg.encoder, cfg.scale_channels)
        self.device = torch.device("cuda" if cfg.device == "cuda" or (cfg.device == "auto" and _cuda()) else "cpu")
        self.net.to(self.device)
        self.optimizer = torch.optim.Adam(self.net.parameters(), lr=cfg.learning_rate, eps=1e-5)
        self.gen = torch.Generator().manual_seed(seed)
        self._act_scratch = _Scratch(self.envs.single_observation_space, 1, 0, self.device)
        self.num_timesteps = 0
        self.timing = Timing()
        self._obs: Any = None
        self.episode_ends: list[int] = []
        """The env steps (over all envs) trained when each episode that ``learn`` returned ended."""
        self.last_valid: np.ndarray | None = None
        """The last rollout's (T, N) mask of real transitions (False: a NEXT_STEP reset step)."""

    # ------------------------------------------------------------------ training
    def learn(self, total_timesteps: int) -> list[EpisodeResult]:
        """Train for at least ``total_timesteps`` env steps (whole rollouts); return the episodes finished.

        The episodes carry steps, return, end and final coverage (the coverage marks and motion
        metrics of :class:`EpisodeResult` are left empty: tracking them per env would halve the speed).
        """
        check_int("total_timesteps", total_timesteps, 1)
        with _threads(self.config.threads):
            return self._learn(total_timesteps)

    def _learn(self, total_timesteps: int) -> list[EpisodeResult]:
        cfg, envs, net = self.config, self.envs, self.net
        n, t_len = cfg.num_envs, cfg.num_steps
        updates = -(-total_timesteps // cfg.batch_size)
        if self._obs is None:
            # One independent seed per env (seed + i would make seeds 0, 1, 2 share most of their envs' streams);
            # a loaded model's envs from (seed, steps trained), so a resumed run does not replay its first envs.
            entropy = self.seed if self.num_timesteps == 0 else [self.seed, self.num_timesteps]
            env_seeds = np.random.SeedSequence(entropy).generate_state(n, dtype=np.uint64) % 2**62
            self._obs, _ = envs.reset(seed=[int(x) for x in env_seeds])
            self._autoreset = np.zeros(n, dtype=bool)  # env i's next step is a reset step
            self._ep_steps = np.zeros(n, dtype=np.int64)
            self._ep_ret = np.zeros(n)
        obs_buf = _buffers(envs.single_observation_space, t_len, n)
        flat_obs = _flat(obs_buf)
        scratch = _Scratch(envs.single_observation_space, n, -(-cfg.batch_size // cfg.num_minibatches), self.device)
        actions = np.zeros((t_len, n), dtype=np.int64)
        logprobs = torch.zeros(t_len, n)
        rewards = np.zeros((t_len, n), dtype=np.float32)
        dones = np.zeros((t_len, n), dtype=np.float32)  # the step ended an episode
        terms = np.zeros((t_len, n), dtype=np.float32)  # ... by reaching the goal (no bootstrap)
        valid = np.zeros((t_len, n), dtype=bool)  # a real transition (not a NEXT_STEP reset step)
        values = torch.zeros(t_len + 1, n)
        episodes: list[EpisodeResult] = []
        timing = self.timing
        t_start = time.perf_counter()
        for update in range(updates):
            if cfg.anneal_lr:
                frac = 1.0 - update / updates
                self.optimizer.param_groups[0]["lr"] = frac * cfg.learning_rate
            # ---- rollout
            for t in range(t_len):
                t0 = time.perf_counter()
                _store(obs_buf, t, self._obs)
                with torch.no_grad():
                    logits, v = net.logits_value(scratch.net_input(self._obs, self.device), scaled=True)
                    logits, v = logits.cpu(), v.cpu()
                    a = _sample(logits, self.gen)
                    logprobs[t] = torch.log_softmax(logits, -1).gather(1, a[:, None]).squeeze(1)
                values[t] = v
                actions[t] = a.numpy()
                t1 = time.perf_counter()
                self._obs, r, term, trunc, info = envs.step(actions[t])
                t2 = time.perf_counter()
                timing.forward += t1 - t0
                timing.env += t2 - t1
                valid[t] = ~self._autoreset
                done = term | trunc
                rewards[t], dones[t], terms[t] = r, done, term
                self._ep_steps += valid[t]
                self._ep_ret += r
                for i in np.flatnonzero(done):
                    self.episode_ends.append(self.num_timesteps + (t + 1) * n)
                    episodes.append(
                        _episode(self._ep_steps[i], self._ep_ret[i], term[i], trunc[i], info["coverage"][i])
                    )
                self._ep_steps[done] = 0
                self._ep_ret[done] = 0.0
                self._autoreset = done
            t0 = time.perf_counter()
            with torch.no_grad():
                values[t_len] = net.value(scratch.net_input(self._obs, self.device), scaled=True).cpu()
            adv = gae(torch.from_numpy(rewards), values, torch.from_numpy(dones), torch.from_numpy(terms), cfg)
            returns = adv + values[:t_len]
            # ---- the clipped-surrogate updates, over the valid transitions only
            self.last_valid = valid.copy()
            keep = torch.from_numpy(valid.reshape(-1))
            rows = torch.nonzero(keep).squeeze(1)  # the kept rows of flat_obs, read per minibatch (no compacted copy)
            b_act = torch.from_numpy(actions.reshape(-1))[keep]
            b_logp, b_adv = logprobs.reshape(-1)[keep], adv.reshape(-1)[keep]
            b_ret, b_val = returns.reshape(-1)[keep], values[:t_len].reshape(-1)[keep]
            size = int(keep.sum())
            for _ in range(cfg.update_epochs):
                order = torch.randperm(size, generator=self.gen)
                for idx in torch.tensor_split(order, cfg.num_minibatches):  # num_minibatches of equal size (+-1)
                    mb = (b_act[idx], b_logp[idx], b_adv[idx], b_ret[idx], b_val[idx])
                    obs_mb = scratch.minibatch(flat_obs, rows[idx], self.device)
                    self._update(obs_mb, *(x.to(self.device) for x in mb))
            timing.update += time.perf_counter() - t0
            self.num_timesteps += cfg.batch_size
            if self.progress and (update + 1) % max(1, updates // 20) == 0:
                recent = [e.steps for e in episodes[-20:] if e.terminated]
                rate = (update + 1) * cfg.batch_size / (time.perf_counter() - t_start)
                mean = f"{np.mean(recent):.0f}" if recent else "-"
                print(
                    f"ppo_vector {self.num_timesteps:>9} steps  {rate:>7.0f} steps/s  "
                    f"episodes {len(episodes):>5}  recent steps to goal {mean}",
                    file=sys.stderr,
                )
        return episodes

    def _update(self, obs: Any, act, old_logp, adv, ret, old_val) -> None:
        """One minibatch step of PPO's loss: clipped surrogate + vf_coef x value loss - ent_coef x entropy."""
        cfg = self.config
        logits, v = self.net.logits_value(obs, scaled=True)
        logp_all = torch.log_softmax(logits, -1)
        logp = logp_all.gather(1, act[:, None]).squeeze(1)
        entropy = -(logp_all.exp() * logp_all).sum(-1).mean()
        ratio = (logp - old_logp).exp()
        adv = (adv - adv.mean()) / (adv.std(unbiased=False) + 1e-8)
        pg_loss = torch.max(-adv * ratio, -adv * ratio.clamp(1 - cfg.clip_coef, 1 + cfg.clip_coef)).mean()
        v_clipped = old_val + (v - old_val).clamp(-cfg.clip_coef, cfg.clip_coef)
        v_loss = 0.5 * torch.max((v - ret) ** 2, (v_clipped - ret) ** 2).mean()
        loss = pg_loss - cfg.ent_coef * entropy + cfg.vf_coef * v_loss
        self.optimizer.zero_grad()
        loss.backward()
        nn.utils.clip_grad_norm_(self.net.parameters(), cfg.max_grad_norm)
        self.optimizer.step()

    # ------------------------------------------------------------------ the runner's Policy protocol
    def begin_episode(self, obs: Any) -> None:
        pass

    def act(self, obs: Any) -> int:
        """The action in one env's observation (a features array or an egocentric dict)."""
        batch = {k: np.asarray(v)[None] for k, v in obs.items()} if isinstance(obs, dict) else np.asarray(obs)[None]
        return int(self.act_batch(batch)[0])

    def seed_actions(self, seed: int) -> None:
        """Seed the generator ``act`` samples from (it also shuffles minibatches while training)."""
        self.gen.manual_seed(seed)

    def act_batch(self, obs: Any) -> np.ndarray:
        """One action per env of a vector env's observation batch."""
        with torch.no_grad(), _threads(self.config.threads):
            x = self._act_scratch.net_input(obs, self.device)
            logits = self.net.actor(self.net.encode(x, scaled=True)).cpu()
            # Sampled on the same threads: after the count is restored, torch's first parallel op pays for the
            # pool's change (63 % of an evaluation's time, profiled). The draws do not depend on the count.
            return (logits.argmax(-1) if self.deterministic else _sample(logits, self.gen)).numpy()

    def observe(self, reward: float, next_obs: Any, terminated: bool, truncated: bool) -> None:
        pass

    # ------------------------------------------------------------------ files
    def save(self, path: str | PathLike[str]) -> None:
        """Write the model atomically: the weights, the optimizer's state, the config and the steps trained (plain
        data only).

        What resuming means: ``load`` then ``learn`` continues from these weights, optimizer moments and step
        count, and anneals its learning rate afresh over its own budget (as a second ``learn`` call does). It
        does not continue the envs: the episodes in progress at the save are dropped, the envs start new ones
        with seeds from (seed, steps trained), and the sampling generator is reseeded from the same pair. A
        resumed run is therefore reproducible, but not bit-identical to one that was never interrupted.
        """
        try:
            config = json.dumps(self.config.resolved())  # the network, not "auto"
        except TypeError as err:
            raise ValueError(f"cannot save: the config's env_kwargs must be plain JSON values ({err})") from None
        buf = io.BytesIO()
        torch.save(
            {
                "format": FORMAT,
                "version": VERSION,
                "config": config,
                "env_id": self.env_id,
                "seed": self.seed,
                "num_timesteps": self.num_timesteps,
                "state_dict": self.net.state_dict(),
                "optimizer": self.optimizer.state_dict(),
            },
            buf,
        )
        write_bytes(path, buf.getvalue())

    @classmethod
    def load(
        cls,
        path: str | PathLike[str],
        seed: int | None = None,
        deterministic: bool = False,
        device: str | None = None,
    ) -> PPOVector:
        """A model written by :meth:`save` (``weights_only``: no code runs), ready to act or to train on;
        ``device`` (None: the saved config's) is where it runs here."""
        try:
            data = torch.load(path, map_location="cpu", weights_only=True)
        except FileNotFoundError:
            raise ValueError(f"{os.fspath(path)} does not exist: no ppo_vector model there") from None
        except Exception as err:  # torch raises many kinds for a file that is not its own
            raise ValueError(f"{os.fspath(path)} is not a ppo_vector model ({type(err).__name__}: {err})") from None
        if not isinstance(data, dict) or data.get("format") != FORMAT:
            raise ValueError(f"{os.fspath(path)} is not a ppo_vector model (no {FORMAT!r} header)")
        if data.get("version") != VERSION:
            raise ValueError(f"{os.fspath(path)} is ppo_vector format {data.get('version')!r}; this reads {VERSION}")
        saved = {"cnn": "plain", **json.loads(data["config"])}  # before 0.4: the plain CNN
        config = PPOVectorConfig(**{**saved, **({} if device is None else {"device": device})})
        agent = cls(
            config, seed=data["seed"] if seed is None else seed, env_id=data["env_id"], deterministic=deterministic
        )
        agent.net.load_state_dict(data["state_dict"])
        agent.optimizer.load_state_dict(data["optimizer"])
        agent.num_timesteps = int(data["num_timesteps"])
        if agent.num_timesteps:  # a resumed run draws a stream of its own, not the first run's again
            agent.gen.manual_seed(int(np.random.SeedSequence([agent.seed, agent.num_timesteps]).generate_state(1)[0]))
        return agent


@contextlib.contextmanager
def _threads(n: int) -> Iterator[None]:
    """torch's thread count set to ``n`` inside, the process's count restored after."""
    before = torch.get_num_threads()
    if before != n:
        torch.set_num_threads(n)
    try:
        yield
    finally:
        if before != n:
            torch.set_num_threads(before)


def _episode(steps: int, ret: float, terminated: Any, truncated: Any, coverage: Any) -> EpisodeResult:
    """A finished training episode: its length, return, end and final coverage."""
    return EpisodeResult(
        steps=int(steps),
        ret=float(ret),
        terminated=bool(terminated),
        truncated=bool(truncated),
        coverage=float(coverage),
    )


def _buffers(space: gym.Space, t_len: int, n: int) -> Any:
    if isinstance(space, gym.spaces.Dict):
        return {k: np.zeros((t_len, n, *s.shape), dtype=s.dtype) for k, s in space.items()}
    return np.zeros((t_len, n, *space.shape), dtype=np.float32)


def _store(buf: Any, t: int, obs: Any) -> None:
    if isinstance(buf, dict):
        for k in buf:
            buf[k][t] = obs[k]
    else:
        buf[t] = obs


def _flat(buf: Any) -> Any:
    """The rollout buffer as (T*N, ...) tensors (views: no copy)."""
    if isinstance(buf, dict):
        return {k: torch.from_numpy(v.reshape(-1, *v.shape[2:])) for k, v in buf.items()}
    return torch.from_numpy(buf.reshape(-1, *buf.shape[2:]))


class _Scratch:
    """Buffers the network's input is built in, reused across rollout steps and minibatches.

    The egocentric maps are scaled to float32 here instead of into a fresh tensor per call: a new 24 MB tensor per
    minibatch paid its page faults, 18 % of an egocentric update (profiled, docs/design.md). The values are the
    same, so training is bit-identical with the fresh tensors."""

    def __init__(self, space: gym.Space, n: int, rows: int, device: torch.device) -> None:
        self.maps = isinstance(space, gym.spaces.Dict)
        if self.maps:
            shape = space["maps"].shape
            self.step = torch.empty((n, *shape), dtype=torch.float32, device=device)
            self.mb = torch.empty((rows, *shape), dtype=torch.float32, device=device)
            self.mb_u8 = torch.empty((rows, *shape), dtype=torch.uint8)

    def net_input(self, obs: Any, device: torch.device) -> Any:
        """One step's observation batch as the network's input (maps scaled into the step buffer, which grows to
        the largest batch seen)."""
        x = _tensor(obs, device)
        if self.maps:
            maps = x["maps"]
            if len(maps) > len(self.step):
                self.step = torch.empty(maps.shape, dtype=torch.float32, device=device)
            x["maps"] = _scaled(maps, self.step)
        return x

    def minibatch(self, flat: Any, rows: torch.Tensor, device: torch.device) -> Any:
        """Rows ``rows`` of the flat rollout buffer as the network's input (maps scaled into the minibatch buffer)."""
        if not self.maps:
            return torch.index_select(flat, 0, rows).to(device)
        maps = torch.index_select(flat["maps"], 0, rows, out=self.mb_u8[: len(rows)])
        features = torch.index_select(flat["features"], 0, rows).to(device)
        return {"maps": _scaled(maps.to(device), self.mb), "features": features}
