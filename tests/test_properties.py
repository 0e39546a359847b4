"""Property-based: random keyword combinations and action sequences keep the env's invariants, and the native
vector env equals single envs bit for bit (hypothesis, from the ``dev`` extra)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import data_equivalence

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

import sweep_env  # noqa: E402, F401  (registers the ids)


@st.composite
def configs(draw) -> dict:
    r = draw(st.integers(3, 14))
    kwargs = {
        "field_size": draw(st.integers(max(60, 4 * r), 130)),
        "n_obstacles": draw(st.integers(0, 3)),
        "obstacle_size": (8, 20),
        "robot_radius": r,
        "step_length": draw(st.integers(1, 2 * r)),
        "theta": draw(st.sampled_from([0.0, 0.5, 0.9, 1.0])),
        "front_field": draw(st.sampled_from(["crescent", "footprint", "strip"])),
        "sensor_model": draw(st.sampled_from(["band", "ray"])),
        "obs_mode": draw(st.sampled_from(["discrete", "features", "egocentric"])),
        "coverage_goal": draw(st.sampled_from([0.3, 0.6, 0.8])),
        "layout_family": draw(st.sampled_from(["rects", "rects", "rooms", "corridors", "clutter", "floorplans"])),
        "theta_mode": draw(st.sampled_from(["fixed", "fixed", "local", "schedule"])),
        "min_working_fraction": 0.05,
        "max_layout_attempts": 200,
    }
    if draw(st.booleans()):
        kwargs["sensor_noise"] = draw(st.sampled_from([0.5, 3.0]))
    if draw(st.booleans()):
        kwargs["motion_noise"] = draw(st.sampled_from([(0.5, 0.0), (1.0, 10.0), (0.0, 30.0)]))
    if draw(st.booleans()):
        kwargs["swept_flip_prob"] = draw(st.sampled_from([0.1, 0.5]))
    return kwargs


@settings(max_examples=120, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(kwargs=configs(), actions=st.lists(st.integers(0, 2), min_size=1, max_size=200), seed=st.integers(0, 2**16))
def test_invariants_and_vector_equality(kwargs, actions, seed):
    try:
        sweep_env.SweepConfig(**kwargs)
        gym.make("SweepField-v0", **kwargs).reset(seed=seed)
    except sweep_env.LayoutError:
        hypothesis.assume(False)  # a drawn field where the task cannot be set: not this test's subject
    n = 2
    sync = gym.make_vec("SweepField-v0", num_envs=n, vectorization_mode="sync", max_episode_steps=60, **kwargs)
    native = gym.make_vec("SweepField-v0", num_envs=n, max_episode_steps=60, **kwargs)
    out = sync.reset(seed=seed)
    assert data_equivalence(out, native.reset(seed=seed), exact=True)
    envs = sync.unwrapped.envs
    noise_free = not kwargs.get("motion_noise") and kwargs["sensor_model"] == "band"
    ended = np.zeros(n, dtype=bool)
    prev = out[1]
    for t, a in enumerate(actions):
        act = np.array([a, (a + t) % 3])
        poses = [(e.unwrapped.field.x[0], e.unwrapped.field.y[0], e.unwrapped.field.heading[0]) for e in envs]
        step = sync.step(act)
        assert data_equivalence(step, native.step(act), exact=True), f"step {t}"
        _, reward, term, trunc, info = step
        for i in range(n):
            if ended[i]:  # the autoreset step: no transition
                continue
            assert -1.0 <= reward[i] <= 1.0
            assert info["coverage"][i] >= prev["coverage"][i]
            gain = info["coverage"][i] - prev["coverage"][i]
            assert info["coverage_gain"][i] == pytest.approx(gain, abs=1e-12)
            if info["collided"][i]:
                assert (info["position"][i] == prev["position"][i]).all() and info["heading"][i] == poses[i][2]
                assert reward[i] == -1.0
            if act[i] == 0 and noise_free:  # the move rule: blocked exactly when the front distance is shorter
                move = envs[i].unwrapped.field.body.move_length[poses[i][2]]
                front = prev["distances"][i][0] if not kwargs.get("sensor_noise") else None
                if front is not None:
                    assert bool(info["collided"][i]) == (front < move)
        ended = term | trunc
        prev = info
