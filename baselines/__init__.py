"""Baseline agents for SweepField-v0: fixed heuristic policies, on-line coverage planners (:mod:`baselines.planners`)
and Stable-Baselines3 DQN/PPO (:mod:`baselines.sb3`).

The experiment machinery that runs them beside LCRS lives in :mod:`baselines.experiments`.
"""

from baselines.planners import BAStar, SpiralSTC
from baselines.policies import Heuristic, RandomBounce, RandomPolicy

__all__ = ["BAStar", "Heuristic", "RandomBounce", "RandomPolicy", "SpiralSTC"]
