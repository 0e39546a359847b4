"""LCRS training speed and growth, printed (not asserted): ``python benchmarks/train_speed.py``.

1. Steps/s of LCRS training and of a uniform-random policy through the same
   episode runner on the same env (layout seed 0), in one process, and their
   ratio (target >= 0.5: the agent's bookkeeping must not dominate the env).
2. A long LCRS run (default 2M steps): macro count, longest macro and peak RSS
   at intervals, to show whether they level off.
"""

from __future__ import annotations

import argparse
import resource
import time

import gymnasium as gym

import sweep_env
from baselines import RandomPolicy
from lcrs_agent import make_variant, run_episode, train


def rate(fn, budget_steps: int) -> float:
    steps, t0 = 0, time.perf_counter()
    while steps < budget_steps:
        steps += fn()
    return steps / (time.perf_counter() - t0)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--steps", type=int, default=300_000, help="steps per speed measurement")
    p.add_argument("--long-steps", type=int, default=2_000_000, help="length of the growth run (0: skip)")
    p.add_argument("--cap", type=int, default=None, help="LCRSConfig.max_macros_per_state for the growth run")
    args = p.parse_args()

    env, agent = make_variant("lcrs", seed=0, layout_seed=0)
    renv = gym.make(sweep_env.ENV_ID, layout_seed=0)
    policy = RandomPolicy(seed=0)
    ep = iter(range(10**9))
    best_l = best_r = 0.0
    for _ in range(2):  # interleaved, best of two, so both see the same machine state
        best_l = max(best_l, rate(lambda: train(env, agent, 1, seed=0)[0].steps, args.steps))
        best_r = max(best_r, rate(lambda: run_episode(renv, policy, seed=next(ep)).steps, args.steps))
    print(f"LCRS training:        {best_l:10.0f} steps/s")
    print(f"uniform-random policy:{best_r:10.0f} steps/s  (same env, same runner)")
    print(f"ratio LCRS / random:  {best_l / best_r:10.2f}   (target >= 0.5)")

    if args.long_steps:
        env, agent = make_variant("lcrs", seed=1, layout_seed=0, agent_config={"max_macros_per_state": args.cap})
        print(
            f"\ngrowth over {args.long_steps:,} LCRS training steps (layout seed 0, seed 1, "
            f"max_macros_per_state={args.cap}):"
        )
        print(f"{'steps':>10s} {'episodes':>9s} {'macros':>7s} {'longest':>8s} {'peak RSS MB':>12s} {'steps/ep':>9s}")
        next_mark, marks = 0, args.long_steps // 10
        recent: list[int] = []
        while agent.total_steps < args.long_steps:
            recent.append(train(env, agent, 1, seed=1)[0].steps)
            if agent.total_steps >= next_mark:
                rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
                mean = sum(recent) / len(recent)
                print(
                    f"{agent.total_steps:10d} {agent.episodes:9d} {agent.n_macros:7d} {agent.max_macro_length:8d}"
                    f" {rss:12.1f} {mean:9.0f}",
                    flush=True,
                )
                recent = []
                next_mark += marks


if __name__ == "__main__":
    main()
