"""The training CLI: files, exact resume, refusal to overwrite, Ctrl-C, show."""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import time

import pytest

from lcrs_agent import LCRSAgent
from lcrs_agent.cli import main

ENV = ["--env-arg", "field_size=160", "--env-arg", "n_obstacles=3", "--env-arg", "obstacle_size=(15, 30)"]


def rows(path):
    with open(path, newline="") as f:
        return list(csv.reader(f))


def test_train_writes_files_and_resumes_exactly(tmp_path, capsys):
    a, b = tmp_path / "a", tmp_path / "b"
    assert main(["train", "--episodes", "6", "--out", str(a), "--no-progress", *ENV]) == 0
    assert main(["train", "--episodes", "3", "--out", str(b), "--no-progress", *ENV]) == 0
    assert main(["train", "--episodes", "6", "--out", str(b), "--no-progress", "--resume", *ENV]) == 0
    ra, rb = rows(a / "episodes.csv"), rows(b / "episodes.csv")
    header = ["episode", "steps", "applications", "return", "coverage", "n_macros", "max_macro_length", "seconds"]
    assert ra[0] == header
    assert [r[:7] for r in ra] == [r[:7] for r in rb] and len(ra) == 7
    assert all(0 < int(r[2]) < int(r[1]) for r in ra[1:])  # LCRS: fewer eq. (19) updates than steps
    assert (a / "learning_curve.png").stat().st_size > 1000
    assert LCRSAgent.load(a / "agent.json").episodes == 6
    out = capsys.readouterr().out
    assert "mean steps per episode" in out


def test_existing_checkpoint_is_not_overwritten(tmp_path):
    assert main(["train", "--episodes", "1", "--out", str(tmp_path), "--no-progress", *ENV]) == 0
    with pytest.raises(SystemExit, match="exists; pass --resume"):
        main(["train", "--episodes", "1", "--out", str(tmp_path), "--no-progress", *ENV])
    with pytest.raises(SystemExit, match="asks --variant sarsa \\(trained with 'lcrs'\\)"):
        main(["train", "--episodes", "2", "--out", str(tmp_path), "--variant", "sarsa", "--resume", *ENV])


def test_bad_env_arg_is_a_clear_error(tmp_path):
    with pytest.raises(SystemExit, match="theta must be a finite number in"):
        main(["train", "--episodes", "1", "--out", str(tmp_path), "--theta", "5", "--no-progress"])
    with pytest.raises(SystemExit, match="KEY=VALUE"):
        main(["train", "--episodes", "1", "--out", str(tmp_path), "--env-arg", "oops"])


def test_show_prints_macro_trees(tmp_path, capsys):
    main(["train", "--episodes", "15", "--out", str(tmp_path), "--no-progress", *ENV])
    capsys.readouterr()
    assert main(["show", str(tmp_path / "agent.json")]) == 0
    out = capsys.readouterr().out
    assert "variant lcrs, 15 episodes" in out and "-> forward" in out and "└── " in out
    with pytest.raises(SystemExit, match="not a valid checkpoint"):
        (tmp_path / "bad.json").write_text("{")
        main(["show", str(tmp_path / "bad.json")])


def test_ctrl_c_saves_a_resumable_checkpoint(tmp_path):
    cmd = [
        sys.executable,
        "-m",
        "lcrs_agent",
        "train",
        "--episodes",
        "100000",
        "--out",
        str(tmp_path),
        "--no-progress",
        "--save-every",
        "1",
        *ENV,
    ]
    # The child takes Ctrl-C as a shell gives it, whatever disposition an earlier test left in this process
    # (an ignored SIGINT is inherited across exec, and Python then never raises KeyboardInterrupt).
    proc = subprocess.Popen(
        cmd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    assert proc.stdout.readline().startswith("training lcrs")
    while not (tmp_path / "agent.json").exists():  # the event: the first episode's checkpoint is written
        assert proc.poll() is None, proc.stderr.read()
        time.sleep(0.02)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "interrupted: saved" in out
    agent = LCRSAgent.load(tmp_path / "agent.json")
    assert agent.episodes >= 1 and len(rows(tmp_path / "episodes.csv")) == agent.episodes + 1
    assert not [f for f in os.listdir(tmp_path) if f.startswith(".tmp-")]
    n = agent.episodes + 1
    assert main(["train", "--episodes", str(n), "--out", str(tmp_path), "--resume", "--no-progress", *ENV]) == 0
    assert len(rows(tmp_path / "episodes.csv")) == n + 1
