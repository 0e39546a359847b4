"""Does motion noise wedge a robot? Stand-stills of a policy that reads only the observation.

Run ``python benchmarks/noise_wedges.py [--episodes 50] [--cap 5000]``. The policy goes forward unless the
front reads close and turns left otherwise. Per setting it prints, over ``--episodes`` episodes (reset seeds
0, 1, ...; a new layout each) of at most ``--cap`` steps: the stand-stills longer than 200 steps (runs of
steps in which the robot's position did not change), the longest, and the forward moves that were blocked
while the front read free (far or none). Under the move rule (sweep_env.dynamics) such a block is only an end
cell that drift made not free, so it cannot repeat for ever.
"""

from __future__ import annotations

import argparse

import gymnasium as gym

import sweep_env  # noqa: F401  (registers the ids)
from sweep_env import FORWARD, ROTATE_LEFT, decode_obs
from sweep_env.sensors import CLOSE

SETTINGS = {
    "SweepField-v0, motion_noise = 1": ("SweepField-v0", {"motion_noise": 1.0}),
    "SweepField-Noisy-v0": ("SweepField-Noisy-v0", {}),
    "motion_noise = (0, 5 deg)": ("SweepField-v0", {"motion_noise": (0.0, 5.0)}),
    "noise-free": ("SweepField-v0", {}),
}


def wedges(env_id: str, kwargs: dict, episodes: int, cap: int) -> tuple[int, int, int, int]:
    """(stand-stills > 200 steps, the longest, forwards blocked while the front read free, forwards)."""
    env = gym.make(env_id, max_episode_steps=cap, **kwargs)
    long_stills = longest = blocked_free = forwards = 0
    for ep in range(episodes):
        obs, info = env.reset(seed=ep)
        still, pos, done = 0, tuple(info["position"]), False
        while not done:
            free = decode_obs(obs).front != CLOSE
            action = FORWARD if free else ROTATE_LEFT
            obs, _, term, trunc, info = env.step(action)
            done = term or trunc
            forwards += action == FORWARD
            blocked_free += action == FORWARD and free and bool(info["collided"])
            now = tuple(info["position"])
            still = still + 1 if now == pos else 0
            pos = now
            if still == 201:
                long_stills += 1
            longest = max(longest, still)
    return long_stills, longest, blocked_free, forwards


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--episodes", type=int, default=50)
    p.add_argument("--cap", type=int, default=5000, help="step limit of an episode")
    args = p.parse_args()
    print(f"forward unless the front reads close, else rotate left; {args.episodes} episodes of <= {args.cap} steps")
    print("| setting | stand-stills > 200 steps | longest | forwards blocked while the front read free |")
    print("| --- | ---: | ---: | ---: |")
    for name, (env_id, kwargs) in SETTINGS.items():
        stills, longest, blocked, forwards = wedges(env_id, kwargs, args.episodes, args.cap)
        print(f"| {name} | {stills} | {longest} | {blocked} of {forwards} |", flush=True)


if __name__ == "__main__":
    main()
