"""The one thing the planners get that the learners do not: the robot's pose, next to the observation."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces


class PoseObservation(gym.Wrapper):
    """Observation ``{"obs": the env's observation, "position": (x, y) px, "heading": 0-7}`` from ``info``.

    The pose is SweepField-v0's own ``info["position"]`` and ``info["heading"]``: exact, and under
    ``motion_noise`` the true (noisy) pose. Nothing else of ``info`` and nothing of the layout is passed.
    """

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        size = float(getattr(env.unwrapped.config, "field_size", 4000))
        self.observation_space = spaces.Dict(
            {
                "obs": env.observation_space,
                "position": spaces.Box(0.0, size, shape=(2,), dtype=np.float64),
                "heading": spaces.Discrete(8),
            }
        )

    def reset(self, **kwargs: Any):
        obs, info = self.env.reset(**kwargs)
        return with_pose(obs, info), info

    def step(self, action: Any):
        obs, reward, terminated, truncated, info = self.env.step(action)
        return with_pose(obs, info), reward, terminated, truncated, info


def with_pose(obs: Any, info: dict[str, Any]) -> dict[str, Any]:
    """A planner's observation: the env's one and the robot's pose from ``info`` (also a team runner's view)."""
    return {"obs": int(obs), "position": info["position"], "heading": info["heading"]}
