"""The choice of LCRSConfig.max_repeats (Step 3's bound, which the paper leaves open), measured.

    python benchmarks/max_repeats_sweep.py --values 0 1 2 4 8 30 --layouts 0 1 2 3 10 11 12 13

For each value: LCRS, 200 episodes per layout (layout seed i, agent seed i),
mean steps of episodes 100-199 per layout and over all layouts.
"""

from __future__ import annotations

import argparse

import numpy as np

from lcrs_agent import make_variant, train


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--values", type=int, nargs="+", default=[0, 1, 2, 4, 8, 30])
    p.add_argument("--layouts", type=int, nargs="+", default=[0, 1, 2, 3, 10, 11, 12, 13])
    p.add_argument("--episodes", type=int, default=200)
    args = p.parse_args()
    half = args.episodes // 2
    for rep in args.values:
        per = []
        for i in args.layouts:
            env, agent = make_variant("lcrs", seed=i, layout_seed=i, agent_config={"max_repeats": rep})
            steps = [r.steps for r in train(env, agent, args.episodes, seed=i)]
            per.append(float(np.mean(steps[half:])))
        print(
            f"max_repeats {rep:3d}: mean steps, episodes {half}-{args.episodes - 1}, per layout "
            f"{[round(x) for x in per]}  mean {np.mean(per):.0f}",
            flush=True,
        )


if __name__ == "__main__":
    main()
