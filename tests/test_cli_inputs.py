"""Every input the three command lines read: a bad one is a one-line error naming it, never a traceback."""

from __future__ import annotations

import json

import pytest

from baselines.experiments.cli import compare_main
from baselines.experiments.cli import main as sweepfield_main
from lcrs_agent.cli import main as lcrs_main

SMALL = ["--env-arg", "field_size=100", "--env-arg", "n_obstacles=1", "--env-arg", "obstacle_size=(10, 20)"]
RESUME = ["--resume", "--out", "{made}/train"]
REP = ["--out", "{tmp}/r"]
CLIS = {"lcrs": lcrs_main, "compare": compare_main, "sweepfield": sweepfield_main}


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    """Real files to corrupt: an LCRS checkpoint and a comparison's result files."""
    root = tmp_path_factory.mktemp("made")
    assert lcrs_main(["train", "--episodes", "2", "--out", str(root / "train"), "--no-progress", *SMALL]) == 0
    compare = ["--agents", "random", "--trials", "1", "--episodes", "1", "--no-media", "--no-progress", *SMALL]
    assert compare_main([*compare, "--out", str(root / "compare")]) == 0
    return root, compare


def _corrupt(path, text: str) -> None:
    path.write_text(text)


# (id, cli, argv with {tmp}/{made} placeholders, a setup step, what the message must name)
CASES = [
    ("out-under-a-file", "lcrs", ["train", "--episodes", "1", "--out", "{tmp}/file/sub"], "file", "{tmp}/file"),
    ("out-is-a-file", "lcrs", ["train", "--episodes", "1", "--out", "{tmp}/file"], "file", "--out"),
    ("episodes-negative", "lcrs", ["train", "--episodes", "-2", "--out", "{tmp}/o"], None, "--episodes"),
    ("episodes-text", "lcrs", ["train", "--episodes", "many", "--out", "{tmp}/o"], None, "--episodes"),
    ("env-type", "lcrs", ["train", "--out", "{tmp}/o", "--env-arg", "field_size=big"], None, "field_size"),
    ("env-range", "lcrs", ["train", "--out", "{tmp}/o", "--env-arg", "robot_radius=0"], None, "robot_radius"),
    ("env-float-for-int", "lcrs", ["train", "--out", "{tmp}/o", "--env-arg", "n_obstacles=2.5"], None, "n_obstacles"),
    ("env-pair", "lcrs", ["train", "--out", "{tmp}/o", "--env-arg", "obstacle_size=7"], None, "obstacle_size"),
    ("env-limit", "lcrs", ["train", "--out", "{tmp}/o", "--env-arg", "max_episode_steps=0"], None, "max_episode_steps"),
    ("env-obs-mode", "lcrs", ["train", "--out", "{tmp}/o", "--env-arg", "obs_mode=features"], None, "obs_mode"),
    ("agent-range", "lcrs", ["train", "--out", "{tmp}/o", "--agent-arg", "tau=-1"], None, "tau"),
    ("agent-type", "lcrs", ["train", "--out", "{tmp}/o", "--agent-arg", "alpha=fast"], None, "alpha"),
    ("agent-bool", "lcrs", ["train", "--out", "{tmp}/o", "--agent-arg", "macros=1"], None, "macros"),
    ("layout-seed", "lcrs", ["train", "--out", "{tmp}/o", "--layout-seed", "-3"], None, "layout_seed"),
    ("show-missing", "lcrs", ["show", "{tmp}/nothing.json"], None, "nothing.json"),
    ("show-a-folder", "lcrs", ["show", "{tmp}"], None, "{tmp}"),
    ("show-truncated", "lcrs", ["show", "{made}/train/agent.json"], "truncate-ckpt", "agent.json"),
    ("show-foreign", "lcrs", ["show", "{tmp}/foreign.json"], "foreign", "foreign.json"),
    (
        "resume-truncated",
        "lcrs",
        ["train", "--episodes", "3", "--resume", "--out", "{made}/train"],
        "truncate-ckpt",
        "agent.json",
    ),
    (
        "resume-bad-csv",
        "lcrs",
        ["train", "--episodes", "3", "--resume", "--out", "{made}/train"],
        "bad-csv",
        "episodes.csv",
    ),
    ("compare-trials", "compare", ["--trials", "0", "--out", "{tmp}/c"], None, "--trials"),
    ("compare-agent", "compare", ["--out", "{tmp}/c", "--agents", "lcrs,alphago"], None, "alphago"),
    ("compare-theta", "compare", ["--env-arg", "theta=2", "--out", "{tmp}/c"], None, "theta"),
    ("compare-goal", "compare", ["--coverage-goal", "1.5", "--out", "{tmp}/c"], None, "coverage_goal"),
    ("compare-agent-arg", "compare", ["--agent-arg", "max_length=0", "--out", "{tmp}/c"], None, "max_length"),
    ("compare-out-file", "compare", ["--out", "{tmp}/file"], "file", "--out"),
    ("compare-corrupt-result", "compare", ["COMPARE", "--out", "{made}/compare"], "corrupt-result", ".json"),
    ("compare-foreign-result", "compare", ["COMPARE", "--out", "{made}/compare"], "foreign-result", ".json"),
    ("reproduce-workers", "sweepfield", ["reproduce", "--workers", "0", "--out", "{tmp}/r"], None, "--workers"),
    (
        "reproduce-reserved",
        "sweepfield",
        ["reproduce", "--env-arg", "layout_seed=1", "--out", "{tmp}/r"],
        None,
        "layout_seed",
    ),
    (
        "reproduce-env",
        "sweepfield",
        ["reproduce", "--env-arg", "step_length=0", "--out", "{tmp}/r"],
        None,
        "step_length",
    ),
    ("reproduce-out-file", "sweepfield", ["reproduce", "--quick", "--out", "{tmp}/file"], "file", "--out"),
    ("report-missing", "sweepfield", ["report", "{tmp}/none"], None, "none"),
    ("report-bad-plan", "sweepfield", ["report", "{tmp}/rep"], "bad-plan", "plan.json"),
    ("report-foreign-plan", "sweepfield", ["report", "{tmp}/rep"], "foreign-plan", "plan.json"),
    ("report-docs-file", "sweepfield", ["report", "{tmp}/rep", "--docs", "{tmp}/file"], "good-plan", "--docs"),
]


def _setup(step, tmp, made_root, compare_args):
    if step == "file":
        (tmp / "file").write_text("not a folder")
    elif step == "foreign":
        (tmp / "foreign.json").write_text(json.dumps([1, 2, 3]))
    elif step == "truncate-ckpt":
        ckpt = made_root / "train" / "agent.json"
        ckpt.write_text(ckpt.read_text()[:100])
    elif step == "bad-csv":
        csv = made_root / "train" / "episodes.csv"
        csv.write_text(csv.read_text() + "x,y,z\n")
    elif step in ("corrupt-result", "foreign-result"):
        result = next(p for p in (made_root / "compare" / "runs").glob("*.json"))
        result.write_text('{"version": 3, "rec' if step == "corrupt-result" else json.dumps({"version": 3}))
    elif step in ("bad-plan", "foreign-plan", "good-plan"):
        (tmp / "rep").mkdir()
        (tmp / "file").write_text("not a folder")
        text = {"bad-plan": "{", "foreign-plan": json.dumps({"trials": "x"}), "good-plan": None}[step]
        if text is None:
            from baselines.experiments.plan import QUICK

            text = json.dumps(QUICK.to_dict())
        (tmp / "rep" / "plan.json").write_text(text)


@pytest.mark.parametrize(("cli", "argv", "setup", "names"), [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_a_bad_input_is_a_one_line_error_naming_it(tmp_path, made, capsys, cli, argv, setup, names):
    made_root, compare_args = made
    # Each case corrupts its own copy of the made files.
    import shutil

    root = tmp_path / "made"
    shutil.copytree(made_root, root)
    _setup(setup, tmp_path, root, compare_args)
    fill = {"{tmp}": str(tmp_path), "{made}": str(root)}
    args = []
    for a in argv:
        if a == "COMPARE":
            args.extend(compare_args)
            continue
        for k, v in fill.items():
            a = a.replace(k, v)
        args.append(a)
    # A case that wrongly passes runs one small episode, no more: flags it does not set take small values.
    if cli == "lcrs" and args[0] == "train":
        defaults = {"--episodes": ["1"], "--no-progress": []}
    elif cli == "compare" and "COMPARE" not in argv:
        defaults = {
            "--agents": ["random"],
            "--trials": ["1"],
            "--episodes": ["1"],
            "--no-media": [],
            "--no-progress": [],
        }
    elif cli == "sweepfield" and args[0] == "reproduce":
        defaults = {"--quick": [], "--stage": ["multi"], "--no-progress": []}
    else:
        defaults = {}
    for flag, value in defaults.items():
        if flag not in args:
            args += [flag, *value]
    if defaults and "field_size=100" not in args:
        args += SMALL
    with pytest.raises(SystemExit) as err:
        CLIS[cli](args)
    captured = capsys.readouterr()
    message = err.value.code if isinstance(err.value.code, str) else captured.err.strip().splitlines()[-1]
    assert err.value.code != 0
    assert "Traceback" not in captured.err + captured.out
    assert message.startswith("error") or ": error:" in message, message
    assert "\n" not in message.strip(), message
    want = names
    for k, v in fill.items():
        want = want.replace(k, v)
    assert want in message, message


@pytest.mark.parametrize(
    ("cli", "argv", "names"),
    [
        ("lcrs", ["train", "--env-arg", "max_episode_steps='abc'"], "max_episode_steps"),
        ("lcrs", ["train", "--env-arg", "max_episode_steps=1.5"], "max_episode_steps"),
        ("lcrs", ["train", "--env-arg", "obstacle_size={10, 20}"], "--env-arg"),
        ("compare", ["--env-arg", "max_episode_steps='abc'"], "max_episode_steps"),
        ("compare", ["--env-arg", "obstacle_size={10, 20}"], "--env-arg"),
        ("compare", ["--env-arg", "num_layouts=5"], "num_layouts"),
        ("sweepfield", ["reproduce", "--env-arg", "layout_split='test'"], "layout_split"),
    ],
)
def test_env_args_that_cannot_run_or_be_saved_are_refused_before_anything_runs(tmp_path, cli, argv, names):
    args = [*argv, "--out", str(tmp_path / "o")]
    if cli == "lcrs":
        args += ["--episodes", "1", "--no-progress", *SMALL]
    with pytest.raises(SystemExit) as err:
        CLIS[cli](args)
    assert str(err.value.code).startswith("error") and names in str(err.value.code), err.value.code
    assert not (tmp_path / "o").exists() or not any((tmp_path / "o").iterdir())


def test_a_short_or_non_numeric_csv_row_is_named(made, tmp_path):
    import shutil

    root = tmp_path / "made"
    shutil.copytree(made[0], root)
    csv = root / "train" / "episodes.csv"
    lines = csv.read_text().splitlines()
    for bad in ("1", lines[1].replace(lines[1].split(",")[1], "lots", 1)):
        csv.write_text("\n".join([lines[0], bad]) + "\n")
        with pytest.raises(SystemExit) as err:
            lcrs_main(["train", "--episodes", "3", "--resume", "--out", str(root / "train"), "--no-progress"])
        assert "episodes.csv line 2 is not an episode row" in str(err.value.code)
