"""Versioned JSON checkpoints of an LCRS agent: plain data only (never pickle), written atomically."""

from __future__ import annotations

import json
import math
import os
from collections import deque
from os import PathLike
from typing import TYPE_CHECKING, Any

from lcrs_agent.config import LCRSConfig
from lcrs_agent.generation import Experience
from lcrs_agent.macro import MacroSet, macro_lengths

if TYPE_CHECKING:
    from lcrs_agent.agent import LCRSAgent

FORMAT = "lcrs-agent"
VERSION = 1


class CheckpointError(ValueError):
    """A checkpoint file that is corrupt, of another format, or of another version."""


def read_json(path: str | PathLike[str]) -> dict[str, Any]:
    try:
        with open(path, encoding="utf-8") as f:
            data = json.load(f)
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise CheckpointError(
            f"{os.fspath(path)} is not a valid checkpoint: corrupt JSON ({err}); it may be truncated: "
            "train again into a new --out"
        ) from None
    except IsADirectoryError:
        raise CheckpointError(f"{os.fspath(path)} is a folder, not a checkpoint file (OUT/agent.json)") from None
    except FileNotFoundError:
        raise CheckpointError(f"{os.fspath(path)} does not exist; give the agent.json a training run wrote") from None
    if not isinstance(data, dict):
        raise CheckpointError(f"{os.fspath(path)} is not a valid checkpoint: top level is not an object")
    return data


def to_dict(agent: LCRSAgent, metadata: dict[str, Any]) -> dict[str, Any]:
    version, internal, gauss = agent.rng.getstate()
    return {
        "format": FORMAT,
        "version": VERSION,
        "n_states": agent.n_states,
        "n_actions": agent.n_actions,
        "config": agent.config.to_dict(),
        # Creation order is M(s)'s order, which selection depends on; children are ids (sharing kept).
        "macros": [[m.id, m.state, m.action, m.q, [c.id for c in m.children.values()]] for m in agent.macros],
        "history": [[e.macro.id, e.k, e.ret, e.terminal] for e in agent.history],
        "u": agent.u,
        "applied": agent.applied,
        "episodes": agent.episodes,
        "total_steps": agent.total_steps,
        "generated": dict(agent.generated),
        "rng": [version, list(internal), gauss],
        "metadata": metadata,
    }


def _need(cond: bool, what: str) -> None:
    if not cond:
        raise CheckpointError(f"corrupt checkpoint: {what}")


def _is_int(v: Any, lo: int = 0, hi: int | None = None) -> bool:
    return isinstance(v, int) and not isinstance(v, bool) and v >= lo and (hi is None or v < hi)


def _is_num(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def from_dict(cls: type[LCRSAgent], data: dict[str, Any]) -> LCRSAgent:
    if data.get("format") != FORMAT:
        raise CheckpointError(f"not an LCRS checkpoint (format {data.get('format')!r}, expected {FORMAT!r})")
    if data.get("version") != VERSION:
        raise CheckpointError(f"unsupported checkpoint version {data.get('version')!r}; this build reads {VERSION}")
    for key in ("n_states", "n_actions", "config", "macros", "history", "u", "episodes", "total_steps", "rng"):
        _need(key in data, f"missing {key!r}")
    ns, na = data["n_states"], data["n_actions"]
    _need(_is_int(ns, 1) and _is_int(na, 1), "n_states/n_actions must be positive integers")
    cfg_data = data["config"]
    _need(isinstance(cfg_data, dict), "config is not an object")
    try:
        config = LCRSConfig(**cfg_data)
    except (TypeError, ValueError) as err:
        raise CheckpointError(f"corrupt checkpoint: bad config ({err})") from None

    agent = cls(ns, na, config)
    macros = agent.macros
    rows = data["macros"]
    _need(isinstance(rows, list) and len(rows) >= ns * na, "macro list shorter than the Step 0 rules")
    n = len(rows)
    for i, row in enumerate(rows):
        _need(isinstance(row, list) and len(row) == 5, f"macro entry {i} malformed")
        mid, s, a, q, kids = row
        _need(mid == i and _is_int(s, 0, ns) and _is_int(a, 0, na) and _is_num(q), f"macro entry {i} malformed")
        _need(isinstance(kids, list) and all(_is_int(k, 0, n) for k in kids), f"macro {i} has bad children")
        if i < ns * na:
            _need((s, a) == (i // na, i % na), f"macro {i} is not the Step 0 rule ({i // na}, {i % na})")
            macros.macros[i].q = float(q)
        else:
            macros._new(s, a, float(q))
    for i, (_, _, _, _, kids) in enumerate(rows):
        m = macros.macros[i]
        for k in kids:
            child = macros.macros[k]
            _need(child.state not in m.children, f"macro {i} has two children with state {child.state}")
            m.children[child.state] = child
            child.parents.append(m)
    _set_lengths(macros)

    hist = data["history"]
    _need(isinstance(hist, list) and len(hist) <= config.history_size, "history malformed or longer than N")
    agent.history = deque(maxlen=config.history_size)
    for row in hist:
        _need(isinstance(row, list) and len(row) == 4, "history entry malformed")
        mid, k, ret, term = row
        _need(_is_int(mid, 0, n) and _is_int(k, 1) and _is_num(ret) and isinstance(term, bool), "bad history entry")
        agent.history.append(Experience(macros.macros[mid], k, float(ret), term))
    for key in ("u", "episodes", "total_steps"):
        _need(_is_int(data[key]), f"{key} must be a non-negative integer")
        setattr(agent, key, data[key])
    _need(_is_int(data.get("applied", data["u"])), "applied must be a non-negative integer")
    agent.applied = data.get("applied", data["u"])  # written since 0.2; u equals it for a learning agent
    gen = data.get("generated", {})
    _need(isinstance(gen, dict) and all(_is_int(gen.get(k, 0)) for k in ("combined", "added")), "bad 'generated'")
    agent.generated = {"combined": gen.get("combined", 0), "added": gen.get("added", 0)}
    try:
        version, internal, gauss = data["rng"]
        agent.rng.setstate((version, tuple(internal), gauss))
    except (TypeError, ValueError) as err:
        raise CheckpointError(f"corrupt checkpoint: bad RNG state ({err})") from None
    agent.metadata = data.get("metadata", {})
    return agent


def _set_lengths(macros: MacroSet) -> None:
    try:
        lengths = macro_lengths(macros.macros)
    except RecursionError:
        raise CheckpointError("corrupt checkpoint: a chain of children far longer than L_max") from None
    for m in macros.macros:
        length = lengths[m.id]
        _need(length != float("inf"), f"macro {m.id} reaches itself (a cycle)")
        _need(length <= macros.max_length, f"macro {m.id} is longer than L_max={macros.max_length}")
        m.length = int(length)
