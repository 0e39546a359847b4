"""Where the planners' steps go: T80 / lower bound and the step breakdown on layout seeds 0-9.

Run ``python benchmarks/planner_steps.py``; it prints, per planner and layout
seed, the steps to 80 %, their ratio to the zero-overlap lower bound, forward
moves, rotations, blocked moves, overlap and the backtracks, then the
means over the seeds and how many layouts reached 80 %. One episode per seed
(the planners do not learn; the start pose is the episode's, reset seed 0).
``--split test --seeds 100`` runs the whole held-out split
(``sweep_env.TEST_LAYOUT_SEEDS``) instead of layout seeds 0 .. N-1; ``--start K``
skips the first K of them (to run two halves side by side).
"""

from __future__ import annotations

import argparse
from functools import partial

import gymnasium as gym
import numpy as np

import sweep_env  # noqa: F401  (registers SweepField-v0)
from baselines.planners import BAStar, PoseObservation, SpiralSTC
from lcrs_agent import run_episode
from sweep_env import TEST_LAYOUT_SEEDS
from sweep_env.config import LAYOUT_FAMILIES

PLANNERS = {"ba_star": BAStar, "ba_star_diagonal": partial(BAStar, lane_shift="diagonal"), "spiral_stc": SpiralSTC}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument(
        "--planners",
        default="ba_star,spiral_stc",
        help="comma-separated, from: ba_star, ba_star_diagonal (lane_shift='diagonal'), spiral_stc",
    )
    p.add_argument("--seeds", type=int, default=10, help="layout seeds 0 .. N-1, or the first N of the test split")
    p.add_argument("--start", type=int, default=0, help="skip the first START of those seeds (to split a long run)")
    p.add_argument("--split", choices=("train", "test"), default="train", help="test: sweep_env.TEST_LAYOUT_SEEDS")
    p.add_argument("--cap", type=int, default=30_000, help="step limit of an episode")
    p.add_argument("--family", default="rects", help="layout_family: rects (the paper's), rooms, corridors, ...")
    args = p.parse_args()
    names = args.planners.split(",")
    for name in names:
        if name not in PLANNERS:
            p.error(f"--planners: unknown planner {name!r}; choose from {', '.join(PLANNERS)}")
    if not 1 <= args.seeds <= (len(TEST_LAYOUT_SEEDS) if args.split == "test" else 10**6):
        p.error(f"--seeds must be in [1, {len(TEST_LAYOUT_SEEDS)}] with --split test, >= 1 otherwise")
    if not 0 <= args.start < args.seeds:
        p.error(f"--start must be in [0, {args.seeds - 1}] (below --seeds), got {args.start}")
    seeds = (TEST_LAYOUT_SEEDS[: args.seeds] if args.split == "test" else range(args.seeds))[args.start :]
    if args.family not in LAYOUT_FAMILIES:
        p.error(f"--family: unknown family {args.family!r}; choose from {', '.join(LAYOUT_FAMILIES)}")
    for name in names:
        rows, done = [], 0
        print(f"{name}: seed  T80  T80/LB  forward  rotations  blocked  overlap  backtracks  done")
        for seed in seeds:
            env = PoseObservation(
                gym.make("SweepField-v0", layout_seed=seed, layout_family=args.family, max_episode_steps=args.cap)
            )
            policy = PLANNERS[name](seed=seed)
            res = run_episode(env, policy, seed=0)
            env.close()
            backtracks = policy.backtracks
            overlap = float("nan") if res.overlap is None else res.overlap  # None: no forward move
            row = (res.steps / res.lower_bound_steps, res.forward, res.rotations, res.blocked, overlap, backtracks)
            done += res.terminated
            rows.append(row)
            print(
                f"{name}: {seed:4d} {res.steps:5d} {row[0]:7.2f} {res.forward:8d} {res.rotations:10d} "
                f"{res.blocked:8d} {overlap:8.2f} {backtracks:11.0f}  {res.terminated}"
            )
        m = np.mean(np.array(rows, dtype=float), axis=0)
        print(
            f"{name}: mean       {m[0]:7.2f} {m[1]:8.1f} {m[2]:10.1f} {m[3]:8.1f} {m[4]:8.2f} {m[5]:11.1f}  "
            f"{done}/{len(rows)}\n"
        )


if __name__ == "__main__":
    main()
