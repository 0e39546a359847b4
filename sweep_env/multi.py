"""Several robots sweeping one field: a PettingZoo ``ParallelEnv`` on SweepField-v0's dynamics.

``sweep_env.parallel_env(n_robots=2, **keywords of SweepField-v0)``; ``sweep_env.aec_env(...)`` is the
AEC version (PettingZoo's ``parallel_to_aec``). Needs the ``multi`` extra (``pip install 'sweepfield[multi]'``).

The rules (docs/multi.md):

* Robot ``robot_i`` has SweepField-v0's observation in its ``obs_mode`` (``"discrete"`` as ``np.int64``, the
  dtype of its ``Discrete(54)`` space, which PettingZoo's API test checks) from its own sensors, in which
  the other robots' bodies are obstacles (to its sensors and to its moves), and the same three actions.
  Egocentric maps show the team's swept map.
* One swept map; S_t and the goal belong to the team: every robot terminates when the team's coverage
  reaches ``coverage_goal``, and every robot is truncated after ``max_cycles`` team steps.
* Each robot's reward is eq. (3) (or ``reward_mode``'s) on the cells it newly swept itself. Robots act in order,
  so under ``"coverage_tv"`` a robot's boundary change counts cells the robots before it swept this step as
  swept: the team's total is exact, its split between robots follows the order.
* A team step applies the robots' actions in index order: robot i moves (or turns) seeing robots before it
  where they have just moved and robots after it where they stood. A move into another robot is blocked,
  as against a wall: the robot stays and gets -1. A cell two robots sweep in the same step is the lower
  index's. So robots never overlap.
* Start: robot 0 at the centre of the field with ``start_heading``, as in SweepField-v0; the others on
  rings around it (radius 25, 50, ... px), at angles spread evenly from a random offset drawn from the
  env's generator, each facing away from the centre (to the nearest of the 8 headings), never overlapping.
"""

from __future__ import annotations

import functools
import math
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from pettingzoo import ParallelEnv

from sweep_env import geometry, noise, observations, render
from sweep_env.config import check_int, config_from
from sweep_env.dynamics import SWEPT, Field, lower_bound_steps
from sweep_env.layout import Layout, LayoutError, episode_seed, pinned_layout, seeded_layout

MAX_CYCLES = 100_000  # team steps, as SweepField-v0's time limit
MAX_ROBOTS = noise.MAX_ROBOTS  # the noise counters leave room for 16 robots per step


class SweepFieldParallelEnv(ParallelEnv):
    """``n_robots`` robots on one SweepField-v0 field (PettingZoo parallel API). See the module docstring."""

    metadata = {"name": "sweepfield_v0", "render_modes": ["rgb_array", "human"], "render_fps": 30}

    def __init__(
        self, n_robots: int = 2, render_mode: str | None = None, max_cycles: int = MAX_CYCLES, **kwargs: Any
    ) -> None:
        self.n_robots = check_int("n_robots", n_robots, 1, MAX_ROBOTS)
        self.max_cycles = check_int("max_cycles", max_cycles, 1, 10**9)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}")
        self.config = cfg = config_from(kwargs)
        if cfg.continuous:
            raise ValueError("action_mode='continuous' steers one robot (SweepField-v0 and its vector env), not a team")
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": cfg.render_fps}
        self.possible_agents = [f"robot_{i}" for i in range(self.n_robots)]
        self.agents: list[str] = []
        self.field = Field(cfg, self.n_robots)
        # Egocentric maps share the team's swept map: every robot's maps hear every sweep.
        self.egos = [observations.EgoMaps(cfg) for _ in range(self.n_robots)] if cfg.obs_mode == "egocentric" else []
        self.field.listeners.extend(self.egos)
        self.np_random, _ = seeding.np_random(None)
        self.pinned: Layout | None = pinned_layout(cfg)
        self.layout: Layout | None = self.pinned
        if self.pinned is not None:
            self.field.set_layout(self.pinned)
        self._screen = render.Screen(render_mode, cfg.render_fps)  # opens a window only when shown
        self.steps = 0

    @functools.cache  # noqa: B019 - one space object per agent, as PettingZoo's test requires
    def observation_space(self, agent: str) -> spaces.Space:
        return observations.observation_space(self.config)

    @functools.cache  # noqa: B019
    def action_space(self, agent: str) -> spaces.Space:
        return spaces.Discrete(3)

    @property
    def state_space(self) -> spaces.Box:
        fs = self.config.field_size
        return spaces.Box(0, 1, shape=(3, fs, fs), dtype=np.uint8)

    # ------------------------------------------------------------------ API
    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        """Start an episode; ``options={"layout_seed": k}`` chooses its layout (an unpinned env only). Other keys
        are passed over: PettingZoo's API test sends ``{"options": 1}``."""
        if seed is not None:
            self.np_random, _ = seeding.np_random(seed)
        cfg = self.config
        layout_seed = episode_seed(cfg, self.np_random, options, allowed=tuple(options or ()))
        self.layout = self.pinned or seeded_layout(cfg, layout_seed)
        self.field.use_layout(self.layout, layout_seed)
        f = self.field
        for ego in self.egos:
            ego.reset(self.layout, f.body)
        f.reset(self._start_poses(), noise.draw_seed(self.np_random) if cfg.noisy else 0)
        self.steps = 0
        self.agents = list(self.possible_agents)
        self.lower_bound_steps = lower_bound_steps(f.target, f.swept, f.body.max_gain, self.n_robots)
        obs, infos = {}, {}
        for i, a in enumerate(self.agents):
            obs[a], infos[a] = self._observe(i, 0, f.body.gain_max[f.heading[i]], False)
        if self.render_mode == "human":
            self.render()
        return obs, infos

    def step(self, actions: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        if not self.agents:
            raise RuntimeError("the episode is over: call reset()")
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise ValueError(f"step needs an action for every live robot; missing {missing}")
        f = self.field
        f.begin_step()
        results = []
        for i, a in enumerate(self.agents):
            action = actions[a]
            if action not in (0, 1, 2):
                raise ValueError(
                    f"action of {a} must be 0 (forward), 1 (rotate left) or 2 (rotate right), got {action!r}"
                )
            results.append(f.act(i, action))  # eq. (3) on the robot's own gain
        self.steps += 1
        done = f.swept >= f.target
        cut = not done and self.steps >= self.max_cycles
        obs, rewards, terms, truncs, infos = {}, {}, {}, {}, {}
        for i, a in enumerate(self.agents):
            gain, gain_max, collided, reward = results[i]
            obs[a], infos[a] = self._observe(i, gain, gain_max, collided)
            rewards[a], terms[a], truncs[a] = reward, done, cut
        if done or cut:
            self.agents = []
        if self.render_mode == "human":
            self.render()
        return obs, rewards, terms, truncs, infos

    def state(self) -> np.ndarray:
        """The global map, (3, field_size, field_size) uint8: swept cells, obstacles, robots' footprints."""
        lay, f = self.layout, self.field
        p = lay.pad
        state = f.state.reshape(lay.shape)[p:-p, p:-p]
        robots = np.zeros(lay.shape, dtype=bool)
        for i in range(self.n_robots):
            ys, xs = np.divmod(lay.footprint + f.cell[i], lay.stride)
            robots[ys, xs] = True
        return np.stack([state == SWEPT, lay.obstacles, robots[p:-p, p:-p]]).astype(np.uint8)

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            return None
        frame = render.draw_field(self.field, self.config, render.ROBOT_COLORS)
        if self.config.render_overlay:  # the team's coverage and step (each robot's own numbers are in its info)
            render.draw_overlay(frame, render.overlay_lines(self.field.coverage, self.steps), self.config.render_scale)
        return self._screen.present(frame)

    def close(self) -> None:
        self._screen.close()

    @property
    def coverage(self) -> float:
        return self.field.coverage

    @property
    def robot_overlap(self) -> float:
        """The share of swept cells that more than one robot has swept."""
        f = self.field
        return f.shared_cells / f.swept if f.swept else 0.0

    # ------------------------------------------------------------- internals
    def _start_poses(self) -> list[tuple[int, int, int]]:
        """Robot 0 at the centre; the others on rings around it, spread from a random angle (module docstring)."""
        lay, cfg = self.layout, self.config
        r = cfg.robot_radius
        row0, col0 = lay.start
        poses = [(row0, col0, cfg.start_heading)]
        k = self.n_robots - 1
        if k == 0:
            return poses  # exactly SweepField-v0: no draw from the generator
        overlap = geometry.overlap_table(r)
        offset = float(self.np_random.uniform(0.0, 2.0 * math.pi))
        placed = [(row0, col0)]
        for ring in range(1, 40):
            radius = ring * (2 * r + 5)
            slots = max(k, int(2 * math.pi * radius / (2 * r + 5)))
            for s in range(slots):
                if len(placed) > k:
                    break
                phi = offset + 2 * math.pi * s / slots
                row, col = row0 - round(radius * math.sin(phi)), col0 + round(radius * math.cos(phi))
                if not (0 <= row < lay.shape[0] and 0 <= col < lay.shape[1]) or not lay.reach[row, col]:
                    continue
                if any(
                    abs(row - pr) <= 2 * r and abs(col - pc) <= 2 * r and overlap[row - pr + 2 * r, col - pc + 2 * r]
                    for pr, pc in placed
                ):
                    continue
                placed.append((row, col))
                poses.append((row, col, round(phi / (math.pi / 4)) % 8))
            if len(placed) > k:
                return poses
        raise LayoutError(f"no room for {self.n_robots} robots around the start of this field")

    def _observe(self, i: int, gain: int, gain_max: int, collided: bool) -> tuple[Any, dict[str, Any]]:
        f = self.field
        reading = f.observe(i)
        obs = observations.encode(self.config, f, i, reading, self.egos[i] if self.egos else None)
        info = f.info(i, gain, gain_max, collided, reading, self.lower_bound_steps)
        info["robot_overlap"] = self.robot_overlap
        return (np.int64(obs) if self.config.obs_mode == "discrete" else obs), info


def parallel_env(n_robots: int = 2, **kwargs: Any) -> SweepFieldParallelEnv:
    """``n_robots`` robots on a SweepField-v0 field, as a PettingZoo ``ParallelEnv``."""
    return SweepFieldParallelEnv(n_robots=n_robots, **kwargs)


def aec_env(n_robots: int = 2, **kwargs: Any):
    """The same as a PettingZoo AEC env (``parallel_to_aec``)."""
    from pettingzoo.utils.conversions import parallel_to_aec

    return parallel_to_aec(parallel_env(n_robots, **kwargs))


__all__ = ["MAX_CYCLES", "SweepFieldParallelEnv", "aec_env", "parallel_env"]
