"""The counter-based noise stream (sweep_env.noise): SplitMix64's reference values, purity, the distributions,
and what a noise-free env draws (nothing)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sweep_env import SweepFieldEnv, noise

SMALL = {"field_size": 120, "n_obstacles": 2, "obstacle_size": (15, 25)}


def test_the_bits_are_splitmix64():
    # SplitMix64 seeded with 0 (Vigna's reference generator): its first three outputs.
    assert [noise._bits(0, k) for k in range(3)] == [0xE220A8397B1DCDAF, 0x6E789E6AA1B965F4, 0x06C45D188009454F]


def test_a_draw_is_a_function_of_seed_step_robot_and_lane_only():
    u = noise.uniform(123, 45, 2, 6)
    assert u == noise.uniform(123, 45, 2, 6)
    others = {noise.uniform(124, 45, 2, 6), noise.uniform(123, 46, 2, 6), noise.uniform(123, 45, 3, 6)}
    assert u not in others and len(others) == 3 and 0.0 < u < 1.0
    # Lane 6 of robot 2 at step 45 is counter (45 * 16 + 2) * 8 + 6 = 5782.
    assert u == ((noise._bits(123, 5782) >> 11) + 0.5) * 2.0**-53


def test_box_muller_by_hand():
    u1, u2 = noise.uniform(9, 3, 0, 0), noise.uniform(9, 3, 0, 1)
    r = math.sqrt(-2.0 * math.log(u1))
    assert noise.normal_pair(9, 3, 0, 0) == (r * math.cos(2 * math.pi * u2), r * math.sin(2 * math.pi * u2))
    front, left = noise.normal_pair(9, 3, 0, 2)
    assert noise.sensor_normals(9, 3, 0) == (front, left, noise.normal_pair(9, 3, 0, 4)[0])


def test_the_deviates_are_standard_normal_and_the_flips_uniform():
    steps = np.arange(40_000)
    d = noise.deviates(np.full(len(steps), 2024, dtype=np.uint64), steps)
    for z in (d.z_len, d.z_ang, d.sensor[:, 0], d.sensor[:, 1], d.sensor[:, 2]):
        assert abs(z.mean()) < 0.02 and abs(z.std() - 1) < 0.02
        assert 0.040 < np.mean(np.abs(z) > 2) < 0.051  # 4.55 % beyond 2 sigma
    assert abs(np.corrcoef(d.z_len, d.z_ang)[0, 1]) < 0.02 and abs(np.corrcoef(d.sensor.T)[0, 1]) < 0.02
    assert abs(d.flip.mean() - 0.5) < 0.01 and 0.095 < np.mean(d.flip < 0.1) < 0.105


def test_a_noise_free_env_draws_no_noise_seed_and_a_noisy_one_one_per_episode():
    clean, noisy = SweepFieldEnv(**SMALL), SweepFieldEnv(**SMALL, sensor_noise=2.0)
    for env in (clean, noisy):
        env.reset(seed=5)
        for _ in range(50):
            env.step(0)
    state = clean.np_random.bit_generator.state
    assert state != noisy.np_random.bit_generator.state  # the noisy env drew its seed
    expected = np.random.default_rng(np.random.SeedSequence(5))  # gymnasium's seeding: one layout draw, nothing else
    assert clean.layout.field_size == 120 and noisy.field.noise_seed != 0
    layout_seed = int(expected.integers(0, 2**31))
    assert clean.field.layout_seed == layout_seed == noisy.field.layout_seed
    assert state == expected.bit_generator.state


@pytest.mark.parametrize("noise_kw", [{"sensor_noise": 4.0}, {"motion_noise": (1.0, 5.0)}, {"swept_flip_prob": 0.3}])
def test_the_same_seed_gives_the_same_noisy_episode(noise_kw):
    runs = []
    for _ in range(2):
        env = SweepFieldEnv(**SMALL, **noise_kw)
        out = [env.reset(seed=11)]
        for a in np.random.default_rng(0).integers(0, 3, size=200):
            out.append(env.step(int(a)))
        runs.append([(o[0], tuple(o[-1]["position"]), tuple(o[-1]["distances"])) for o in out])
    assert runs[0] == runs[1]
