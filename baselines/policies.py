"""Fixed policies that act from SweepField-v0's observation alone (the information LCRS has)."""

from __future__ import annotations

import random

from sweep_env import FORWARD, ROTATE_LEFT, ROTATE_RIGHT, encode_obs
from sweep_env.sensors import CLOSE, FAR, READING_NAMES

_READINGS = {"close": CLOSE, "far": FAR}
FRONT_STRIDE = encode_obs(1, 0, 0, 0)  # 18: obs = front * 18 + ...


def _front(obs: int) -> int:
    """The front reading of an observation: ``decode_obs(obs).front`` without building the tuple."""
    return int(obs) // FRONT_STRIDE


def _threshold(obstacle_reading: str) -> int:
    try:
        return _READINGS[obstacle_reading]
    except KeyError:
        raise ValueError(f"obstacle_reading must be 'close' or 'far', got {obstacle_reading!r}") from None


class _Fixed:
    """Fixed policies learn nothing: ``observe`` is a no-op."""

    def begin_episode(self, obs: int) -> None:
        pass

    def observe(self, reward: float, next_obs: int, terminated: bool, truncated: bool) -> None:
        pass


class Heuristic(_Fixed):
    """The paper's Heuristics: an obstacle in front -> rotate left, otherwise forward.

    ``obstacle_reading`` says which front reading counts as "an obstacle in
    front": ``'close'`` (default: within close_range, which includes every
    blocked move) or ``'far'`` (within far_range).
    """

    def __init__(self, obstacle_reading: str = "close") -> None:
        self.threshold = _threshold(obstacle_reading)

    def act(self, obs: int) -> int:
        return ROTATE_LEFT if _front(obs) >= self.threshold else FORWARD

    def __repr__(self) -> str:
        return f"Heuristic(obstacle_reading={READING_NAMES[self.threshold]!r})"


class RandomBounce(_Fixed):
    """Robot-vacuum bounce: forward until an obstacle is in front, bump, then turn a random 45-315 degrees.

    "In front" is the front reading ``obstacle_reading`` or closer. The robot
    then moves ``bump_steps`` more steps forward (default 1: a close reading
    leaves it 10-20 px short of the obstacle, and that strip would otherwise
    never be swept; a blocked step just costs a step), then turns 1-7
    rotations of 45 degrees in one random direction. Randomness comes from
    the policy's own RNG; ``begin_episode`` does not reseed it, so a run of
    episodes is reproducible from ``seed`` alone.
    """

    def __init__(self, seed: int | None = None, obstacle_reading: str = "close", bump_steps: int = 1) -> None:
        self.threshold = _threshold(obstacle_reading)
        if not (isinstance(bump_steps, int) and 0 <= bump_steps <= 10):
            raise ValueError(f"bump_steps must be an integer in [0, 10], got {bump_steps!r}")
        self.bump_steps = bump_steps
        self.rng = random.Random(seed)
        self._bumps = self._turns = 0
        self._turn = ROTATE_LEFT

    def begin_episode(self, obs: int) -> None:
        self._bumps = self._turns = 0

    def seed_actions(self, seed: int) -> None:
        """Reseed the RNG the turns draw from (a frozen evaluation reseeds it per episode)."""
        self.rng = random.Random(seed)

    def act(self, obs: int) -> int:
        if self._turns:
            self._turns -= 1
            return self._turn
        if _front(obs) < self.threshold:
            self._bumps = 0
            return FORWARD
        if self._bumps < self.bump_steps:
            self._bumps += 1
            return FORWARD
        self._bumps = 0
        self._turns = self.rng.randint(1, 7) - 1
        self._turn = self.rng.choice((ROTATE_LEFT, ROTATE_RIGHT))
        return self._turn


class RandomPolicy(_Fixed):
    """Uniform random actions from its own seeded RNG: the floor of every table."""

    def __init__(self, seed: int | None = None, n_actions: int = 3) -> None:
        self.rng = random.Random(seed)
        self.n_actions = n_actions

    def seed_actions(self, seed: int) -> None:
        """Reseed the RNG the actions draw from."""
        self.rng = random.Random(seed)

    def act(self, obs: int) -> int:
        return self.rng.randrange(self.n_actions)
