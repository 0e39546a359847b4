"""Training throughput of the reference PPO (``baselines.ppo_vector``), printed, not asserted.

``python benchmarks/train_throughput.py``: for each obs mode, env-steps/s of ``PPOVector.learn`` and where
the time goes (env steps, rollout forward passes, GAE + updates), beside the machine's CartPole-v1 rate and
the bare vector env's random-action rate at the same N (the ceiling the trainer approaches); egocentric maps
with both CNNs (``PPOVectorConfig.cnn``) at one and two torch threads, and the designs of the rules "epochs" (the
default CNN with 2 update epochs) and "narrow" (8 channels per scale in the second convolution,
``scale_channels=8``); neither learned as well (docs/REPRODUCTION.md).
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from typing import Any

import gymnasium as gym
import numpy as np

from baselines.ppo_vector import PPOVector, PPOVectorConfig
from sweep_env.speed import cartpole_rate


def vector_rate(env_id: str, n: int, steps: int, **kwargs) -> float:
    """Random-action steps/s of ``gym.make_vec(env_id, n)``."""
    envs = gym.make_vec(env_id, num_envs=n, **kwargs)
    envs.reset(seed=0)
    rng = np.random.default_rng(0)
    acts = rng.integers(0, 3, size=(steps // n + 1, n))
    t0 = time.perf_counter()
    for a in acts:
        envs.step(a)
    return len(acts) * n / (time.perf_counter() - t0)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--env-id", default="SweepField-Small-v0")
    p.add_argument("--features-steps", type=int, default=200_000)
    p.add_argument("--egocentric-steps", type=int, default=16_384)
    p.add_argument("--num-envs", type=int, nargs="+", default=[16, 64], help="features runs at each N")
    args = p.parse_args()
    print(f"CartPole-v1 (single env, random actions): {cartpole_rate():,.0f} steps/s")
    print(f"{args.env_id}, PPOVector (defaults otherwise; egocentric at N = {args.num_envs[0]})\n")
    print("| obs_mode | N | network | threads | env steps | env-steps/s | env | forward | update | bare vector env |")
    print("| --- | ---: | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    default = PPOVectorConfig(obs_mode="egocentric")
    # (obs mode, N, label, config fields, env steps): the features at each N, then the egocentric networks: both
    # CNNs, and the designs of the rules "epochs" (2 update epochs: it did not learn as well) and "narrow"
    designs: list[tuple[str, dict[str, Any]]] = [
        ("plain", {"cnn": "plain"}),
        ("scales", {"cnn": "scales"}),
        ("scales, 2 epochs", {"cnn": "scales", "update_epochs": 2}),
        ("scales, 8 channels", {"cnn": "scales", "scale_channels": 8}),
    ]
    n0 = args.num_envs[0]
    runs: list[tuple[str, int, str, dict[str, Any], int]] = [
        *(("features", n, "-", {}, args.features_steps) for n in args.num_envs),
        *(
            ("egocentric", n0, _label(label, fields, default), {**fields, "threads": t}, args.egocentric_steps)
            for label, fields in designs
            for t in (1, 2)
        ),
    ]
    bare_rates: dict[tuple[str, int], float] = {}
    for mode, n, label, fields, steps in runs:
        cfg = PPOVectorConfig(obs_mode=mode, num_envs=n, **fields)
        agent = PPOVector(cfg, seed=0, env_id=args.env_id)
        t0 = time.perf_counter()
        agent.learn(steps)
        wall = time.perf_counter() - t0
        tm = agent.timing
        if (mode, n) not in bare_rates:
            bare_rates[mode, n] = vector_rate(args.env_id, n, min(steps, 50_000), obs_mode=mode)
        print(
            f"| {mode} | {n} | {label} | {cfg.threads} | {agent.num_timesteps:,} "
            f"| {agent.num_timesteps / wall:,.0f} | {tm.env / wall:.0%} | {tm.forward / wall:.0%} "
            f"| {tm.update / wall:.0%} | {bare_rates[mode, n]:,.0f} |"
        )
    print(
        f"\ntargets (issue 31): features >= 30 000 env-steps/s, egocentric >= 4 000 (the default: {default.encoder}, "
        f"{default.update_epochs} update epochs, {default.scale_channels} channels per scale, torch threads "
        f"{default.threads})"
    )


def _label(label: str, fields: dict[str, Any], default: PPOVectorConfig) -> str:
    """``label``, marked when ``fields`` make the egocentric default (``cnn`` compared as the network it means)."""
    same = dataclasses.replace(default, **fields).resolved() == default.resolved()
    return f"{label} (default)" if same else label


if __name__ == "__main__":
    main()
