"""Resumable execution of independent runs: one result file per run, on local processes or Ray.

A run is a :class:`RunSpec`: an agent, a trial and everything that decides its
result. Its key is a hash of exactly that, so changing a setting changes the
key and a stale result is never reused. The driver writes each finished run's
files atomically, its JSON last (the JSON is the mark of a finished run);
rerunning skips every run whose JSON exists. Workers return data instead of
writing, so Ray workers on other machines need no shared filesystem.
"""

from __future__ import annotations

import hashlib
import json
import math
import multiprocessing
import os
import socket
import tempfile
from collections.abc import Callable, Iterable
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from baselines.experiments.protocol import TrialRecord, run_trial
from baselines.experiments.registry import entry
from sweep_env.config import SweepConfig, config_keywords
from sweep_env.files import FolderLock, read_json, remove_stale_temps, write_bytes, write_json

# Bump when a code change alters what a run produces (2: issue 8's fidelity fixes; 3: the move rule, team ray sensing;
# 4: counter-based noise and the noisy move rule, which change noisy runs only).
RESULT_VERSION = 4
NOISE_FREE_VERSION = 3
"""The version in the keys of noise-free runs: version 4 changed nothing of them, so they keep their results."""


def result_version(env_kwargs: dict[str, Any]) -> int:
    """The result version a run's key holds: :data:`RESULT_VERSION` for a run with noise of any kind,
    :data:`NOISE_FREE_VERSION` for one without."""
    return RESULT_VERSION if SweepConfig(**config_keywords(env_kwargs)).noisy else NOISE_FREE_VERSION


def check_budget_factor(name: str, value: Any) -> None:
    """A multiple of the LCRS run's step budget (``RunSpec.budget_factor``): a number in (0, 1000], else a
    ValueError naming ``name``."""
    if (
        isinstance(value, bool)
        or not isinstance(value, int | float)
        or not (math.isfinite(value) and 0 < value <= 1000)
    ):
        raise ValueError(f"{name} must be in (0, 1000], got {value!r}")


@dataclass(frozen=True)
class RunSpec:
    """Everything that decides one run's result."""

    agent: str
    trial: int
    episodes: int
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    agent_kwargs: dict[str, Any] = field(default_factory=dict)
    """LCRSConfig fields of an LCRS variant, or hyperparameters of an SB3 agent."""
    robots: int = 1
    """Robots sweeping the field together (the multi-robot stage); 1 is SweepField-v0."""
    eval_episodes: int = 0
    budget_from: str | None = None
    """Key of the run whose ``budget_steps`` an SB3 run trains on (the LCRS run of its trial)."""
    sb3_steps: int | None = None
    budget_factor: float = 1.0
    """An SB3 run with ``budget_from`` trains on this many times that run's steps."""
    media: str | None = None
    """Write ``<media>.mp4`` and ``final_field_<media>.png`` of one frozen episode."""
    video: bool = True
    suite: dict[str, Any] | None = None
    """A benchmark run's settings (:class:`~baselines.experiments.generalize.SuiteRun`: experiments 6 and 9):
    tracks of a suite through ``sweep_env.benchmark.evaluate``; ``trial`` is then the seed."""

    def canonical(self) -> dict[str, Any]:
        fields = asdict(self)
        if fields["budget_factor"] == 1.0:  # the keys of runs from before the field existed stay valid
            del fields["budget_factor"]
        if fields["suite"] is None:  # nor do those from before the benchmark
            del fields["suite"]
        else:  # the benchmark's own version of its results
            from sweep_env.benchmark import SCHEMA

            fields["benchmark_schema"] = SCHEMA
        agent = entry(self.agent)
        if agent.env:  # the env keywords an agent brings decide its results too (the adaptive-theta LCRS)
            fields["agent_env"] = agent.env
        if agent.config:  # so do the learner settings it brings (the scale-grouped CNN)
            fields["agent_config"] = agent.config
        if agent.revision:  # a change to one agent's code: only its runs are done anew
            fields["agent_revision"] = agent.revision
        version = result_version({**self.env_kwargs, **agent.env})
        return json.loads(json.dumps({**fields, "version": version}, sort_keys=True))

    @property
    def key(self) -> str:
        text = json.dumps(self.canonical(), sort_keys=True, separators=(",", ":"))
        return f"{self.agent}-t{self.trial}-" + hashlib.sha256(text.encode()).hexdigest()[:16]


def _job(spec: RunSpec, budget: int | None) -> tuple[dict[str, Any], dict[str, bytes]]:
    """Run one spec in this process; return its record and media files as bytes."""
    if spec.suite is not None:
        from baselines.experiments.generalize import run_suite

        if spec.env_kwargs or spec.agent_kwargs or spec.episodes or spec.media:
            raise ValueError("a benchmark run (suite) takes its envs and episodes from the suite alone")
        return run_suite(spec.agent, spec.trial, spec.suite).to_dict(), {}
    with tempfile.TemporaryDirectory() as tmp:
        media = (Path(tmp), spec.media) if spec.media else None
        rec = run_trial(
            spec.agent,
            spec.trial,
            spec.episodes,
            spec.env_kwargs,
            agent_kwargs=spec.agent_kwargs,
            robots=spec.robots,
            eval_episodes=spec.eval_episodes,
            budget_steps=budget,
            media=media,
            video=spec.video,
        )
        files = {p.name: p.read_bytes() for p in Path(tmp).iterdir() if not p.name.startswith(".tmp-")}
    return rec.to_dict(), files


def result_path(folder: Path, key: str) -> Path:
    return folder / f"{key}.json"


def load_result(folder: Path, key: str) -> TrialRecord | None:
    path = result_path(folder, key)
    if not path.exists():
        return None
    remedy = "delete it and run again: that run is then done anew"
    data = read_json(path, "result file", remedy)
    try:
        return TrialRecord(**data["record"])
    except (TypeError, KeyError) as err:
        raise ValueError(f"{path} is not a result file of this version ({err!r}); {remedy}") from None


def check_reachable(address: str, timeout: float = 5.0) -> None:
    """Fail fast (ValueError naming the address) when a Ray ``host:port`` cannot be reached.

    Ray itself retries an unreachable address for minutes; ``auto`` is left to Ray, which fails at once
    when no cluster runs on this machine.
    """
    if address == "auto":
        return
    hostport = address.split("://", 1)[-1]
    host, sep, port = hostport.rpartition(":")
    if not sep or not port.isdigit():
        raise ValueError(f"--ray {address!r}: expected 'auto', 'local' or HOST:PORT (optionally ray://HOST:PORT)")
    try:
        socket.create_connection((host, int(port)), timeout=timeout).close()
    except OSError as err:
        raise ValueError(f"cannot reach a Ray cluster at --ray {address}: {err}") from None


def _exit_with(parent: int, threads: int) -> None:
    """Worker initializer: exit when the driver is gone (killed with SIGKILL, a pool's workers would wait for
    ever: each holds a writing end of its own call queue, so it never reads end-of-file), and run the parallel
    kernels on ``threads`` threads (the workers share the cores: the egocentric kernels ran 5x slower with
    numba's one thread per core in each of two workers on two cores, docs/design.md)."""
    import threading
    import time

    from sweep_env import kernels

    kernels.set_threads(min(threads, kernels.max_threads()))

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(1.0)
        os._exit(1)

    threading.Thread(target=watch, daemon=True, name="exit-with-driver").start()


def kernel_threads(workers: int, cores: int | None = None) -> int:
    """The parallel kernels' threads in each of ``workers`` processes sharing ``cores`` (default: the cores this
    process may run on, as numba counts them)."""
    if cores is None:
        cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    return max(1, cores // workers)


def _job_on_one_core(spec: RunSpec, budget: int | None) -> tuple[dict[str, Any], dict[str, bytes]]:
    """``_job`` as a Ray task of one CPU: the parallel kernels on one thread."""
    from sweep_env import kernels

    kernels.set_threads(1)
    return _job(spec, budget)


class Executor:
    """Runs ``_job`` calls inline, in local processes, or as Ray tasks."""

    def __init__(self, workers: int = 1, ray_address: str | None = None) -> None:
        if not (isinstance(workers, int) and workers >= 1):
            raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
        self.workers, self.ray_address = workers, ray_address

    def map(self, calls: list[tuple[RunSpec, int | None]], done: Callable[[RunSpec, tuple], None]) -> None:
        if not calls:
            return
        if self.ray_address is not None:
            self._ray(calls, done)
        elif self.workers == 1:
            for spec, budget in calls:
                done(spec, _job(spec, budget))
        else:
            ctx = multiprocessing.get_context("spawn")
            threads = kernel_threads(self.workers)
            with ProcessPoolExecutor(
                max_workers=self.workers, mp_context=ctx, initializer=_exit_with, initargs=(os.getpid(), threads)
            ) as pool:
                pending = {pool.submit(_job, s, b): s for s, b in calls}
                while pending:
                    finished, _ = wait(pending, return_when=FIRST_COMPLETED)
                    for f in finished:
                        done(pending.pop(f), f.result())

    def _ray(self, calls: list[tuple[RunSpec, int | None]], done: Callable[[RunSpec, tuple], None]) -> None:
        try:
            import ray
        except ImportError:
            raise ValueError("--ray needs Ray: pip install 'sweepfield[cluster]'") from None
        if not ray.is_initialized():
            if self.ray_address == "local":
                ray.init(num_cpus=self.workers, include_dashboard=False, log_to_driver=False)
            else:
                check_reachable(self.ray_address)
                try:
                    ray.init(address=self.ray_address, log_to_driver=False)
                except ConnectionError as err:
                    raise ValueError(f"cannot connect to a Ray cluster at --ray {self.ray_address}: {err}") from None
        remote = ray.remote(num_cpus=1)(_job_on_one_core)
        pending = {remote.remote(s, b): s for s, b in calls}
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                done(pending.pop(ref), ray.get(ref))


def execute(
    specs: Iterable[RunSpec],
    folder: str | os.PathLike[str],
    executor: Executor | None = None,
    progress: bool = False,
) -> dict[str, TrialRecord]:
    """Run every spec not already finished in ``folder``; return all their records by key.

    The folder is locked for the call (:class:`~sweep_env.files.FolderLock`): a second driver on it stops at once
    with :class:`~sweep_env.files.FolderBusy`, and the temp files a killed driver left are removed safely.
    """
    folder = Path(folder)
    with FolderLock(folder):
        remove_stale_temps(folder)  # left by a killed driver: never a result
        return _execute(list(specs), folder, executor or Executor(), progress)


def _execute(specs: list[RunSpec], folder: Path, executor: Executor, progress: bool) -> dict[str, TrialRecord]:
    specs = list({s.key: s for s in specs}.values())
    for s in specs:
        entry(s.agent)
    results = {s.key: r for s in specs if (r := load_result(folder, s.key)) is not None}
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(specs), initial=len(results), unit="run", smoothing=0.1)

    def done(spec: RunSpec, out: tuple[dict[str, Any], dict[str, bytes]]) -> None:
        record, files = out
        for name, data in files.items():
            write_bytes(folder / f"{spec.key}.{name}", data)
        write_json(
            result_path(folder, spec.key),
            {
                "version": spec.canonical()["version"],
                "key": spec.key,
                "spec": spec.canonical(),
                "record": record,
                "files": sorted(files),
            },
        )
        results[spec.key] = TrialRecord(**record)
        if bar is not None:
            bar.update(1)

    try:
        # Wave 1: runs that need nothing; wave 2: runs whose budget comes from a wave-1 run.
        first = [(s, s.sb3_steps) for s in specs if s.key not in results and s.budget_from is None]
        executor.map(first, done)
        second = []
        for s in specs:
            if s.key in results or s.budget_from is None:
                continue
            source = results.get(s.budget_from) or load_result(folder, s.budget_from)
            if source is None:
                raise ValueError(
                    f"run {s.key} takes its budget from run {s.budget_from}, which has no result: "
                    "run it first (sweepfield reproduce runs the paper stage before the deep one)"
                )
            second.append((s, round(source.budget_steps * s.budget_factor)))
        executor.map(second, done)
    finally:
        if bar is not None:
            bar.close()
    return results
