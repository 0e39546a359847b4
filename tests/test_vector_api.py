"""Gymnasium's vector API on the native vector env (get_attr, set_attr, call), and presets taking every keyword."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import data_equivalence
from helpers import step_alike

import sweep_env  # noqa: F401  (registers the ids)

TINY = {"field_size": 120, "n_obstacles": 2, "obstacle_size": (15, 25)}
ROOM = "\n".join(["." * 12] * 12)


def test_get_attr_and_call_answer_as_sync_vector_env_does():
    sync = gym.make_vec("SweepField-v0", num_envs=3, vectorization_mode="sync", render_mode="rgb_array", **TINY)
    native = gym.make_vec("SweepField-v0", num_envs=3, render_mode="rgb_array", **TINY)
    sync.reset(seed=0)
    native.reset(seed=0)
    for a in np.random.default_rng(0).integers(0, 3, (25, 3)):
        sync.step(a)
        native.step(a)
    for name in ("coverage", "lower_bound_steps", "render_mode"):
        assert native.get_attr(name) == sync.get_attr(name), name
    assert [c.field_size for c in native.get_attr("config")] == [120] * 3
    assert native.call("front_swept") == sync.call("front_swept")
    assert data_equivalence(native.call("render"), sync.call("render"), exact=True)
    assert [lay.obstacles.sum() for lay in native.get_attr("layout")] == [
        lay.obstacles.sum() for lay in sync.get_attr("layout")
    ]
    # Any attribute or method of the single env, not a fixed list of names: what SyncVectorEnv's sub-envs answer.
    for name in ("gain_max", "swept_mask", "working_mask", "lower_bound_steps"):
        assert data_equivalence(native.get_attr(name), sync.get_attr(name), exact=True), name
    assert native.call("get_keys_to_action") == sync.call("get_keys_to_action")
    with pytest.raises(AttributeError, match="has no attribute 'speed'"):
        native.get_attr("speed")
    before = native.get_attr("coverage")
    for name in ("reset", "step"):  # a sub-env shares the swept map: changing it behind the vector env is refused
        with pytest.raises(ValueError, match=rf"call\('{name}'\) would change the sub-envs.*envs\.{name}\(\)"):
            native.call(name)
    assert native.get_attr("coverage") == before


def test_set_attr_replaces_the_generators():
    envs = gym.make_vec("SweepField-v0", num_envs=2, **TINY)
    twin = gym.make_vec("SweepField-v0", num_envs=2, **TINY)
    envs.set_attr("np_random", [np.random.default_rng(4), np.random.default_rng(5)])
    assert data_equivalence(envs.reset(), twin.reset(seed=[4, 5]), exact=True)  # the same generators
    with pytest.raises(AttributeError, match="only 'np_random'"):
        envs.set_attr("theta", 0.5)
    with pytest.raises(ValueError, match="needs 2 numpy Generators"):
        envs.set_attr("np_random", [np.random.default_rng(0)])


@pytest.mark.parametrize("env_id", ["SweepField-Small-v0", "SweepField-Noisy-v0", "SweepField-Features-v0"])
def test_a_preset_takes_a_custom_map(env_id):
    """`layout=` replaces the preset's random-obstacle keywords; the preset's others still apply."""
    kwargs, _ = sweep_env.PRESETS[env_id]
    env = gym.make(env_id, layout=ROOM)
    cfg = env.unwrapped.config
    assert cfg.field_size == 120 and cfg.obstacle_grid is not None
    assert all(
        getattr(cfg, k) == v for k, v in kwargs.items() if k not in ("field_size", "n_obstacles", "obstacle_size")
    )
    env.reset(seed=0)
    vec = gym.make_vec(env_id, num_envs=2, layout=ROOM)
    assert vec.unwrapped.config.field_size == 120
    with pytest.raises(ValueError, match="cannot be combined with layout"):
        gym.make(env_id, layout=ROOM, n_obstacles=3)  # a keyword the user set still contradicts the map


def test_the_env_provides_a_key_map_for_keyboard_play():
    keys = gym.make("SweepField-v0").unwrapped.get_keys_to_action()
    assert sorted(set(keys.values())) == [0, 1, 2] and all(len(k) == 1 for k in keys)
    import pygame

    assert keys[(pygame.K_UP,)] == 0 and keys[(pygame.K_a,)] == 1 and keys[(pygame.K_RIGHT,)] == 2


@pytest.mark.parametrize("mode", ["discrete", "features", "egocentric"])
def test_same_step_autoreset_equals_sync_vector_env(mode):
    """autoreset_mode=SAME_STEP: a done env resets in the same step, its final obs and info in the infos."""
    same = gym.vector.AutoresetMode.SAME_STEP
    kwargs = {"layout": ROOM, "coverage_goal": 0.4, "obs_mode": mode, "max_episode_steps": 90, "sensor_noise": 2.0}
    sync = gym.make_vec("SweepField-v0", 3, vectorization_mode="sync", vector_kwargs={"autoreset_mode": same}, **kwargs)
    native = gym.make_vec("SweepField-v0", 3, autoreset_mode=same, **kwargs)
    assert native.metadata["autoreset_mode"] == same
    _, ends = step_alike(sync, native, 400, (0.6, 0.2, 0.2), action_seed=0)
    assert ends >= 6


def test_the_sb3_adapter_steps_as_dummy_vec_env_does_and_ppo_learns_through_it():
    pytest.importorskip("stable_baselines3")
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecMonitor

    from baselines.sb3 import SB3VecEnv

    kwargs = {"layout": ROOM, "coverage_goal": 0.4, "obs_mode": "features", "max_episode_steps": 80}
    ours = SB3VecEnv.make("SweepField-v0", 4, **kwargs)
    dummy = make_vec_env("SweepField-v0", n_envs=4, env_kwargs=kwargs)
    ours.seed(3)
    dummy.seed(3)
    assert data_equivalence(ours.reset(), dummy.reset(), exact=True)
    rng = np.random.default_rng(0)
    ends = 0
    for _ in range(300):
        a = rng.integers(0, 3, 4)
        (o1, r1, d1, i1), (o2, r2, d2, i2) = ours.step(a), dummy.step(a)
        assert data_equivalence((o1, r1, d1), (o2, r2, d2), exact=True)
        for k in np.flatnonzero(d1):
            ends += 1
            assert (i1[k]["terminal_observation"] == i2[k]["terminal_observation"]).all()
            assert i1[k]["TimeLimit.truncated"] == i2[k]["TimeLimit.truncated"]
            assert i1[k]["coverage"] == i2[k]["coverage"]  # the final step's info
    assert ends >= 4
    model = PPO("MlpPolicy", VecMonitor(ours), n_steps=64, batch_size=128, n_epochs=2, seed=0, device="cpu")
    model.learn(1024)
    assert model.num_timesteps >= 1024 and model._n_updates > 0 and len(model.ep_info_buffer) > 0


def test_the_sb3_adapter_passes_each_envs_options_and_calls_methods():
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.env_util import make_vec_env

    from baselines.sb3 import SB3VecEnv

    ours, dummy = SB3VecEnv.make("SweepField-v0", 3, **TINY), make_vec_env("SweepField-v0", n_envs=3, env_kwargs=TINY)
    for venv in (ours, dummy):
        venv.set_options([{"layout_seed": 11}, {"layout_seed": 22}, {"layout_seed": 33}])
        venv.reset()
    assert ours.get_attr("layout_seed") == dummy.get_attr("layout_seed") == [11, 22, 33]
    # env_method calls: S'_t as each robot stands, as DummyVecEnv's sub-envs compute it.
    assert ours.env_method("front_swept") == dummy.env_method("front_swept")
    assert ours.env_method("front_swept", indices=[2]) == dummy.env_method("front_swept", indices=[2])
    ours.set_options({"layout_seed": 7})
    ours.reset()
    assert ours.get_attr("layout_seed") == [7, 7, 7]
    ours.set_options([{"layout_seed": 5}, {}, {"layout_seed": 6}])  # the middle one draws its own
    ours.reset()
    assert ours.get_attr("layout_seed")[0::2] == [5, 6]
    with pytest.raises(AttributeError, match="not a method"):
        ours.env_method("coverage")
    with pytest.raises(AttributeError, match="has no attribute"):
        ours.get_attr("speed")
