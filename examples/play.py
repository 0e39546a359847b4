"""Drive the robot from the keyboard: ``python examples/play.py [--env-id SweepField-Small-v0]``.

Up arrow or W: forward; left arrow or A: rotate left 45 degrees; right arrow or D: rotate right. The robot moves
only while a key is held (``gymnasium.utils.play`` with ``wait_on_player``); the window shows the field, and
the terminal each step's reward and coverage. Needs a display (pygame).
"""

from __future__ import annotations

import argparse

import gymnasium as gym
from gymnasium.utils.play import play

import sweep_env  # noqa: F401  (registers the ids)


def show(obs, next_obs, action, reward, terminated, truncated, info) -> None:
    print(f"action {sweep_env.ACTION_NAMES[action]:12s} reward {reward:+.2f}  coverage {info['coverage']:.1%}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--env-id", default="SweepField-Small-v0", choices=sorted(sweep_env.PRESETS))
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--zoom", type=float, default=2.0)
    args = p.parse_args()
    env = gym.make(args.env_id, render_mode="rgb_array")
    play(env, fps=15, zoom=args.zoom, seed=args.seed, wait_on_player=True, callback=show)


if __name__ == "__main__":
    main()
