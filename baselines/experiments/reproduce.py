"""Running a reproduction: each stage of a :class:`~baselines.experiments.plan.Plan` through the resumable runner."""

from __future__ import annotations

import json
import os
import platform
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from baselines.experiments.jobs import Executor, execute, result_path
from baselines.experiments.plan import STAGES, Plan, plan_runs
from sweep_env.files import read_json, write_json


def machine_info(workers: int, ray: str | None) -> dict[str, Any]:
    """Versions, cores and the machine's CartPole-v1 rate, measured now (wall times are quoted beside it)."""
    import gymnasium

    from sweep_env.speed import cartpole_rate

    info = {
        "python": platform.python_version(),
        "platform": platform.platform(),
        "machine": platform.machine(),
        "cpus": os.cpu_count(),
        "numpy": np.__version__,
        "gymnasium": gymnasium.__version__,
        "workers": workers,
        "ray": ray,
        "cartpole_steps_per_s": round(cartpole_rate()),
    }
    for mod in ("torch", "stable_baselines3", "ray"):
        try:
            info[mod] = __import__(mod).__version__
        except ImportError:
            info[mod] = None
    return info


def reproduce(
    out: Path,
    plan: Plan,
    workers: int,
    ray: str | None,
    progress: bool = True,
    stages: Sequence[str] = STAGES,
) -> None:
    out.mkdir(parents=True, exist_ok=True)
    plan_path = out / "plan.json"
    if plan_path.exists():
        before = Plan.load(plan_path)  # fields added since take their defaults

        def as_json(p: Plan) -> Any:
            return json.loads(json.dumps(p.to_dict()))  # tuples and lists alike

        if as_json(before) != as_json(plan):
            raise ValueError(
                f"{out} holds a reproduction of plan {before.name!r} with other settings than this one "
                f"({plan.name!r}); use another --out, or the same options as before"
            )
    write_json(plan_path, plan.to_dict())
    timing_path = out / "timing.json"
    timing = (
        read_json(timing_path, "timing file", "delete it to start the timings anew") if timing_path.exists() else []
    )
    executor = Executor(workers, ray)
    runs = plan_runs(plan)
    for stage in stages:
        specs = list({s.key: s for _, s in runs[stage]}.values())
        before = sum(result_path(out / "runs", s.key).exists() for s in specs)
        machine = machine_info(workers, ray)  # before the stage: the CartPole rate of an idle machine
        t0 = time.perf_counter()
        execute(specs, out / "runs", executor, progress=progress)
        wall = time.perf_counter() - t0
        timing.append(
            {
                "stage": stage,
                "plan": plan.name,
                "runs": len(specs),
                "new_runs": len(specs) - before,
                "wall_seconds": round(wall, 1),
                "when": time.strftime("%Y-%m-%d %H:%M:%S"),
                **machine,
            }
        )
        write_json(timing_path, timing)
        print(f"stage {stage}: {timing[-1]['new_runs']} runs done in {wall:.0f} s", flush=True)
