"""SweepField-v0: the on-line sweeping task of the LCRS paper as a Gymnasium environment.

Importing this package registers ``SweepField-v0``; ``gym.make("sweep_env:SweepField-v0")``
works without a prior import.
"""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError
from importlib.metadata import version as _version

from gymnasium.envs.registration import register, registry

from sweep_env.config import ENV_KEYWORDS, SweepConfig
from sweep_env.env import ACTION_NAMES, FORWARD, ROTATE_LEFT, ROTATE_RIGHT, SweepFieldEnv
from sweep_env.layout import TEST_LAYOUT_SEEDS, LayoutError
from sweep_env.sensors import (
    N_STATES,
    N_STATES_NO_ALPHA,
    Observation,
    decode_obs,
    describe_obs,
    encode_obs,
)
from sweep_env.wrappers import HideSweptFlag

try:
    __version__ = _version("sweepfield")
except PackageNotFoundError:  # run from a source tree that was never installed
    __version__ = "0+unknown"

ENV_ID = "SweepField-v0"
# A uniform-random policy needs a median of 13.6k and at most 28k steps for 80 % on the default
# field (40 episodes, benchmarks/random_episode_length.py): 100k truncates no random episode seen
# and still bounds a stuck learner's episode.
MAX_EPISODE_STEPS = 100_000


def parallel_env(n_robots: int = 2, **kwargs):
    """Several robots on one field: a PettingZoo ``ParallelEnv`` (:mod:`sweep_env.multi`; the ``multi`` extra)."""
    from sweep_env.multi import parallel_env as make

    return make(n_robots, **kwargs)


def aec_env(n_robots: int = 2, **kwargs):
    """The multi-robot env as a PettingZoo AEC env (:mod:`sweep_env.multi`; the ``multi`` extra)."""
    from sweep_env.multi import aec_env as make

    return make(n_robots, **kwargs)


PRESETS: dict[str, tuple[dict, int]] = {
    # id: (keywords, time limit). The time limits bound a stuck learner; a uniform-random policy's longest
    # episode seen (benchmarks/random_episode_length.py) is well inside each.
    ENV_ID: ({}, MAX_EPISODE_STEPS),
    "SweepField-Small-v0": ({"field_size": 200, "n_obstacles": 5, "obstacle_size": (10, 40)}, 20_000),
    "SweepField-Noisy-v0": (
        {"sensor_noise": 5.0, "motion_noise": (1.0, 5.0), "swept_flip_prob": 0.05},
        MAX_EPISODE_STEPS,
    ),
    "SweepField-Features-v0": ({"obs_mode": "features"}, MAX_EPISODE_STEPS),
    "SweepField-Egocentric-v0": ({"obs_mode": "egocentric"}, MAX_EPISODE_STEPS),
    "SweepField-Rooms-v0": ({"layout_family": "rooms"}, MAX_EPISODE_STEPS),
    "SweepField-Corridors-v0": ({"layout_family": "corridors"}, MAX_EPISODE_STEPS),
    "SweepField-Clutter-v0": ({"layout_family": "clutter"}, MAX_EPISODE_STEPS),
    "SweepField-Floorplans-v0": ({"layout_family": "floorplans"}, MAX_EPISODE_STEPS),
}
"""The registered ids: SweepField-v0 is the paper's task; the others change what docs/observations.md and the
table in docs/env.md say."""

for _id, (_kwargs, _limit) in PRESETS.items():
    if _id not in registry:  # idempotent: safe to import twice, and in subprocesses
        register(
            id=_id,
            entry_point="sweep_env.env:SweepFieldEnv",
            vector_entry_point="sweep_env.vector:SweepFieldVectorEnv",
            max_episode_steps=_limit,
            kwargs={**_kwargs, "preset": dict(_kwargs)} if _kwargs else {},
        )

__all__ = [
    "ACTION_NAMES",
    "ENV_ID",
    "ENV_KEYWORDS",
    "PRESETS",
    "FORWARD",
    "MAX_EPISODE_STEPS",
    "N_STATES",
    "N_STATES_NO_ALPHA",
    "ROTATE_LEFT",
    "ROTATE_RIGHT",
    "HideSweptFlag",
    "LayoutError",
    "Observation",
    "SweepConfig",
    "SweepFieldEnv",
    "TEST_LAYOUT_SEEDS",
    "aec_env",
    "decode_obs",
    "describe_obs",
    "encode_obs",
    "parallel_env",
]
