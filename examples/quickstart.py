"""The main job: a short LCRS training on the default field, a comparison, a video and a picture.

    python examples/quickstart.py --out runs/quickstart

Trains LCRS and plain sarsa (the paper's variant without alpha and macros) for
``--episodes`` episodes each in one fixed field (layout seed 0), prints the
mean steps per episode as training goes, compares both with a uniform-random
policy, the on-line planner BA* (which also knows its pose) and the zero-overlap
lower bound, then records one episode of the trained LCRS agent (frozen) as
``lcrs.mp4`` and its final field as ``final_field.png``.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import sweep_env
from baselines import BAStar, RandomPolicy
from baselines.planners import PoseObservation
from lcrs_agent import make_variant, run_episode, train
from lcrs_agent.cli import fifths
from sweep_env.render import save_png


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--episodes", type=int, default=100)
    p.add_argument("--layout-seed", type=int, default=0)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="runs/quickstart")
    args = p.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    env_kwargs = {"layout_seed": args.layout_seed}
    half = args.episodes // 2

    results = {}
    for variant in ("lcrs", "sarsa"):
        t0 = time.perf_counter()
        env, agent = make_variant(variant, seed=args.seed, **env_kwargs)
        steps = [r.steps for r in train(env, agent, args.episodes, seed=args.seed)]
        results[variant] = (steps, agent)
        print(
            f"{variant:6s} steps per episode, mean over fifths of {args.episodes} episodes: {fifths(steps)}"
            f"   ({time.perf_counter() - t0:.1f} s, {agent.n_macros} macros, longest {agent.max_macro_length})"
        )
    env = gym.make(sweep_env.ENV_ID, **env_kwargs)
    rand = [run_episode(env, RandomPolicy(seed=i), seed=i) for i in range(3)]
    bound = rand[0].lower_bound_steps
    rand_mean = float(np.mean([r.steps for r in rand]))
    ba_star = run_episode(PoseObservation(env), BAStar(), seed=0).steps  # deterministic on a fixed field

    print(f"\nmean steps to {env.unwrapped.config.coverage_goal:.0%} coverage, layout seed {args.layout_seed}:")
    print(f"{'agent':28s} {'steps':>8s} {'/ random':>9s} {'/ lower bound':>14s}")
    for variant, (steps, _) in results.items():
        m = float(np.mean(steps[half:]))
        print(
            f"{variant + f' (episodes {half}-{args.episodes - 1})':28s} {m:8.0f} {m / rand_mean:9.2f} {m / bound:14.2f}"
        )
    print(f"{'random policy (3 episodes)':28s} {rand_mean:8.0f} {1.0:9.2f} {rand_mean / bound:14.2f}")
    print(f"{'BA* planner (knows its pose)':28s} {ba_star:8d} {ba_star / rand_mean:9.2f} {ba_star / bound:14.2f}")
    print(f"{'zero-overlap lower bound':28s} {bound:8d}")

    agent = results["lcrs"][1]
    agent.learning = False  # show what it learned, without learning more
    video_env = gym.make(sweep_env.ENV_ID, render_mode="rgb_array", **env_kwargs)
    try:
        from lcrs_agent.video import record_episode

        res, last = record_episode(video_env, agent, out / "lcrs.mp4", seed=args.seed, every=4)
        print(f"\nwrote {out / 'lcrs.mp4'} ({res.steps} steps, every 4th frame)")
    except ImportError:
        run_episode(video_env, agent, seed=args.seed)
        last = video_env.render()
        print("\nimageio-ffmpeg not installed (pip install 'sweepfield[video]'): no video")
    save_png(last, str(out / "final_field.png"))
    print(f"wrote {out / 'final_field.png'} (the field at task completion, cf. the paper's Fig. 6)")


if __name__ == "__main__":
    main()
