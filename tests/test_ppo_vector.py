"""The reference trainer on the native vector env: GAE and NEXT_STEP autoreset, learning, seeds, files."""

from __future__ import annotations

import dataclasses
import json

import gymnasium as gym
import numpy as np
import pytest
import torch

from baselines.experiments.protocol import run_trial
from baselines.policies import RandomPolicy
from baselines.ppo_vector import PPOVector, PPOVectorConfig, _Scratch, gae
from sweep_env.runner import run_episode

TINY = {"field_size": 120, "n_obstacles": 2, "obstacle_size": (15, 25)}


def test_gae_by_hand():
    # One env, three steps: r = 1, 2, 3; V(s_0..s_3) = 0.5, 1, 1.5, 2; gamma 0.5, lambda 0.5.
    cfg = PPOVectorConfig(gamma=0.5, gae_lambda=0.5)
    r = torch.tensor([[1.0], [2.0], [3.0]])
    v = torch.tensor([[0.5], [1.0], [1.5], [2.0]])
    zero = torch.zeros(3, 1)
    # No end: delta = 1.0, 1.75, 2.5; A_2 = 2.5, A_1 = 1.75 + .25 * 2.5 = 2.375, A_0 = 1 + .25 * 2.375 = 1.59375
    assert gae(r, v, zero, zero, cfg)[:, 0].tolist() == [1.59375, 2.375, 2.5]
    # Terminated at step 1 (the goal): no bootstrap there, no recursion across it: delta_1 = 2 - 1 = 1.
    ended = torch.tensor([[0.0], [1.0], [0.0]])
    assert gae(r, v, ended, ended, cfg)[:, 0].tolist() == [1.25, 1.0, 2.5]
    # Truncated at step 1: bootstrapped from V(s_2) (its last observation), the recursion still cut.
    assert gae(r, v, ended, zero, cfg)[:, 0].tolist() == [1.4375, 1.75, 2.5]


def test_reset_steps_are_not_transitions():
    # Episodes cut at 5 steps: every 6th step of an env is NEXT_STEP's reset step, masked out, not counted.
    cfg = PPOVectorConfig(num_envs=3, num_steps=24, env_kwargs={**TINY, "max_episode_steps": 5})
    agent = PPOVector(cfg, seed=0)
    episodes = agent.learn(24 * 3)
    assert len(episodes) == 3 * 4 and all(e.steps == 5 and e.truncated for e in episodes)
    valid = agent.last_valid
    assert valid.shape == (24, 3)
    assert (~valid[:, 0]).nonzero()[0].tolist() == [5, 11, 17, 23]


def test_same_seed_same_training_bit_for_bit():
    cfg = PPOVectorConfig(num_envs=4, num_steps=32, env_kwargs=TINY)
    a, b, c = PPOVector(cfg, seed=3), PPOVector(cfg, seed=3), PPOVector(cfg, seed=4)
    for agent in (a, b, c):
        agent.learn(4 * 32 * 2)
    wa, wb, wc = (torch.cat([p.flatten() for p in x.net.parameters()]) for x in (a, b, c))
    assert torch.equal(wa, wb) and not torch.equal(wa, wc)


def test_minibatch_buffers_hold_the_same_scaled_maps_as_fresh_tensors():
    # The update scales each minibatch's maps into one reused buffer (no page faults per minibatch): its rows
    # must be exactly maps / 255 of the rows asked for, whatever the previous minibatch left there.
    space = gym.make("SweepField-Egocentric-v0").observation_space
    scratch = _Scratch(space, 4, 10, torch.device("cpu"))
    gen = torch.Generator().manual_seed(0)
    flat = {
        "maps": torch.randint(0, 256, (30, *space["maps"].shape), dtype=torch.uint8, generator=gen),
        "features": torch.rand(30, space["features"].shape[0], generator=gen),
    }
    for rows in (torch.arange(10), torch.tensor([29, 3, 3, 17])):
        got = scratch.minibatch(flat, rows, torch.device("cpu"))
        assert got["maps"].data_ptr() == scratch.mb.data_ptr() and len(got["maps"]) == len(rows)
        assert torch.equal(got["maps"], flat["maps"][rows].to(torch.float32) / 255.0)
        assert torch.equal(got["features"], flat["features"][rows])


def test_learns_half_of_randoms_steps_on_the_small_field():
    # The target: half of the random policy's steps to 80 % on SweepField-Small-v0.
    import gymnasium as gym

    env = gym.make("SweepField-Small-v0", obs_mode="features")
    rand = np.mean([run_episode(env, RandomPolicy(seed=s), seed=s).steps for s in range(10)])
    agent = PPOVector(PPOVectorConfig(), seed=0, env_id="SweepField-Small-v0")
    episodes = agent.learn(150_000)
    last = [e.steps for e in episodes[-30:]]
    assert all(e.terminated for e in episodes[-30:])
    assert np.mean(last) < 0.5 * rand, (np.mean(last), rand)


def test_save_load_acts_the_same(tmp_path):
    cfg = PPOVectorConfig(obs_mode="egocentric", num_envs=2, num_steps=16, env_kwargs=TINY)
    agent = PPOVector(cfg, seed=1)
    agent.learn(32)
    path = tmp_path / "model.pt"
    agent.save(path)
    assert [p.name for p in tmp_path.iterdir()] == ["model.pt"]  # no temp file left
    loaded = PPOVector.load(path, deterministic=True)
    agent.deterministic = True
    assert loaded.envs.unwrapped.config == agent.envs.unwrapped.config
    assert loaded.num_timesteps == agent.num_timesteps == 32
    import gymnasium as gym

    env = gym.make("SweepField-v0", **cfg.env())
    obs, _ = env.reset(seed=0)
    for _ in range(20):
        a = agent.act(obs)
        assert loaded.act(obs) == a
        obs, *_ = env.step(a)


def test_bad_files_and_configs_are_clear_errors(tmp_path):
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"not a model")
    with pytest.raises(ValueError, match="is not a ppo_vector model"):
        PPOVector.load(junk)
    with pytest.raises(ValueError, match="does not exist"):
        PPOVector.load(tmp_path / "missing.pt")
    with pytest.raises(ValueError, match="obs_mode must be one of 'features', 'egocentric'"):
        PPOVectorConfig(obs_mode="discrete")
    with pytest.raises(ValueError, match=r"num_envs must be an integer \[1, 4096\]"):
        PPOVectorConfig(num_envs=0)
    with pytest.raises(ValueError, match="must match obs_mode"):
        PPOVectorConfig(env_kwargs={"obs_mode": "egocentric"})
    with pytest.raises(ValueError, match="total_timesteps"):
        PPOVector(PPOVectorConfig(num_envs=1, env_kwargs=TINY)).learn(0)


def test_protocol_runs_it_on_a_budget():
    def run():
        env = {**TINY, "max_episode_steps": 300}
        return run_trial(
            "ppo_vector", 0, 1, env, budget_steps=3000, eval_episodes=2, agent_kwargs={"num_envs": 4, "num_steps": 64}
        )

    rec, again = run(), run()
    assert rec.budget_steps == 3072  # whole rollouts: 12 x 4 x 64
    assert len(rec.eval_episodes) == 2 and rec.episodes
    assert again.episodes == rec.episodes and again.eval_episodes == rec.eval_episodes


def test_it_refuses_same_step_autoreset_and_leaves_the_process_torch_state_alone():
    import torch
    from gymnasium.vector import AutoresetMode

    for mode in (AutoresetMode.SAME_STEP, "SameStep"):
        with pytest.raises(ValueError, match="autoreset_mode.*NEXT_STEP"):
            PPOVectorConfig(env_kwargs={"autoreset_mode": mode})
    PPOVectorConfig(env_kwargs={"autoreset_mode": AutoresetMode.NEXT_STEP})  # the mode it is written for
    torch.manual_seed(123)
    expected = torch.rand(3)
    torch.manual_seed(123)
    threads = torch.get_num_threads()
    torch.set_num_threads(2)
    agent = PPOVector(PPOVectorConfig(num_envs=2, num_steps=8, threads=1), seed=5, env_id="SweepField-Small-v0")
    agent.learn(16)
    agent.act_batch(agent.envs.reset(seed=0)[0])
    assert torch.rand(3).equal(expected) and torch.get_num_threads() == 2
    torch.set_num_threads(threads)


def test_the_initial_weights_do_not_follow_the_process_thread_count():
    # Orthogonal init's QR rounds differently on 1 and 2 threads: weights drawn on the process's count changed
    # with a torch.set_num_threads(1) before the trainer (or an SB3 run earlier in the same worker).
    import torch

    threads = torch.get_num_threads()
    cfg = PPOVectorConfig(obs_mode="egocentric", num_envs=1)
    weights = []
    try:
        for n in (1, 2):
            torch.set_num_threads(n)
            agent = PPOVector(cfg, seed=7, env_id="SweepField-Small-v0")
            weights.append(torch.cat([p.detach().flatten() for p in agent.net.parameters()]))
            assert torch.get_num_threads() == n  # and the count is left as it was
    finally:
        torch.set_num_threads(threads)
    assert torch.equal(*weights)


def test_resume_is_reproducible_and_draws_fresh_envs(tmp_path):
    """What docs say resume means: the weights, optimizer and step count go on; the envs and the generator are
    seeded from (seed, steps trained), so two resumes agree bit for bit and neither replays the first segment."""
    cfg = PPOVectorConfig(num_envs=2, num_steps=64, env_kwargs={**TINY, "coverage_goal": 0.1})
    agent = PPOVector(cfg, seed=3)
    first = [(e.steps, e.ret) for e in agent.learn(256)]
    agent.save(tmp_path / "m.pt")
    a, b = PPOVector.load(tmp_path / "m.pt"), PPOVector.load(tmp_path / "m.pt")
    ra, rb = ([(e.steps, e.ret) for e in x.learn(256)] for x in (a, b))
    assert ra == rb and len(ra) > 3 and a.num_timesteps == 512
    for pa, pb in zip(a.net.parameters(), b.net.parameters(), strict=True):
        assert torch.equal(pa, pb)
    fresh = PPOVector(cfg, seed=3)
    assert [(e.steps, e.ret) for e in fresh.learn(256)] == first  # a fresh agent replays the first segment
    assert ra != first  # a resumed one does not


def test_scale_encoder_convolves_each_scale_on_its_own_with_shared_weights(tmp_path):
    import gymnasium as gym

    from baselines.ppo_vector import ActorCritic, ScaleEncoder
    from sweep_env.observations import EGO_SCALES

    space = gym.make("SweepField-v0", obs_mode="egocentric", **TINY).observation_space
    c, h, w = space["maps"].shape
    enc = ScaleEncoder(c, h, w)
    maps = torch.rand(2, c, h, w)
    per = c // len(EGO_SCALES)
    whole = enc.conv(maps.reshape(2 * len(EGO_SCALES), per, h, w)).reshape(2, len(EGO_SCALES), -1)
    for k in range(len(EGO_SCALES)):  # scale k's features depend on scale k's channels only
        alone = enc.conv(maps[:, k * per : (k + 1) * per])
        assert torch.equal(whole[:, k], alone.reshape(2, -1))
    per_scale = [enc.conv(maps[:, k * per : (k + 1) * per]).flatten(1) for k in range(len(EGO_SCALES))]
    assert torch.equal(enc(maps), enc.merge(torch.cat(per_scale, 1)))
    assert enc(maps).shape == (2, 128)
    assert ActorCritic(space, cnn="scales").encode(
        {"maps": torch.zeros(1, c, h, w, dtype=torch.uint8), "features": torch.zeros(1, 7)}
    ).shape == (1, 128 + 7)
    with pytest.raises(ValueError, match="cnn must be one of 'auto', 'scales', 'plain'"):
        PPOVectorConfig(cnn="resnet")
    # "auto", the default: the scale-grouped CNN for the maps, nothing (recorded as "plain") for the features
    ego = PPOVectorConfig(obs_mode="egocentric")
    assert ego.cnn == "auto" and ego.encoder == "scales" and PPOVectorConfig().encoder == "plain"
    assert dataclasses.replace(ego, obs_mode="features").encoder == "plain"  # "auto" follows the mode
    assert dataclasses.replace(PPOVectorConfig(), obs_mode="egocentric").encoder == "scales"
    with pytest.raises(ValueError, match="cnn='scales' encodes the egocentric maps"):
        PPOVectorConfig(cnn="scales")
    # the network is saved with the model and restored: "auto" as the network it stood for
    agent = PPOVector(dataclasses.replace(ego, num_envs=2, num_steps=8, env_kwargs=TINY))
    agent.learn(16)
    agent.save(tmp_path / "m.pt")
    loaded = PPOVector.load(tmp_path / "m.pt")
    assert loaded.config.cnn == "scales" and isinstance(loaded.net.cnn, ScaleEncoder)
    # a model saved before the config had `cnn` (before 0.4) has the plain CNN, whatever today's default
    plain = PPOVector(dataclasses.replace(ego, cnn="plain", num_envs=2, num_steps=8, env_kwargs=TINY))
    plain.save(tmp_path / "p.pt")
    data = torch.load(tmp_path / "p.pt", weights_only=True)
    data["config"] = json.dumps({k: v for k, v in json.loads(data["config"]).items() if k != "cnn"})
    torch.save(data, tmp_path / "old.pt")
    old = PPOVector.load(tmp_path / "old.pt")
    assert old.config.cnn == "plain" and isinstance(old.net.cnn, torch.nn.Sequential)


def test_device_auto_takes_the_cpu_here_and_cuda_without_one_is_a_clear_error():
    agent = PPOVector(PPOVectorConfig(num_envs=2, num_steps=8, env_kwargs=TINY, device="auto"))
    want = "cuda" if torch.cuda.is_available() else "cpu"
    assert agent.device.type == want and next(agent.net.parameters()).device.type == want
    cpu = PPOVector(PPOVectorConfig(num_envs=2, num_steps=8, env_kwargs=TINY, device="cpu"))
    assert next(cpu.net.parameters()).device.type == "cpu"
    with pytest.raises(ValueError, match="device must be one of 'auto', 'cpu', 'cuda'"):
        PPOVectorConfig(device="tpu")
    if not torch.cuda.is_available():
        with pytest.raises(ValueError, match="device='cuda' but torch finds no CUDA device"):
            PPOVectorConfig(device="cuda")


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device")
def test_it_trains_and_acts_on_cuda(tmp_path):
    agent = PPOVector(PPOVectorConfig(obs_mode="egocentric", num_envs=2, num_steps=8, env_kwargs=TINY, device="cuda"))
    agent.learn(16)
    agent.save(tmp_path / "m.pt")
    cpu = PPOVector.load(tmp_path / "m.pt", device="cpu")
    assert next(cpu.net.parameters()).device.type == "cpu" and cpu.num_timesteps == 16


def test_scale_channels_size_the_second_convolution_and_are_saved(tmp_path):
    narrow = PPOVectorConfig(obs_mode="egocentric", num_envs=2, num_steps=8, env_kwargs=TINY, scale_channels=8)
    agent = PPOVector(narrow)
    conv, merge = agent.net.cnn.conv[2], agent.net.cnn.merge[0]
    per_scale = conv(torch.zeros(1, 8, 9, 9)).numel()  # 8 channels over the 4 x 4 positions of a 36-cell map
    assert conv.out_channels == 8 and per_scale == 8 * 4 * 4 and merge.in_features == 3 * per_scale
    assert PPOVector(dataclasses.replace(narrow, scale_channels=16)).net.cnn.merge[0].in_features == 3 * 16 * 16
    agent.save(tmp_path / "n.pt")
    assert PPOVector.load(tmp_path / "n.pt").net.cnn.conv[2].out_channels == 8
    with pytest.raises(ValueError, match=r"scale_channels must be an integer \[1, 256\]"):
        dataclasses.replace(narrow, scale_channels=0)
    with pytest.raises(ValueError, match="scale_channels=8 sizes the scale-grouped CNN: it needs obs_mode='egocen"):
        dataclasses.replace(narrow, cnn="plain")
    with pytest.raises(ValueError, match="here obs_mode='features', cnn='auto'"):
        PPOVectorConfig(scale_channels=8)
    # a model saved before the config had `scale_channels` has 16 channels per scale
    data = torch.load(tmp_path / "n.pt", weights_only=True)
    saved = {k: v for k, v in json.loads(data["config"]).items() if k != "scale_channels"}
    data["config"] = json.dumps(saved)
    data["state_dict"] = PPOVector(dataclasses.replace(narrow, scale_channels=16)).net.state_dict()
    torch.save(data, tmp_path / "old.pt")
    assert PPOVector.load(tmp_path / "old.pt").net.cnn.conv[2].out_channels == 16
