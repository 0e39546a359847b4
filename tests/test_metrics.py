"""The field's metrics on a scripted trajectory, against values computed by hand."""

from __future__ import annotations

import math

import gymnasium as gym
import pytest
from helpers import disk

from baselines.experiments.metrics import episode_metrics, mean_coverage_curve, summarize, time_to
from baselines.experiments.protocol import TrialRecord
from lcrs_agent import run_episode
from sweep_env import FORWARD, ROTATE_LEFT, ROTATE_RIGHT

OPEN = "\n".join(["." * 20] * 20)  # 200 x 200 px: start at cell (100, 100), heading east


class Script:
    """Plays a fixed list of actions."""

    def __init__(self, actions: list[int]) -> None:
        self.actions = actions

    def begin_episode(self, obs: int) -> None:
        self.i = 0

    def act(self, obs: int) -> int:
        self.i += 1
        return self.actions[self.i - 1]

    def observe(self, reward: float, next_obs: int, terminated: bool, truncated: bool) -> None:
        pass


# East to the wall (8 moves to x = 180, one blocked), north-east once, east into the wall again, then back west
# over swept ground.
SCRIPT = [FORWARD] * 9 + [ROTATE_LEFT, FORWARD, ROTATE_RIGHT, FORWARD] + [ROTATE_LEFT] * 4 + [FORWARD]
STEP_OF_MOVE = [0, 1, 2, 3, 4, 5, 6, 7, 8, 11, 18]  # the step after which the robot stood at each centre


def test_motion_metrics_of_a_scripted_trajectory():
    env = gym.make("SweepField-v0", layout=OPEN, max_episode_steps=len(SCRIPT))
    res = run_episode(env, Script(SCRIPT), seed=0, curve_every=4)
    # By hand: centres (100 + 10 k, 100) for k = 0..8, then (187, 93) and back west to (177, 93); the 9th move
    # and the one east from (187, 93) hit the wall.
    centres = [(100 + 10 * k, 100) for k in range(9)] + [(187, 93), (177, 93)]
    swept = [disk(*centres[0])]
    for c in centres[1:]:
        swept.append(swept[-1] | disk(*c))
    gained = len(swept[-1]) - len(swept[0])
    assert (res.steps, res.forward, res.rotations, res.blocked) == (18, 10, 6, 2)
    assert res.path_px == pytest.approx(80 + 7 * math.sqrt(2) + 10)
    assert res.gained == gained
    assert res.gain_max_sum == 9 * 190 + 193  # Delta S_max of each move that moved: 8 + 1 axis, 1 diagonal
    assert 0 < res.overlap == pytest.approx(1 - gained / (9 * 190 + 193))
    # Coverage after steps 4, 8, 12, 16: what was swept by then.
    working = env.unwrapped.layout.working_area

    def at(step: int) -> float:
        return len(swept[max(k for k, s in enumerate(STEP_OF_MOVE) if s <= step)]) / working

    assert res.curve == pytest.approx([at(4), at(8), at(12), at(16)])
    first5 = next(k for k in range(11) if len(swept[k]) / working >= 0.05)
    assert res.coverage_steps[0.05] == STEP_OF_MOVE[first5]


def record(episodes: list[dict]) -> TrialRecord:
    return TrialRecord("a", 0, 0, 0, episodes)


def ep(steps: int, path: float, rot: int, blocked: int, overlap: float, marks: dict, curve: list | None = None):
    e = {
        "steps": steps,
        "ret": 0.0,
        "terminated": True,
        "coverage": 0.8,
        "path_px": path,
        "rotations": rot,
        "blocked": blocked,
        "overlap": overlap,
        "coverage_steps": {f"{k:.2f}": v for k, v in marks.items()},
    }
    if curve is not None:
        e["curve"] = curve
    return e


def test_metrics_average_over_the_window_then_over_trials():
    a = record([ep(900, 1.0, 1, 1, 0.9, {}), ep(100, 10.0, 2, 3, 0.2, {0.9: 90}), ep(300, 30.0, 4, 5, 0.4, {0.9: 70})])
    b = record([ep(500, 50.0, 6, 7, 0.6, {0.9: 110, 0.99: 400})])
    m = episode_metrics([a, b], last=2)  # a: its last two episodes; b: its only one
    assert m == pytest.approx(
        {
            "t80": (200 + 500) / 2,
            "path_px": (20 + 50) / 2,
            "rotations": (3 + 6) / 2,
            "blocked": (4 + 7) / 2,
            "overlap": (0.3 + 0.6) / 2,
        }
    )
    assert time_to([a, b], 0.9, last=2) == (pytest.approx(90.0), 1.0)
    assert time_to([a, b], 0.99, last=2) == (pytest.approx(400.0), pytest.approx(1 / 3))
    s = summarize([a, b], last=2)[0]
    assert (s.last_mean, s.path_px, s.t90, s.t99) == (pytest.approx(350.0), pytest.approx(35.0), 90.0, 400.0)


def test_coverage_curve_holds_the_final_value_after_an_early_end():
    a = record([ep(1, 0, 0, 0, 0, {}, [0.2, 0.5]), ep(1, 0, 0, 0, 0, {}, [0.4, 0.6, 0.8])])
    b = record([ep(1, 0, 0, 0, 0, {}, [0.1])])
    steps, mean, lo, hi = mean_coverage_curve([a, b])
    assert list(steps) == [100, 200, 300]
    run_a = [0.3, 0.55, 0.65]  # (0.2, 0.5, 0.5) and (0.4, 0.6, 0.8)
    assert list(mean) == pytest.approx([(r + 0.1) / 2 for r in run_a])
    assert list(lo) == pytest.approx([0.1, 0.1, 0.1]) and list(hi) == pytest.approx(run_a)
