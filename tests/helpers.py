"""What several test modules share: reference computations (by brute force, independent of the package) and the
side-by-side run of two vector envs that must step alike."""

from __future__ import annotations

import pickle
from collections.abc import Callable
from typing import Any

import numpy as np
from gymnasium.utils.env_checker import data_equivalence


def step_alike(
    sync: Any,
    native: Any,
    steps: int,
    p: tuple[float, float, float],
    *,
    action_seed: int,
    copy_at: int | None = None,
    check: Callable[[tuple], None] | None = None,
    sample: Callable[[np.random.Generator, int], np.ndarray] | None = None,
) -> tuple[int, int]:
    """Reset both vector envs with seed 0 and step them with the same random actions (probabilities ``p``, or
    ``sample(rng, num_envs)``), asserting equal results at every step; ``native`` is replaced by a pickled copy
    after step ``copy_at``, and ``check`` sees each of its steps. Returns (episodes terminated, episodes ended)."""
    assert data_equivalence(sync.reset(seed=0), native.reset(seed=0), exact=True)
    rng = np.random.default_rng(action_seed)
    terminated = ended = 0
    for t in range(steps):
        a = rng.choice(3, size=sync.num_envs, p=p) if sample is None else sample(rng, sync.num_envs)
        out, out2 = sync.step(a), native.step(a)
        assert data_equivalence(out, out2, exact=True), t
        if check is not None:
            check(out2)
        terminated += int(out[2].sum())
        ended += int((out[2] | out[3]).sum())
        if t == copy_at:
            native = pickle.loads(pickle.dumps(native))
    return terminated, ended


def disk(cx: int, cy: int, r: int = 10) -> set[tuple[int, int]]:
    """Cells (col, row) whose centres lie within r of cell (cx, cy): the footprint, by brute force."""
    return {
        (x, y)
        for x in range(cx - r, cx + r + 1)
        for y in range(cy - r, cy + r + 1)
        if (x - cx) ** 2 + (y - cy) ** 2 <= r * r
    }
