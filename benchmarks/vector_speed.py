"""Env-steps/s of ``gym.make_vec("SweepField-v0", num_envs=N)``: native (NumPy-batched) against Gymnasium's
``vectorization_mode="sync"``, at N = 1, 8, 64, 256, in one process. Printed, not asserted:

    python benchmarks/vector_speed.py [--steps 20000] [--env-id SweepField-v0] [--layout-seed S]

With Stable-Baselines3 installed it also prints, at N = 16, ``baselines.sb3.SB3VecEnv`` (the native env as an
SB3 VecEnv) against SB3's ``make_vec_env`` (a DummyVecEnv of single envs).

Uniform-random actions, autoresetting as the vector envs do; each figure is the best of ``--rounds`` runs
(``--target-rounds``, 5 by default, for the targets' table), the cases taking turns so all see the same
machine state. The default field draws a new layout at every episode (as SweepField-v0 does);
``--layout-seed`` pins one.
"""

from __future__ import annotations

import argparse
import platform
import time
import tracemalloc

import gymnasium as gym
import numpy as np

import sweep_env  # noqa: F401  (registers the ids)
from sweep_env import kernels
from sweep_env.layout import LAYOUT_CACHE
from sweep_env.speed import cartpole_rate


def rate(envs: gym.vector.VectorEnv, env_steps: int, seed: int) -> float:
    n = envs.num_envs
    batches = max(1, env_steps // n)
    actions = np.random.default_rng(seed).integers(0, envs.single_action_space.n, size=(batches, n))
    envs.reset(seed=seed)
    t0 = time.perf_counter()
    for a in actions:
        envs.step(a)
    return batches * n / (time.perf_counter() - t0)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--steps", type=int, default=20_000, help="env-steps per measurement (at least one batch)")
    p.add_argument("--sizes", type=int, nargs="+", default=[1, 8, 64, 256])
    p.add_argument("--env-id", default="SweepField-v0")
    p.add_argument("--layout-seed", type=int, default=None)
    p.add_argument("--rounds", type=int, default=2)
    p.add_argument(
        "--target-rounds",
        type=int,
        default=5,
        help="rounds of the targets' table (best of them; the parity ratios also as the median of paired rounds)",
    )
    args = p.parse_args()
    kw = {} if args.layout_seed is None else {"layout_seed": args.layout_seed}
    print(
        f"python {platform.python_version()}, numpy {np.__version__}, gymnasium {gym.__version__}, {platform.machine()}"
    )
    print(f"CartPole-v1 (one env): {cartpole_rate():.0f} steps/s")
    print(f"{args.env_id} {kw or '(a new layout every episode)'}, uniform-random actions, env-steps/s:")
    print(f"{'N':>5s} {'native':>12s} {'sync':>12s} {'native / sync':>14s}")
    for n in args.sizes:
        native = gym.make_vec(args.env_id, num_envs=n, **kw)
        sync = gym.make_vec(args.env_id, num_envs=n, vectorization_mode="sync", **kw)
        best = [0.0, 0.0]
        for r in range(args.rounds):
            for i, envs in enumerate((native, sync)):
                best[i] = max(best[i], rate(envs, max(args.steps, n), seed=r))
        print(f"{n:5d} {best[0]:12.0f} {best[1]:12.0f} {best[0] / best[1]:14.1f}", flush=True)
    targets(args.steps, args.target_rounds)
    try:
        from stable_baselines3.common.env_util import make_vec_env

        from baselines.sb3 import SB3VecEnv
    except ImportError:
        return
    ours, dummy = SB3VecEnv.make(args.env_id, 16, **kw), make_vec_env(args.env_id, n_envs=16, env_kwargs=kw)
    best = [0.0, 0.0]
    for r in range(args.rounds):
        for i, venv in enumerate((ours, dummy)):
            best[i] = max(best[i], sb3_rate(venv, max(args.steps, 16), seed=r))
    print(
        f"SB3 VecEnv, N = 16: SB3VecEnv {best[0]:.0f}, DummyVecEnv {best[1]:.0f} env-steps/s ({best[0] / best[1]:.1f}x)"
    )


def targets(steps: int, rounds: int) -> None:
    """The deep-RL issue's targets at N = 64, measured side by side in this run (best of ``rounds``)."""
    n = 64
    cases = {
        "CartPoleVectorEnv (Gymnasium's NumPy batching)": ("CartPole-v1", {}),
        "SweepField-v0": ("SweepField-v0", {}),
        "SweepField-Noisy-v0": ("SweepField-Noisy-v0", {}),
        "SweepField-Egocentric-v0": ("SweepField-Egocentric-v0", {}),
    }
    if kernels.AVAILABLE:  # the default backend is then the compiled one: the NumPy path beside it
        cases["SweepField-v0, backend='numpy'"] = ("SweepField-v0", {"backend": "numpy"})
        cases["SweepField-Egocentric-v0, backend='numpy'"] = ("SweepField-Egocentric-v0", {"backend": "numpy"})
    envs = {
        k: gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **kw)
        for k, (env_id, kw) in cases.items()
    }
    seen: dict[str, list[float]] = {k: [] for k in (*cases, "single")}
    for r in range(rounds):  # the single CartPole-v1 in the same rounds: a ratio's sides from one machine state
        for k, e in envs.items():
            seen[k].append(rate(e, max(steps, n), seed=r))
        seen["single"].append(cartpole_rate())
    best = {k: max(seen[k]) for k in cases}
    single = max(seen["single"])
    cart, plain = best["CartPoleVectorEnv (Gymnasium's NumPy batching)"], best["SweepField-v0"]

    def paired(a: str, b: str) -> str:  # the median over rounds of a's rate / b's in the same round
        return f"median of the {rounds} rounds' own ratios {np.median(np.divide(seen[a], seen[b])):.2f}"

    backend = "numba kernels" if kernels.AVAILABLE else "NumPy (numba not installed)"
    threads = kernels.threads()
    print(f"targets at N = {n}, env-steps/s (best of {rounds}), default backend: {backend}, {threads} threads:")
    for k, v in best.items():
        print(f"  {k:48s} {v:10.0f}")
    ego = best["SweepField-Egocentric-v0"]
    print(f"  single CartPole-v1 (random actions)              {single:10.0f}  (best of the same rounds)")
    cp = "CartPoleVectorEnv (Gymnasium's NumPy batching)"
    print(
        f"  SweepField-v0 / CartPoleVectorEnv:       {plain / cart:5.2f}   (target >= 1.0; "
        f"{paired('SweepField-v0', cp)})"
    )
    noisy = best["SweepField-Noisy-v0"] / plain
    print(f"  Noisy / SweepField-v0:                   {noisy:5.2f}   (target >= 0.7)")
    print(
        f"  Egocentric / single CartPole-v1:         {ego / single:5.2f}   (target >= 0.35; "
        f"{paired('SweepField-Egocentric-v0', 'single')})"
    )
    print(f"  memory per env, drawing new layouts:     {memory_per_env() / 2**20:5.2f} MB (target <= 2)")
    if kernels.AVAILABLE:
        numpy_plain = best["SweepField-v0, backend='numpy'"]
        print(
            f"  SweepField-v0 / CartPoleVectorEnv, NumPy: {numpy_plain / cart:5.2f}   "
            f"(the kernels: {plain / numpy_plain:.2f} x the NumPy path)"
        )


def memory_per_env(small: int = 8, large: int = 64, steps: int = 300) -> float:
    """Bytes per env of SweepField-v0's vector env (new layout each episode): the traced NumPy and Python memory
    held after ``steps`` random steps at ``large`` envs, less that at ``small`` envs, over the difference. The
    process-wide cache of built layouts (``sweep_env.layout.LAYOUT_CACHE``, bounded at 256 MB whatever N) is
    not counted: it is emptied before each run and its bytes are subtracted."""
    held = {}
    for n in (small, large):
        LAYOUT_CACHE.items.clear()
        LAYOUT_CACHE.bytes = 0
        tracemalloc.start()
        envs = gym.make_vec("SweepField-v0", num_envs=n, vectorization_mode="vector_entry_point")
        envs.reset(seed=0)
        rng = np.random.default_rng(0)
        for _ in range(steps):
            envs.step(rng.integers(0, 3, size=n))
        held[n] = tracemalloc.get_traced_memory()[0] - LAYOUT_CACHE.bytes
        tracemalloc.stop()
        envs.close()
        del envs
    return (held[large] - held[small]) / (large - small)


def sb3_rate(venv, env_steps: int, seed: int) -> float:
    """Env-steps/s of an SB3 VecEnv under uniform-random actions."""
    n = venv.num_envs
    batches = max(1, env_steps // n)
    actions = np.random.default_rng(seed).integers(0, 3, size=(batches, n))
    venv.seed(seed)
    venv.reset()
    t0 = time.perf_counter()
    for a in actions:
        venv.step(a)
    return batches * n / (time.perf_counter() - t0)


if __name__ == "__main__":
    main()
