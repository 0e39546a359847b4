"""Drive the robot from the keyboard: ``python examples/play.py [--env-id SweepField-Small-v0]``.

Keys: Up or W forward; Left or A rotate left 45 degrees; Right or D rotate right; R a new episode; Esc, Q or
closing the window quits. A held key repeats one action every 150 ms (``--repeat-ms``). The window shows the
field, the terminal each step's reward and coverage. Needs a display (pygame).
"""

from __future__ import annotations

import argparse

import gymnasium as gym

import sweep_env
from sweep_env.play import REPEAT_MS, play


def show(action: int, reward: float, info: dict) -> None:
    print(f"action {sweep_env.ACTION_NAMES[action]:12s} reward {reward:+.2f}  coverage {info['coverage']:.1%}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--env-id", default="SweepField-Small-v0", choices=sorted(sweep_env.PRESETS))
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--zoom", type=float, default=2.0)
    p.add_argument("--repeat-ms", type=int, default=REPEAT_MS, help="ms between the actions of a held key")
    args = p.parse_args()
    env = gym.make(args.env_id, render_mode="rgb_array")
    steps = play(env, seed=args.seed, zoom=args.zoom, repeat_ms=args.repeat_ms, on_step=show)
    print(f"{steps} steps")


if __name__ == "__main__":
    main()
