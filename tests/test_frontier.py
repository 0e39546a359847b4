"""The frontier channel of the egocentric maps (``ego_channels``): the definition by brute force, the vector env
equal to single envs, copies, and clear errors."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from helpers import step_alike

import sweep_env  # noqa: F401
from sweep_env.config import SweepConfig
from sweep_env.observations import EGO_SCALES, FREE

FRONTIER = ("swept", "obstacle", "unknown", "frontier")
SMALL = {"field_size": 120, "n_obstacles": 3, "obstacle_size": (15, 30), "max_episode_steps": 150}


def brute_frontier(state: np.ndarray, known: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """Known free, unswept, with a swept 4-neighbour: the definition, over the whole map."""
    s, k = state.reshape(shape) == 2, known.reshape(shape) == FREE
    near = np.zeros(shape, dtype=bool)
    near[1:] |= s[:-1]
    near[:-1] |= s[1:]
    near[:, 1:] |= s[:, :-1]
    near[:, :-1] |= s[:, 1:]
    return (k & ~s & near).reshape(-1)


def test_the_frontier_is_its_definition_at_every_step_and_scale():
    env = gym.make("SweepField-v0", obs_mode="egocentric", ego_channels=FRONTIER, **SMALL)
    plain = gym.make("SweepField-v0", obs_mode="egocentric", **SMALL)  # the same episode, three channels
    obs, _ = env.reset(seed=2)
    plain.reset(seed=2)
    assert env.observation_space["maps"].shape == (12, 36, 36)
    u = env.unwrapped
    rng = np.random.default_rng(0)
    seen = 0
    for _ in range(120):
        a = int(rng.choice(3, p=[0.6, 0.2, 0.2]))
        obs, *_ = env.step(a)
        other, *_ = plain.step(a)
        ego, lay = u.ego, u.layout
        want = brute_frontier(u.field.state, ego.known, lay.shape)
        assert np.array_equal(ego.frontier.astype(bool), want)
        rows, cols = np.divmod(np.flatnonzero(want), lay.stride)
        for s, c in ego.counts.items():  # the block counts are the flags' sums
            expect = np.zeros_like(c["frontier"])
            np.add.at(expect, (rows // s, cols // s), 1)
            assert np.array_equal(c["frontier"], expect)
        maps = obs["maps"]
        assert np.array_equal(maps[[0, 1, 2, 4, 5, 6, 8, 9, 10]], other["maps"])  # the other channels unchanged
        seen += int(maps[3].any())
    assert seen > 50  # the robot sees a frontier around it on most steps


@pytest.mark.parametrize(
    "extra",
    [{}, {"sensor_noise": 3.0, "swept_flip_prob": 0.2}, {"motion_noise": 1.0, "sensor_model": "ray"}],
)
def test_the_vector_env_shows_the_frontier_single_envs_show(extra):
    kwargs = {**SMALL, "obs_mode": "egocentric", "ego_channels": FRONTIER, "coverage_goal": 0.3, **extra}
    sync = gym.make_vec("SweepField-v0", num_envs=3, vectorization_mode="sync", **kwargs)
    native = gym.make_vec("SweepField-v0", num_envs=3, **kwargs)
    # a copy made after step 60 shows the same maps from there on
    _, ends = step_alike(sync, native, 200, (0.6, 0.2, 0.2), action_seed=1, copy_at=60)
    assert ends >= 2


def test_frontier_keywords_are_checked():
    with pytest.raises(ValueError, match="ego_channels must be"):
        SweepConfig(obs_mode="egocentric", ego_channels=("frontier",))
    with pytest.raises(ValueError, match="are channels of obs_mode='egocentric'"):
        SweepConfig(ego_channels=FRONTIER)
    assert len(EGO_SCALES) == 3
