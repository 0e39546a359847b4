"""LCRS: tabular SARSA over macro actions (paper section III), for any Discrete/Discrete Gymnasium env.

Read top to bottom: selection (eq. 8), application (Steps 1-5), the SARSA
update over a whole application (eq. 19), experiences (eq. 9), and the call
into generation (eqs. 11-16) every N macro time steps.
"""

from __future__ import annotations

import math
import os
import random
from collections import deque
from os import PathLike
from typing import Any

import gymnasium as gym

from lcrs_agent import checkpoint
from lcrs_agent.config import LCRSConfig
from lcrs_agent.generation import Experience, generate
from lcrs_agent.macro import Macro, MacroSet
from sweep_env.files import write_json


class LCRSAgent:
    """The LCRS learner. One instance learns on one env's ``Discrete`` state and action spaces.

    Drive it with :func:`lcrs_agent.train` or by hand: ``begin_episode()``, then
    per step ``a = act(obs)``, ``env.step(a)``, ``observe(reward, next_obs,
    terminated, truncated)``. With ``learning = False`` (see :func:`lcrs_agent.evaluate`)
    it applies macros the same way but updates nothing and generates nothing.
    """

    def __init__(self, n_states: int, n_actions: int, config: LCRSConfig | None = None, seed: int | None = None):
        for name, v in (("n_states", n_states), ("n_actions", n_actions)):
            if not (isinstance(v, int) and v >= 1):
                raise ValueError(f"{name} must be an integer >= 1, got {v!r}")
        self.config = config if config is not None else LCRSConfig()
        self.n_states, self.n_actions = n_states, n_actions
        cfg = self.config
        self.macros = MacroSet(  # Step 0
            n_states, n_actions, cfg.max_length, cfg.initial_q, cfg.max_macros_per_state, cfg.copy_primitives
        )
        self.rng = random.Random(seed)
        self.history: deque[Experience] = deque(maxlen=self.config.history_size)  # H_u, eq. (10)
        self.u = 0  # macro time steps so far: eq. (19) updates
        self.applied = 0  # macro applications started (learning or frozen); equals u while learning
        self.episodes = 0
        self.total_steps = 0
        self.generated = {"combined": 0, "added": 0}
        self.learning = True
        self.metadata: dict[str, Any] = {}
        self.begin_episode()

    @classmethod
    def for_env(cls, env: gym.Env, config: LCRSConfig | None = None, seed: int | None = None) -> LCRSAgent:
        """An agent sized for ``env``'s spaces, which must both be ``Discrete`` starting at 0."""
        for name in ("observation_space", "action_space"):
            space = getattr(env, name)
            if not isinstance(space, gym.spaces.Discrete) or space.start != 0:
                raise ValueError(f"LCRS needs a Discrete {name} starting at 0, got {space}")
        return cls(int(env.observation_space.n), int(env.action_space.n), config, seed)

    # ------------------------------------------------------------ selection
    def select(self, state: int) -> Macro:
        """Eq. (8): softmax over Q(m)/tau of the candidates M(state); shifted by max Q for stability."""
        cands = self.macros.by_state[state]
        if len(cands) == 1:
            return cands[0]
        weights = self._weights(cands)
        x = self.rng.random() * sum(weights)
        for m, w in zip(cands, weights, strict=True):
            x -= w
            if x < 0.0:
                return m
        return cands[-1]

    def probabilities(self, state: int) -> list[tuple[Macro, float]]:
        """P(m | state) of eq. (8) for every candidate."""
        cands = self.macros.by_state[state]
        w = self._weights(cands)
        z = sum(w)
        return [(m, x / z) for m, x in zip(cands, w, strict=True)]

    def _weights(self, cands: list[Macro]) -> list[float]:
        """Unnormalised eq. (8): exp((Q(m) - max Q) / tau)."""
        tau = self.config.tau
        qmax = max(m.q for m in cands)
        return [math.exp((m.q - qmax) / tau) for m in cands]

    # ---------------------------------------------------------- application
    def begin_episode(self, obs: int | None = None) -> None:
        """Forget any macro in progress: the next ``act`` selects afresh (Step 1)."""
        self._root: Macro | None = None  # the selected macro m of eq. (19)
        self._node: Macro | None = None  # the macro whose rule is being applied
        self._repeats = 0
        self._ret = 0.0  # sum_k gamma^(k-1) r_(t+k) so far
        self._discount = 1.0  # gamma^T
        self._k = 0  # T

    def act(self, obs: int) -> int:
        """The action for state ``obs``, following Steps 1-5 of macro application."""
        node = self._node
        if node is None:  # Step 1
            self._start(self.select(obs))
        elif obs == node.state:  # Step 3: s' = s, the same macro again (bounded)
            if self._repeats < self.config.max_repeats:
                self._repeats += 1
            else:
                self._switch(obs)
        else:
            child = node.children.get(obs)  # Step 4: the child whose state part is s'
            if child is not None:  # Step 5, found: descend
                self._node = child
                self._repeats = 0
            else:  # Step 5, not found: select from M(s')
                self._switch(obs)
        return self._node.action  # Step 2

    def observe(self, reward: float, next_obs: int, terminated: bool, truncated: bool) -> None:
        """Account the reward of the last action; at an episode's end, close the application."""
        self._ret += self._discount * reward
        self._discount *= self.config.gamma
        self._k += 1
        self.total_steps += self.learning
        if terminated:
            self._finish(0.0, terminal=True)
        elif truncated:  # bootstrap from the macro that would have been selected next
            self._finish(self.select(next_obs).q if self.learning else 0.0, terminal=True)
        if terminated or truncated:
            self.episodes += self.learning
            self.begin_episode()

    def _start(self, m: Macro) -> None:
        self._root = self._node = m
        self.applied += 1
        self._repeats = 0
        self._ret, self._discount, self._k = 0.0, 1.0, 0

    def _switch(self, obs: int) -> None:
        nxt = self.select(obs)
        self._finish(nxt.q, terminal=False)
        self._start(nxt)

    def _finish(self, q_next: float, terminal: bool) -> None:
        """Eq. (19) for the selected macro over its T steps, then record E_u (eq. 9)."""
        m = self._root
        if m is None or not self.learning:
            return
        target = self._ret + self._discount * q_next
        m.q = (1.0 - self.config.alpha) * m.q + self.config.alpha * target
        self.history.append(Experience(m, self._k, self._ret, terminal))
        self.u += 1
        if self.config.macros and self.u % self.config.history_size == 0:
            outcome = generate(self.macros, list(self.history), self.config, self.rng)
            if outcome is not None:
                self.generated[outcome] += 1

    # ------------------------------------------------------------ inspection
    @property
    def n_macros(self) -> int:
        return len(self.macros)

    @property
    def max_macro_length(self) -> int:
        return self.macros.longest

    # ------------------------------------------------------------ save/load
    def state_dict(self, metadata: dict[str, Any] | None = None) -> dict[str, Any]:
        """Everything needed to continue exactly: config, macro graph, Q, history, counters, RNG."""
        return checkpoint.to_dict(self, metadata or {})

    @classmethod
    def from_state_dict(cls, data: dict[str, Any]) -> LCRSAgent:
        return checkpoint.from_dict(cls, data)

    def seed_actions(self, seed: int) -> None:
        """Reseed the RNG that selection (and generation) draws from, as the deep learners' method of that name."""
        self.rng = random.Random(seed)

    def save(self, path: str | PathLike[str], metadata: dict[str, Any] | None = None) -> None:
        """Write a versioned JSON checkpoint atomically (temp file + rename). Call between episodes."""
        write_json(path, self.state_dict(metadata))

    @classmethod
    def load(cls, path: str | PathLike[str]) -> LCRSAgent:
        """Read a checkpoint written by :meth:`save`; a corrupt or foreign file raises
        :class:`~lcrs_agent.checkpoint.CheckpointError` (a ValueError) naming the file."""
        data = checkpoint.read_json(path)
        try:
            return cls.from_state_dict(data)
        except checkpoint.CheckpointError as err:
            raise checkpoint.CheckpointError(
                f"{os.fspath(path)}: {err}; it cannot be resumed or shown: train again into a new --out"
            ) from None
