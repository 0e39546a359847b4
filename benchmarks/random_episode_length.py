"""How long a uniform-random policy needs for the coverage goal: the basis of MAX_EPISODE_STEPS.

Run ``python benchmarks/random_episode_length.py --episodes 40``; it prints the
distribution of steps to termination with no time limit on the default field.
"""

from __future__ import annotations

import argparse

import numpy as np

from sweep_env import SweepFieldEnv


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--episodes", type=int, default=40)
    p.add_argument("--cap", type=int, default=1_000_000, help="give up on an episode after this many steps")
    args = p.parse_args()
    env = SweepFieldEnv()
    lengths = []
    for ep in range(args.episodes):
        env.reset(seed=ep)
        rng = np.random.default_rng(ep)
        steps = 0
        for a in rng.integers(0, 3, size=args.cap).tolist():
            steps += 1
            if env.step(a)[2]:
                break
        lengths.append(steps)
    q = np.percentile(lengths, [50, 90, 99, 100])
    print(f"random policy, {args.episodes} episodes (seed i: layout and actions), steps to the coverage goal:")
    print(f"  median {q[0]:.0f}, p90 {q[1]:.0f}, p99 {q[2]:.0f}, max {q[3]:.0f}, mean {np.mean(lengths):.0f}")


if __name__ == "__main__":
    main()
