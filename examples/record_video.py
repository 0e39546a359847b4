"""Record one episode of a simple policy with gymnasium's RecordVideo.

    python examples/record_video.py --policy random_bounce --out videos/

Short episodes keep RecordVideo's in-memory frames small: the default field
is 200 px with 4 obstacles. For long episodes use ``lcrs_agent.video.record_episode``,
which streams frames to disk.
"""

from __future__ import annotations

import argparse

import gymnasium as gym
from gymnasium.wrappers import RecordVideo

import sweep_env
from baselines import Heuristic, RandomBounce, RandomPolicy
from lcrs_agent import run_episode

POLICIES = {"random": RandomPolicy, "random_bounce": RandomBounce, "heuristic": lambda seed: Heuristic()}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--policy", choices=sorted(POLICIES), default="random_bounce")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="videos")
    p.add_argument("--max-steps", type=int, default=3000)
    args = p.parse_args()
    env = gym.make(
        sweep_env.ENV_ID,
        render_mode="rgb_array",
        field_size=200,
        n_obstacles=4,
        obstacle_size=(15, 40),
        render_fps=60,
        max_episode_steps=args.max_steps,
    )
    env = RecordVideo(env, args.out, name_prefix=args.policy, episode_trigger=lambda e: True, disable_logger=True)
    res = run_episode(env, POLICIES[args.policy](seed=args.seed), seed=args.seed)
    env.close()
    print(f"{args.policy}: {res.steps} steps, coverage {res.coverage:.1%}; video in {args.out}/")


if __name__ == "__main__":
    main()
