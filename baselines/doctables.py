"""The tables of the documentation site that come from the code: keywords, presets, agents, verdict rules,
benchmark suites.

``python -m baselines.doctables docs/generated`` writes them as Markdown; the site includes those files, and
tests/test_docs.py checks that the files in docs/generated/ are what this module writes now.
"""

from __future__ import annotations

import ast
import dataclasses
import inspect
import re
import sys
from pathlib import Path

import sweep_env
from baselines.experiments.registry import REGISTRY
from sweep_env.config import SweepConfig
from sweep_env.files import write_text


def _cell(text: str) -> str:
    """One table cell of a docstring: one line, reST roles and literals as Markdown code."""
    text = re.sub(r":[a-z]+:`~?([^`]+)`", r"`\1`", " ".join(text.split()))
    return text.replace("``", "`").replace("|", "\\|")


def field_docs(cls: type) -> dict[str, str]:
    """The docstring under each field of a dataclass (read from its source: Python keeps no attribute docs)."""
    tree = ast.parse(inspect.getsource(cls))
    body = tree.body[0].body
    out = {}
    for node, after in zip(body, body[1:], strict=False):
        named = isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name)
        doc = (
            isinstance(after, ast.Expr) and isinstance(after.value, ast.Constant) and isinstance(after.value.value, str)
        )
        if named and doc:
            out[node.target.id] = inspect.cleandoc(after.value.value)
    return out


def keyword_table() -> str:
    """Every keyword of ``gym.make("SweepField-v0", ...)``: SweepConfig's fields, their defaults and docs."""
    docs = field_docs(SweepConfig)
    rows = ["| keyword | default | meaning |", "| --- | --- | --- |"]
    for f in dataclasses.fields(SweepConfig):
        if not f.init or f.name == "preset":
            continue
        default = f.default if f.default is not dataclasses.MISSING else f.default_factory()
        rows.append(f"| `{f.name}` | `{default!r}` | {_cell(docs.get(f.name, ''))} |")
    rows.append(
        f"| `max_episode_steps` | `{sweep_env.MAX_EPISODE_STEPS}` | Gymnasium's time limit (a `gym.make` keyword, "
        "not a SweepConfig field): the episode is truncated after this many steps. |"
    )
    return "\n".join(rows) + "\n"


def preset_table() -> str:
    """Every registered id, what it sets on top of SweepField-v0, and its time limit."""
    rows = ["| id | keywords on top of SweepField-v0 | time limit |", "| --- | --- | ---: |"]
    for env_id, (kwargs, limit) in sweep_env.PRESETS.items():
        what = ", ".join(f"`{k}={v!r}`" for k, v in kwargs.items()) or "the paper's task"
        rows.append(f"| `{env_id}` | {what} | {limit:,} |")
    return "\n".join(rows) + "\n"


def agent_table() -> str:
    """Every agent the comparison and the reproduction know (baselines.experiments.registry)."""
    rows = ["| agent | kind | what it is | how it acts when frozen |", "| --- | --- | --- | --- |"]
    rows += [
        f"| `{e.name}` | {e.kind} | {_cell(e.description)} | {_cell(e.evaluation_policy)} |" for e in REGISTRY.values()
    ]
    return "\n".join(rows) + "\n"


def rule_table() -> str:
    """Each claim's verdict rule (baselines.experiments.verdicts.RULES), one row each."""
    from baselines.experiments.verdicts import RULES

    rows = ["| claim | the rule that decides it |", "| --- | --- |"]
    rows += [f"| {claim} | {_cell(rule)} |" for claim, rule in RULES.items()]
    return "\n".join(rows) + "\n"


def suite_table() -> str:
    """Every benchmark suite (sweep_env.benchmark.SUITES): its tracks, training sets and budget."""
    from sweep_env.benchmark import SUITES

    rows = [
        "| suite | what it measures | tracks | evaluation episodes | step cut | budget (env steps) |",
        "| --- | --- | ---: | ---: | ---: | ---: |",
    ]
    for s in SUITES.values():
        episodes = sum(len(t.seeds) * t.episodes for t in s.tracks)
        cuts = ", ".join(f"{c:,}" for c in sorted({t.max_steps for t in s.tracks}))
        rows.append(f"| `{s.id}` | {_cell(s.description)} | {len(s.tracks)} | {episodes} | {cuts} | {s.budget:,} |")
    return "\n".join(rows) + "\n"


TABLES = {
    "keywords.md": keyword_table,
    "presets.md": preset_table,
    "agents.md": agent_table,
    "verdict_rules.md": rule_table,
    "suites.md": suite_table,
}


def write_all(folder: str | Path) -> list[Path]:
    """Write every table into ``folder``; return the paths."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    out = []
    for name, fn in TABLES.items():
        write_text(folder / name, fn())
        out.append(folder / name)
    return out


if __name__ == "__main__":
    for p in write_all(sys.argv[1] if len(sys.argv) > 1 else "docs/generated"):
        print(f"wrote {p}")
