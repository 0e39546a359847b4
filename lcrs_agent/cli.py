"""``python -m lcrs_agent``: train a variant on SweepField-v0 (resumable), or show a checkpoint's macros."""

from __future__ import annotations

import argparse
import ast
import contextlib
import csv
import dataclasses
import difflib
import io
import json
import os
import sys
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

from lcrs_agent.agent import LCRSAgent
from lcrs_agent.config import LCRS_FIELDS
from lcrs_agent.train import CSV_COLUMNS, EpisodeRecord, train
from lcrs_agent.variants import VARIANTS, make_variant, make_variant_env
from sweep_env.files import FolderBusy, FolderLock, replacing, write_json, write_text


def parse_kv(items: Sequence[str], flag: str, valid: Sequence[str] | None = None) -> dict[str, Any]:
    """KEY=VALUE pairs; VALUE is a Python literal (10, 0.5, (20, 80), None) or else a string.

    With ``valid``, a key outside it is a one-line error naming the key, the closest valid one and the list.
    A key given twice is an error too.
    """
    out: dict[str, Any] = {}
    for item in items:
        key, sep, raw = item.partition("=")
        if not sep or not key.isidentifier():
            raise SystemExit(f"error: {flag} expects KEY=VALUE, got {item!r}")
        if valid is not None and key not in valid:
            close = difflib.get_close_matches(key, valid, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise SystemExit(f"error: {flag} {key!r} is not a valid key{hint}; valid keys: {', '.join(valid)}")
        if key in out:
            raise SystemExit(f"error: {flag} {key} is given twice")
        try:
            out[key] = ast.literal_eval(raw)
        except (ValueError, SyntaxError):
            out[key] = raw
    return out


def check_env_args(kwargs: dict[str, Any], flag: str = "--env-arg") -> dict[str, Any]:
    """``flag``'s keywords checked before anything runs: SweepConfig's checks, ``max_episode_steps`` an integer
    >= 1, and every value one that JSON can save (runs save their keywords)."""
    import sweep_env
    from sweep_env.config import check_int, config_keywords

    try:
        json.dumps(kwargs)
    except (TypeError, ValueError) as err:
        raise SystemExit(f"error: {flag}: {err}; give numbers, strings, None, lists or tuples") from None
    try:
        if kwargs.get("max_episode_steps") is not None:
            check_int("max_episode_steps", kwargs["max_episode_steps"], 1, 10**12)
        sweep_env.SweepConfig(**config_keywords(kwargs))
    except (TypeError, ValueError) as err:
        raise SystemExit(f"error: {flag}: {err}") from None
    return kwargs


def out_folder(path: str | Path, flag: str = "--out") -> Path:
    """The output folder of ``flag``, created if needed; a file there, or a folder that cannot be made or written,
    is a one-line error naming the flag and the path."""
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise SystemExit(f"error: {flag} {p} is a file, not a folder; give a folder path")
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise SystemExit(f"error: {flag} {p} cannot be created: {err.strerror} ({err.filename})") from None
    if not os.access(p, os.W_OK | os.X_OK):
        raise SystemExit(f"error: {flag} {p} is not writable; give a folder you can write to")
    return p


@contextlib.contextmanager
def one_line_errors() -> Iterator[None]:
    """A command's body: a bad input (ValueError), a busy folder or a file system error becomes ``error: ...``."""
    try:
        yield
    except (ValueError, FolderBusy) as err:
        raise SystemExit(f"error: {err}") from None
    except OSError as err:
        where = f"{err.filename}: " if err.filename else ""
        raise SystemExit(f"error: {where}{err.strerror or err}") from None


def _same(a: Any, b: Any) -> bool:
    """Equal as they would be saved (a tuple and the list it becomes in JSON are the same setting)."""
    return json.loads(json.dumps(a)) == json.loads(json.dumps(b))


def _state_namer(agent: LCRSAgent):
    import sweep_env

    variant = agent.metadata.get("variant")
    if variant in VARIANTS and agent.n_states == sweep_env.N_STATES:
        return sweep_env.describe_obs
    if variant in VARIANTS and agent.n_states == sweep_env.N_STATES_NO_ALPHA:
        return lambda s: sweep_env.describe_obs(2 * s).rsplit(" ", 1)[0]
    return str


def _action_namer(agent: LCRSAgent):
    import sweep_env

    if agent.metadata.get("variant") in VARIANTS and agent.n_actions == 3:
        return lambda a: sweep_env.ACTION_NAMES[a]
    return str


def read_rows(path: Path, below: int) -> list[list[str]]:
    """Rows of an episodes.csv with episode < ``below`` (those the checkpoint covers)."""
    if not path.exists():
        return []
    with path.open(newline="") as f:
        rows = list(csv.reader(f))
    if not rows or rows[0] != list(CSV_COLUMNS):
        raise ValueError(f"{path} is not an episodes.csv of this package (header {rows[:1]}); move it away to resume")
    kinds = [float if c in ("return", "coverage", "seconds") else int for c in CSV_COLUMNS]
    for k, row in enumerate(rows[1:], start=2):
        try:
            if len(row) != len(kinds):
                raise ValueError
            for kind, v in zip(kinds, row, strict=True):
                kind(v)
        except ValueError:
            raise ValueError(
                f"{path} line {k} is not an episode row ({len(CSV_COLUMNS)} numbers: {', '.join(CSV_COLUMNS)}); "
                "move the file away to resume"
            ) from None
    return [r for r in rows[1:] if int(r[0]) < below]


def write_rows(path: Path, rows: list[list[object]]) -> None:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(CSV_COLUMNS)
    w.writerows(rows)
    write_text(path, buf.getvalue())


def plot_curve(rows: list[list[str]], path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    ep = np.array([int(r[0]) for r in rows])
    steps = np.array([int(r[1]) for r in rows])
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(ep, steps, lw=0.8, alpha=0.5, label="steps per episode")
    if len(steps) >= 10:
        k = 10
        ax.plot(ep[k - 1 :], np.convolve(steps, np.ones(k) / k, mode="valid"), lw=2, label=f"mean of {k}")
    ax.set_xlabel("episode")
    ax.set_ylabel("steps to task completion")
    ax.set_title(title)
    ax.legend()
    fig.tight_layout()
    with replacing(path) as tmp:
        fig.savefig(tmp, dpi=120, format="png")
    plt.close(fig)


def _env_default(key: str) -> Any:
    """The value SweepField-v0 uses for ``key`` when it is not given."""
    import gymnasium as gym

    import sweep_env

    if key == "max_episode_steps":
        return gym.spec(sweep_env.ENV_ID).max_episode_steps
    return next(f.default for f in dataclasses.fields(sweep_env.SweepConfig) if f.name == key)


def _resume_conflicts(agent: LCRSAgent, args: argparse.Namespace, env_kwargs: dict, agent_kwargs: dict) -> list[str]:
    """What this command asks that differs from what the checkpoint was trained with."""
    meta = agent.metadata
    saved_env = meta.get("env_kwargs", {})
    out = []
    for flag, key in (("--variant", "variant"), ("--seed", "seed")):
        if getattr(args, key) is not None and meta.get(key) != getattr(args, key):
            out.append(f"{flag} {getattr(args, key)} (trained with {meta.get(key)!r})")
    for key, value in env_kwargs.items():
        before = saved_env.get(key, _env_default(key))
        if not _same(before, value):
            out.append(f"{key}={value!r} (trained with {before!r})")
    config = agent.config.to_dict()
    for key, value in agent_kwargs.items():
        if not _same(config[key], value):
            out.append(f"--agent-arg {key}={value!r} (trained with {config[key]!r})")
    return out


def cmd_train(args: argparse.Namespace) -> int:
    import sweep_env

    env_kwargs = parse_kv(args.env_arg, "--env-arg", sweep_env.ENV_KEYWORDS)
    agent_kwargs = parse_kv(args.agent_arg, "--agent-arg", LCRS_FIELDS)
    check_env_args(env_kwargs)
    out = out_folder(args.out)
    ckpt = out / "agent.json"
    for flag, key in (("--theta", "theta"), ("--layout-seed", "layout_seed")):
        value = getattr(args, key)
        if value is None:
            continue
        if key in env_kwargs:
            raise SystemExit(
                f"error: {key} is given twice: {flag} {value} and --env-arg {key}={env_kwargs[key]!r}; keep one"
            )
        env_kwargs[key] = value
    if args.resume and not ckpt.exists():
        raise SystemExit(
            f"error: --resume: there is no checkpoint {ckpt}; check --out, or leave out --resume to start a new run"
        )
    with FolderLock(out):
        if args.resume:
            agent = LCRSAgent.load(ckpt)
            conflicts = _resume_conflicts(agent, args, env_kwargs, agent_kwargs)
            if conflicts:
                raise SystemExit(
                    f"error: --resume continues {ckpt} with the settings it was trained with, but this command asks "
                    f"{'; '.join(conflicts)}: drop those options, or start a new run in another --out"
                )
            if args.episodes < agent.episodes:
                raise SystemExit(
                    f"error: {ckpt} has {agent.episodes} episodes already and --episodes is the total to reach: "
                    f"pass --episodes {agent.episodes} or more"
                )
            args.variant, args.seed = agent.metadata["variant"], agent.metadata["seed"]
            env_kwargs = agent.metadata.get("env_kwargs", {})
            env = make_variant_env(args.variant, **env_kwargs)
            print(f"resuming {ckpt} at episode {agent.episodes}")
        elif ckpt.exists() and not args.force:
            raise SystemExit(f"error: {ckpt} exists; pass --resume to continue it or --force to start over")
        else:
            args.variant = args.variant or "lcrs"
            args.seed = 0 if args.seed is None else args.seed
            env_kwargs.setdefault("theta", 1.0)
            if not {"layout", "layout_seeds", "num_layouts", "layout_split"} & set(env_kwargs):
                env_kwargs.setdefault("layout_seed", 0)  # the paper's protocol: one field
            env, agent = make_variant(args.variant, seed=args.seed, agent_config=agent_kwargs, **env_kwargs)
        agent.metadata = {**agent.metadata, "variant": args.variant, "seed": args.seed, "env_kwargs": env_kwargs}
        return _train(args, out, env, agent)


def _train(args: argparse.Namespace, out: Path, env: Any, agent: LCRSAgent) -> int:
    ckpt, csv_path = out / "agent.json", out / "episodes.csv"
    rows: list[list[object]] = read_rows(csv_path, agent.episodes)
    remaining = args.episodes - agent.episodes
    snapshot = agent.state_dict(agent.metadata)  # the state as of the last finished episode

    def on_episode(rec: EpisodeRecord, a: LCRSAgent) -> None:
        nonlocal snapshot
        rows.append(rec.csv_row())
        snapshot = a.state_dict(a.metadata)
        if args.save_every and (rec.episode + 1) % args.save_every == 0:
            save()

    def save() -> None:
        # Only the rows the snapshot covers: a Ctrl-C between the two lines above must not add one.
        write_json(ckpt, snapshot)
        write_rows(csv_path, rows[: snapshot["episodes"]])

    if remaining == 0:
        print(f"{ckpt} has {agent.episodes} episodes already: nothing to train")
    else:
        print(f"training {args.variant} from episode {agent.episodes} to {args.episodes} into {out}", flush=True)
    try:
        train(env, agent, remaining, seed=args.seed, callback=on_episode, progress=not args.no_progress)
    except KeyboardInterrupt:
        save()
        print(f"\ninterrupted: saved {ckpt} after {len(rows)} episodes; rerun with --resume to continue")
        return 130
    save()
    plot_curve([[str(x) for x in r] for r in rows], out / "learning_curve.png", f"{args.variant} on SweepField-v0")
    steps = [int(r[1]) for r in rows]
    if steps:
        print(f"mean steps per episode, in fifths of the {len(steps)} episodes: {fifths(steps)}")
    print(f"wrote {csv_path}, {ckpt}, {out / 'learning_curve.png'}")
    return 0


def fifths(steps: Sequence[int]) -> str:
    """Mean of each fifth of a run (fewer blocks for fewer than five episodes): '4297 -> 3300 -> ...'."""
    n = len(steps)
    blocks = [steps[n * i // 5 : n * (i + 1) // 5] for i in range(5)]
    return " -> ".join(f"{sum(b) / len(b):.0f}" for b in blocks if b)


def cmd_show(args: argparse.Namespace) -> int:
    agent = LCRSAgent.load(args.checkpoint)
    sname, aname = _state_namer(agent), _action_namer(agent)
    print(
        f"{args.checkpoint}: variant {agent.metadata.get('variant', '?')}, {agent.episodes} episodes, "
        f"{agent.total_steps} steps, {agent.n_macros} macros (longest {agent.max_macro_length}), "
        f"generated: {agent.generated}"
    )
    states = range(agent.n_states) if args.state is None else [args.state]
    for s in states:
        if not 0 <= s < agent.n_states:
            raise SystemExit(f"error: --state must be in [0, {agent.n_states}), got {s}")
        tall = sorted((m for m in agent.macros.candidates(s) if m.children), key=lambda m: -m.q)
        if args.state is not None:
            print("\n".join(agent.macros.describe(s, sname, aname)))
        for m in tall[: args.top]:
            print()
            print(agent.macros.tree(m, sname, aname))
    return 0


def build_parser() -> argparse.ArgumentParser:
    import sweep_env

    p = argparse.ArgumentParser(prog="python -m lcrs_agent", description=__doc__)
    p.add_argument("--version", action="version", version=f"%(prog)s {sweep_env.__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    t = sub.add_parser("train", help="train a variant on SweepField-v0")
    t.add_argument("--variant", choices=sorted(VARIANTS), default=None, help="default lcrs (with --resume: the saved)")
    t.add_argument("--episodes", type=int, default=200, help="total episodes (with --resume: up to this many)")
    t.add_argument(
        "--theta", type=float, default=None, help="alpha threshold of eq. (2), a fraction in [0, 1] (default 1.0)"
    )
    t.add_argument("--layout-seed", type=int, default=None, help="the one field learned in (default 0)")
    t.add_argument("--seed", type=int, default=None, help="agent and episode-reset seed (default 0)")
    t.add_argument("--out", required=True, help="output folder")
    t.add_argument("--env-arg", action="append", default=[], metavar="KEY=VALUE", help="any SweepField-v0 keyword")
    t.add_argument("--agent-arg", action="append", default=[], metavar="KEY=VALUE", help="any LCRSConfig field")
    t.add_argument("--resume", action="store_true", help="continue from OUT/agent.json")
    t.add_argument("--force", action="store_true", help="overwrite an existing OUT/agent.json")
    t.add_argument("--save-every", type=int, default=10, help="checkpoint every N episodes (0: only at the end)")
    t.add_argument("--no-progress", action="store_true", help="no progress bar")
    t.set_defaults(func=cmd_train)
    s = sub.add_parser("show", help="print the macro trees of a checkpoint")
    s.add_argument("checkpoint")
    s.add_argument("--state", type=int, default=None, help="only this state, with all its macros listed")
    s.add_argument("--top", type=int, default=3, help="trees per state, highest Q first")
    s.set_defaults(func=cmd_show)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if getattr(args, "episodes", 0) < 0:
        raise SystemExit(f"error: --episodes must be >= 0, got {args.episodes}")
    if getattr(args, "save_every", 0) < 0:
        raise SystemExit(f"error: --save-every must be >= 0, got {args.save_every}")
    if getattr(args, "top", 0) < 0:
        raise SystemExit(f"error: --top must be >= 0, got {args.top}")
    with one_line_errors():
        return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
