"""The learning curve of the reference PPO (``baselines.ppo_vector``) on SweepField-Small-v0.

    python examples/ppo_vector_curve.py --out docs/figures

Trains ``PPOVector`` (features, 16 envs, the defaults) for ``--steps`` env steps, and plots the steps each
training episode took to 80 % coverage against the env steps trained so far, beside the uniform-random
policy's mean and half of it (the issue's target), measured on the same preset. Prints the wall time and the
machine's CartPole-v1 rate beside it.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

from baselines import RandomPolicy
from baselines.experiments.plots import save_figure
from baselines.ppo_vector import PPOVector, PPOVectorConfig
from lcrs_agent import run_episode
from sweep_env.speed import cartpole_rate

ENV_ID = "SweepField-Small-v0"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--steps", type=int, default=1_000_000)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="docs/figures")
    args = p.parse_args()
    env = gym.make(ENV_ID, obs_mode="features")
    rand = float(np.mean([run_episode(env, RandomPolicy(seed=s), seed=s).steps for s in range(20)]))
    cart = cartpole_rate()
    agent = PPOVector(PPOVectorConfig(), seed=args.seed, env_id=ENV_ID)
    t0 = time.perf_counter()
    episodes = agent.learn(args.steps)
    wall = time.perf_counter() - t0
    x, y = np.array(agent.episode_ends), np.array([e.steps for e in episodes])
    k = 20
    mean = np.convolve(y, np.ones(k) / k, mode="valid")  # the mean of episodes j-19..j, at x[j]
    below = x[k - 1 :][mean < rand / 2]
    first = f"{below[0]:,} env steps ({below[0] / agent.num_timesteps * wall:.0f} s)" if len(below) else "never"
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 4))
    ax.plot(x, y, ".", ms=2, alpha=0.4, label="one training episode")
    if len(y) >= k:
        ax.plot(x[k - 1 :], mean, lw=2, label=f"mean of {k}")
    ax.axhline(rand, color="k", ls="--", lw=1, label=f"uniform random ({rand:.0f})")
    ax.axhline(rand / 2, color="k", ls=":", lw=1, label="half of random")
    ax.set_xlabel("env steps trained (16 envs)")
    ax.set_ylabel("steps to 80 % coverage")
    ax.set_title(f"ppo_vector (features) on {ENV_ID}")
    ax.legend(fontsize=8)
    fig.tight_layout()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    save_figure(fig, out / "ppo_vector_small.png")
    last = y[-50:].mean() if len(y) else float("nan")
    print(
        f"{agent.num_timesteps:,} env steps in {wall:.0f} s ({agent.num_timesteps / wall:,.0f} steps/s; CartPole-v1 "
        f"{cart:,.0f} steps/s); random {rand:.0f} steps; the mean of 20 episodes first below half of it at {first}; "
        f"last 50 episodes {last:.0f}"
    )
    print(f"wrote {out / 'ppo_vector_small.png'}")


if __name__ == "__main__":
    main()
