"""Baselines for SweepField-v0: fixed heuristic policies (Stable-Baselines3 agents: see the baselines issue)."""

from baselines.policies import Heuristic, RandomBounce, RandomPolicy

__all__ = ["Heuristic", "RandomBounce", "RandomPolicy"]
