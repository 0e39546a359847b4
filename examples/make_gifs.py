"""Animated GIFs of LCRS, BA* and PPO sweeping one field, for the documentation site's home page.

    python examples/make_gifs.py --out docs/figures

Layout seed 0 of SweepField-v0. LCRS trains for ``--lcrs-episodes`` episodes (the paper's protocol: one
field), PPO (``baselines.ppo_vector``, features) for ``--ppo-steps`` env steps on the same field, BA* needs
no training (it takes its pose from info). Each GIF shows one frozen episode, one frame per ``--every`` steps,
at half size; each stays well under 2 MB. ``--agents ba_star`` makes one of them only.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import gymnasium as gym

import sweep_env
from baselines.planners import BAStar, PoseObservation
from baselines.ppo_vector import PPOVector, PPOVectorConfig
from lcrs_agent import make_variant, make_variant_env, train
from lcrs_agent.video import record_gif

AGENTS = ("lcrs", "ba_star", "ppo_vector")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", default="docs/figures")
    p.add_argument("--lcrs-episodes", type=int, default=100)
    p.add_argument("--ppo-steps", type=int, default=300_000)
    p.add_argument("--every", type=int, default=25)
    p.add_argument("--agents", default=",".join(AGENTS), help=f"comma-separated, from: {', '.join(AGENTS)}")
    args = p.parse_args()
    agents = args.agents.split(",")
    for a in agents:
        if a not in AGENTS:
            p.error(f"--agents: unknown agent {a!r}; choose from {', '.join(AGENTS)}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    field = {"layout_seed": 0}
    shown = {**field, "render_mode": "rgb_array"}

    if "lcrs" in agents:
        t0 = time.perf_counter()
        env, agent = make_variant("lcrs", seed=0, **field)
        train(env, agent, args.lcrs_episodes, seed=0)
        agent.learning = False
        res = record_gif(
            make_variant_env("lcrs", **shown), agent, out / "sweep_lcrs.gif", seed=1, every=args.every, shrink=2
        )
        print(f"lcrs: {res.steps} steps to 80 % after {args.lcrs_episodes} episodes ({time.perf_counter() - t0:.0f} s)")

    if "ba_star" in agents:
        env = PoseObservation(gym.make(sweep_env.ENV_ID, **shown))
        planner = BAStar.for_config(env.unwrapped.config, seed=0)
        res = record_gif(env, planner, out / "sweep_ba_star.gif", seed=1, every=args.every, shrink=2)
        print(f"ba_star: {res.steps} steps to 80 %")

    if "ppo_vector" in agents:
        t0 = time.perf_counter()
        ppo = PPOVector(PPOVectorConfig(env_kwargs=field), seed=0)
        ppo.learn(args.ppo_steps)
        ppo.seed_actions(1)
        env = gym.make(sweep_env.ENV_ID, **shown, obs_mode="features")
        res = record_gif(env, ppo, out / "sweep_ppo_vector.gif", seed=1, every=args.every, shrink=2)
        print(
            f"ppo_vector: {res.steps} steps to 80 % after {ppo.num_timesteps} steps ({time.perf_counter() - t0:.0f} s)"
        )
    for name in agents:
        print(f"wrote {out / f'sweep_{name}.gif'} ({(out / f'sweep_{name}.gif').stat().st_size / 1e6:.2f} MB)")


if __name__ == "__main__":
    main()
