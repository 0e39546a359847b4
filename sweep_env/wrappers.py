"""Wrappers for the paper's variants."""

from __future__ import annotations

import gymnasium as gym
from gymnasium import spaces

from sweep_env.sensors import N_STATES, N_STATES_NO_ALPHA


class HideSweptFlag(gym.ObservationWrapper):
    """Drop alpha from the observation: ``Discrete(54) -> Discrete(27)``, obs // 2.

    The state of the paper's ``sarsa`` and ``sarsa_m`` variants (Table III):
    the three sensor readings only, ``(front * 3 + left) * 3 + right``.
    """

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        space = env.observation_space
        if not (isinstance(space, spaces.Discrete) and space.n == N_STATES and space.start == 0):
            raise ValueError(f"HideSweptFlag needs a Discrete({N_STATES}) observation space, got {space}")
        self.observation_space = spaces.Discrete(N_STATES_NO_ALPHA)

    def observation(self, observation: int) -> int:
        """The 27-state code of a 54-state observation: ``observation // 2`` (alpha is its lowest digit)."""
        return int(observation) // 2
