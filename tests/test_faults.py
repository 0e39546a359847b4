"""The command lines and the runner under faults and typos: each case fails fast with a message that says what to do."""

from __future__ import annotations

import os
import stat
import subprocess
import sys
import time

import pytest

from baselines.compare import main as compare
from baselines.experiments.cli import main as sweepfield
from lcrs_agent import LCRSAgent
from lcrs_agent.cli import main as lcrs
from sweep_env.files import FolderBusy, FolderLock, replacing, write_json

ENV = ["--env-arg", "field_size=120", "--env-arg", "n_obstacles=2", "--env-arg", "obstacle_size=(15, 25)"]
HOLD_LOCK = """
import sys, time
from sweep_env.files import FolderLock
with FolderLock(sys.argv[1]):
    print("locked", flush=True)
    time.sleep(60)
"""


def one_line(err: pytest.ExceptionInfo) -> str:
    text = str(err.value)
    assert "\n" not in text and "Traceback" not in text
    return text


@pytest.fixture
def locked_by_other(tmp_path):
    """A folder locked by another live process; yields (folder, process)."""
    folder = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-c", HOLD_LOCK, str(folder)], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "locked"
    yield folder, proc
    proc.kill()
    proc.wait()


def test_a_second_driver_on_a_folder_in_use_refuses_at_once(locked_by_other):
    folder, proc = locked_by_other
    (folder / "runs").mkdir()
    (folder / "runs" / ".tmp-x-123.json").write_text("the other driver's half-written file")
    t0 = time.perf_counter()
    for cmd in (
        lambda: compare(["--agents", "random", "--trials", "1", "--episodes", "1", "--out", str(folder), "--no-media"]),
        lambda: sweepfield(["reproduce", "--quick", "--out", str(folder), "--no-progress"]),
        lambda: lcrs(["train", "--episodes", "1", "--out", str(folder), "--no-progress", *ENV]),
    ):
        with pytest.raises(SystemExit) as err:
            cmd()
        msg = one_line(err)
        assert f"{folder} is in use by process {proc.pid}" in msg and "wait for it" in msg
    assert time.perf_counter() - t0 < 10
    assert (folder / "runs" / ".tmp-x-123.json").exists()  # nothing of the other driver's was touched


def test_a_lock_left_by_a_dead_process_is_taken_over(locked_by_other):
    folder, proc = locked_by_other
    proc.kill()
    proc.wait()
    with FolderLock(folder), pytest.raises(FolderBusy, match=f"in use by process {os.getpid()}"), FolderLock(folder):
        pass  # taken over; and a second holder, even in the same process, is refused


def test_temp_files_are_unique_per_writer_and_files_follow_the_umask(tmp_path):
    target = tmp_path / "summary.csv"
    old = os.umask(0o027)
    try:
        with replacing(target) as a, replacing(target) as b:
            assert a != b and os.path.basename(a).startswith(".tmp-summary-") and a.endswith(".csv")
            open(a, "w").close()
            open(b, "w").close()
        write_json(tmp_path / "r.json", {"a": 1})
        LCRSAgent(2, 1).save(tmp_path / "agent.json")
    finally:
        os.umask(old)
    for name in ("summary.csv", "r.json", "agent.json"):
        assert stat.S_IMODE((tmp_path / name).stat().st_mode) == 0o640, name
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".tmp-")]


@pytest.mark.parametrize(
    ("cmd", "key", "hint"),
    [
        (lambda out: lcrs(["train", "--out", out, "--env-arg", "field_sise=300"]), "field_sise", "field_size"),
        (lambda out: lcrs(["train", "--out", out, "--agent-arg", "alpah=0.2"]), "alpah", "alpha"),
        (
            lambda out: compare(["--agents", "lcrs", "--out", out, "--env-arg", "field_sise=300"]),
            "field_sise",
            "field_size",
        ),
        (lambda out: compare(["--agents", "lcrs", "--out", out, "--agent-arg", "alpah=0.2"]), "alpah", "alpha"),
        (lambda out: sweepfield(["reproduce", "--out", out, "--env-arg", "thetaa=1"]), "thetaa", "theta"),
    ],
)
def test_an_unknown_key_is_a_one_line_error_with_the_valid_ones(tmp_path, cmd, key, hint):
    with pytest.raises(SystemExit) as err:
        cmd(str(tmp_path / "out"))
    msg = one_line(err)
    assert f"{key!r} is not a valid key (did you mean {hint!r}?)" in msg and "valid keys:" in msg
    assert not (tmp_path / "out").exists()


def test_resume_refuses_what_it_cannot_honour(tmp_path):
    out = str(tmp_path / "run")
    with pytest.raises(SystemExit, match="there is no checkpoint .*agent.json; check --out, or leave out --resume"):
        lcrs(["train", "--episodes", "2", "--out", out, "--resume", "--no-progress", *ENV])
    assert lcrs(["train", "--episodes", "5", "--out", out, "--no-progress", "--theta", "0.5", *ENV]) == 0
    for extra, asked in (
        (["--layout-seed", "3"], "layout_seed=3 (trained with 0)"),
        (["--theta", "0.2"], "theta=0.2 (trained with 0.5)"),
        (["--env-arg", "far_range=70"], "far_range=70 (trained with 60.0)"),
        (["--agent-arg", "tau=0.1"], "--agent-arg tau=0.1 (trained with 0.5)"),
    ):
        with pytest.raises(SystemExit) as err:
            lcrs(["train", "--episodes", "6", "--out", out, "--resume", "--no-progress", *ENV, *extra])
        assert asked in one_line(err) and "start a new run in another --out" in str(err.value)
    with pytest.raises(SystemExit) as err:
        lcrs(["train", "--episodes", "4", "--out", out, "--resume", "--no-progress"])
    assert "has 5 episodes already" in one_line(err) and "pass --episodes 5 or more" in str(err.value)
    # The same settings (or none) resume; the saved ones are used.
    assert lcrs(["train", "--episodes", "6", "--out", out, "--resume", "--no-progress", "--theta", "0.5"]) == 0
    agent = LCRSAgent.load(tmp_path / "run" / "agent.json")
    assert agent.episodes == 6 and agent.metadata["env_kwargs"]["theta"] == 0.5


def test_a_setting_given_twice_is_an_error(tmp_path):
    with pytest.raises(SystemExit) as err:
        lcrs(["train", "--out", str(tmp_path), "--theta", "0.5", "--env-arg", "theta=0.2"])
    assert "theta is given twice: --theta 0.5 and --env-arg theta=0.2" in one_line(err)
    with pytest.raises(SystemExit, match="field_size is given twice"):
        lcrs(["train", "--out", str(tmp_path), "--env-arg", "field_size=100", "--env-arg", "field_size=120"])


def test_compare_refuses_an_empty_agent_list_and_names_its_window(tmp_path):
    with pytest.raises(SystemExit) as err:
        compare(["--agents", "", "--out", str(tmp_path / "a")])
    assert "--agents is empty" in one_line(err) and "lcrs" in str(err.value)
    out = tmp_path / "b"
    args = ["--agents", "random", "--trials", "1", "--episodes", "3", "--out", str(out), "--no-media", "--no-progress"]
    assert compare([*args, *ENV, "--env-arg", "max_episode_steps=3000"]) == 0
    text = (out / "summary.md").read_text()
    assert "last 3 learning episodes (all 3 episodes" in text and "last 100" not in text


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--sb3-budget-factor", "0"], "--sb3-budget-factor must be in (0, 1000], got 0.0"),
        (["--sb3-budget-factor", "nan"], "--sb3-budget-factor must be in (0, 1000], got nan"),
        (["--sb3-budget-factor", "2", "--sb3-steps", "5000"], "give --sb3-steps or --sb3-budget-factor, not both"),
    ],
)
def test_compare_checks_the_sb3_budget(tmp_path, extra, message):
    with pytest.raises(SystemExit) as err:
        compare(["--agents", "lcrs,ppo", *extra, "--out", str(tmp_path)])
    assert message in one_line(err)
    assert not (tmp_path / "runs").exists()


def test_an_unreachable_ray_address_fails_fast(tmp_path):
    t0 = time.perf_counter()
    with pytest.raises(SystemExit) as err:
        sweepfield(["reproduce", "--quick", "--ray", "nowhere:1234", "--out", str(tmp_path), "--no-progress"])
    assert "cannot reach a Ray cluster at --ray nowhere:1234" in one_line(err)
    assert time.perf_counter() - t0 < 30


def test_a_reproduction_folder_keeps_its_plan(tmp_path):
    from baselines.experiments.plan import QUICK
    from baselines.experiments.reproduce import reproduce

    reproduce(tmp_path, QUICK, workers=1, ray=None, progress=False, stages=())
    with pytest.raises(SystemExit) as err:
        sweepfield(["reproduce", "--out", str(tmp_path), "--stage", "deep", "--no-progress"])
    assert "holds a reproduction of plan 'quick'" in one_line(err)


@pytest.mark.parametrize(
    "cmd", [["sweepfield"], [sys.executable, "-m", "lcrs_agent"], [sys.executable, "-m", "baselines.compare"]]
)
def test_every_command_has_a_version(cmd):
    import sweep_env

    exe = os.path.join(os.path.dirname(sys.executable), "sweepfield") if cmd == ["sweepfield"] else cmd[0]
    out = subprocess.run([exe, *cmd[1:], "--version"], capture_output=True, text=True, check=True)
    assert out.stdout.strip().endswith(sweep_env.__version__) and sweep_env.__version__ != "0+unknown"
