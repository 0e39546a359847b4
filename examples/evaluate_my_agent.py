"""Score your own agent on the benchmark, end to end: a hand-written policy, one evaluate() call, a result file.

    python examples/evaluate_my_agent.py --out results/bouncer.json            # a quick look: 3 layouts a family
    python examples/evaluate_my_agent.py --out results/bouncer.json --full     # the whole suite: a leaderboard entry

The same from the command line (this file's ``make_policy``):

    sweepfield evaluate --policy examples.evaluate_my_agent:make_policy --suite heldout-v1 --out results/bouncer.json

The policy reads the paper's 54 discrete states (docs/observations.md): it goes forward until its front sensor
reads "close", then turns one way (chosen at random) until the front clears; on swept ground it sometimes turns at
random, to leave the strips it has swept. Its randomness comes from an RNG that ``seed_actions`` reseeds:
evaluate calls it before every episode, so a result does not depend on the order of the episodes.
"""

from __future__ import annotations

import argparse
import random

import sweep_env
from sweep_env.benchmark import evaluate, load_result
from sweep_env.sensors import CLOSE


class Bouncer:
    """Forward until blocked, then turn (one way, chosen at random, until the front clears); on swept ground, turn
    at random now and then."""

    name = "bouncer"
    description = "hand-written: forward until blocked, then turn one random way; on swept ground turn at random"

    def __init__(self, turn_on_swept: float = 0.15) -> None:
        self.turn_on_swept = turn_on_swept
        self.rng = random.Random(0)
        self.turning: int | None = None

    def seed_actions(self, seed: int) -> None:
        self.rng = random.Random(seed)

    def begin_episode(self, obs: int) -> None:
        self.turning = None

    def act(self, obs: int) -> int:
        o = sweep_env.decode_obs(obs)
        if o.front == CLOSE:
            if self.turning is None:
                self.turning = self.rng.choice((sweep_env.ROTATE_LEFT, sweep_env.ROTATE_RIGHT))
            return self.turning
        self.turning = None
        if o.alpha == 1 and self.rng.random() < self.turn_on_swept:
            return self.rng.choice((sweep_env.ROTATE_LEFT, sweep_env.ROTATE_RIGHT))
        return sweep_env.FORWARD


def make_policy() -> Bouncer:
    """What ``sweepfield evaluate --policy examples.evaluate_my_agent:make_policy`` calls."""
    return Bouncer()


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", default="results/bouncer.json")
    p.add_argument("--suite", default="heldout-v1")
    p.add_argument("--full", action="store_true", help="every layout of the suite (else the first 3 per family)")
    args = p.parse_args()
    result = evaluate(Bouncer(), args.suite, limit=None if args.full else 3, seed=0)
    result.save(args.out)
    assert load_result(args.out) == result  # the file reads back equal
    for family, agg in result.summary["families"].items():
        lo, hi = agg["ci"]
        iqm, done = agg["iqm"], agg["completed"]
        print(f"{family:11s} T80 / lower bound: IQM {iqm:.2f} [{lo:.2f}, {hi:.2f}], completed {done:.0%}")
    print(f"wrote {args.out}" + (" (limited: --full makes a leaderboard entry)" if result.limited else ""))


if __name__ == "__main__":
    main()
