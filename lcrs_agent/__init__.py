"""LCRS: tabular SARSA with macro actions (Yasutomi et al.), for Gymnasium envs with Discrete spaces.

Public API: :class:`LCRSAgent`, :class:`LCRSConfig`, :func:`train`, :func:`evaluate`,
:func:`make_variant` (one of ``lcrs``, ``sarsa_s``, ``sarsa_m``, ``sarsa`` with its env).
"""

from lcrs_agent.agent import LCRSAgent
from lcrs_agent.checkpoint import CheckpointError
from lcrs_agent.config import LCRSConfig
from lcrs_agent.macro import Macro, MacroSet
from lcrs_agent.train import EpisodeRecord, evaluate, train
from lcrs_agent.variants import VARIANTS, make_variant, make_variant_env, variant_config
from sweep_env.runner import COVERAGE_MARKS, EpisodeResult, Policy, run_episode

__all__ = [
    "COVERAGE_MARKS",
    "VARIANTS",
    "CheckpointError",
    "EpisodeRecord",
    "EpisodeResult",
    "LCRSAgent",
    "LCRSConfig",
    "Macro",
    "MacroSet",
    "Policy",
    "evaluate",
    "make_variant",
    "make_variant_env",
    "run_episode",
    "train",
    "variant_config",
]
