"""LCRS on another Gymnasium env: FrozenLake-v1 (4 x 4, not slippery), where the paper's tau does not fit.

    python examples/other_envs.py

``LCRSAgent`` works with any env whose spaces are both ``Discrete``, but the defaults of
``LCRSConfig`` (the paper's Table II) assume the paper's dense rewards in [-1, 1] (eq. 3): with gamma
0.9 returns span about -10 to +10, the softmax temperature tau = 0.5 of eq. (8) separates actions a few
return units apart, and C1 = C2 = 4 of eqs. (14)-(15) ask a new macro to beat its parts by 4 return
units. FrozenLake pays 1 at the goal and 0 elsewhere, so every Q stays below 1: with tau = 0.5 the
softmax is nearly uniform and the agent wanders; tau = 0.1 makes it greedy enough to learn the path.
(No macro is generated either: a return never beats another by 4; scale C1, C2 to the rewards to get them.)
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

from lcrs_agent import LCRSAgent, LCRSConfig, evaluate, train


def learn_frozen_lake(tau: float, episodes: int = 1000, seed: int = 0) -> tuple[float, float]:
    """Train LCRS on FrozenLake-v1 (not slippery); return the success rates of the last 100 training episodes
    and of 100 frozen episodes after training."""
    env = gym.make("FrozenLake-v1", is_slippery=False)
    agent = LCRSAgent.for_env(env, LCRSConfig(tau=tau), seed=seed)
    records = train(env, agent, episodes, seed=seed)
    frozen = evaluate(env, agent, 100, seed=seed + 1)
    return float(np.mean([r.ret > 0 for r in records[-100:]])), float(np.mean([r.ret > 0 for r in frozen]))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--episodes", type=int, default=1000)
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()
    print(f"FrozenLake-v1 (is_slippery=False), LCRS, {args.episodes} training episodes, seed {args.seed}:")
    for tau in (0.5, 0.1):
        learning, frozen = learn_frozen_lake(tau, args.episodes, args.seed)
        print(f"  tau = {tau}: success {learning:.0%} over the last 100 training episodes, {frozen:.0%} frozen")


if __name__ == "__main__":
    main()
