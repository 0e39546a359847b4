"""``SweepFieldEnv``: the on-line sweeping task of the LCRS paper as a Gymnasium env."""

from __future__ import annotations

import math
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from sweep_env import geometry, sensors
from sweep_env.config import SweepConfig
from sweep_env.layout import Layout, goal_cells, make_layout

FORWARD, ROTATE_LEFT, ROTATE_RIGHT = 0, 1, 2
ACTION_NAMES = ("forward", "rotate_left", "rotate_right")

try:  # numpy's C function, without the Python wrapper's axis handling (2x faster on small arrays)
    from numpy._core.multiarray import count_nonzero as _count_nonzero
except ImportError:  # pragma: no cover - other numpy layouts
    _count_nonzero = np.count_nonzero

# Values of the per-cell sweep state array.
NOT_WORKING, UNSWEPT, SWEPT = 0, 1, 2


class SweepFieldEnv(gym.Env):
    """A disk robot sweeping a square field with random obstacles (Yasutomi et al., LCRS).

    Observation: ``Discrete(54)``, see :func:`sweep_env.encode_obs`
    (front, left, right readings in {none, far, close} and alpha of eq. 2).
    Actions: 0 forward, 1 rotate left 45 degrees, 2 rotate right 45 degrees.
    Reward: eq. (3), ``2 * gain / gain_max - 1`` with the gain in swept cells.
    Terminates at the first step with coverage S_t >= ``coverage_goal``.

    All keyword arguments are those of :class:`sweep_env.SweepConfig`.
    """

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 30}

    def __init__(self, render_mode: str | None = None, **kwargs: Any) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}")
        self.config = cfg = SweepConfig(**kwargs)
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": cfg.render_fps}
        self.observation_space = spaces.Discrete(sensors.N_STATES)
        self.action_space = spaces.Discrete(3)

        self.gain_max = geometry.max_forward_gain(cfg.robot_radius, cfg.step_length)
        self._moves = [geometry.heading_vector(h, cfg.step_length) for h in range(8)]
        self._crescents: dict[tuple[int, int], np.ndarray] = {}
        self.layout: Layout | None = None
        self._state: np.ndarray | None = None
        if cfg.obstacle_grid is not None:
            self._set_layout(make_layout(cfg, None))
        elif cfg.layout_seed is not None:  # the paper's protocol: learn in one field
            self._set_layout(make_layout(cfg, np.random.default_rng(cfg.layout_seed)))
        self._renderer: Any = None
        self.x = self.y = 0.0
        self.heading = cfg.start_heading

    # ------------------------------------------------------------------ API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[int, dict[str, Any]]:
        super().reset(seed=seed)
        if options:
            raise ValueError(f"reset options are not supported, got {sorted(options)}")
        cfg = self.config
        if self.layout is None or (cfg.layout_seed is None and cfg.obstacle_grid is None):
            self._set_layout(make_layout(cfg, self.np_random))
        lay = self.layout
        assert lay is not None and self._state is not None
        np.copyto(self._state, self._template)
        row, col = lay.start
        self.x, self.y = col - lay.pad + 0.5, row - lay.pad + 0.5
        self.heading = cfg.start_heading
        self._cell = lay.flat(row, col)
        self._swept = 0
        self._swept += self._sweep(self._cell)
        self._steps = 0
        self.lower_bound_steps = math.ceil((self._target - self._swept) / self.gain_max)
        obs, info = self._observe(0, False)
        if self.render_mode == "human":
            self.render()
        return obs, info

    def step(self, action: Any) -> tuple[int, SupportsFloat, bool, bool, dict[str, Any]]:
        if self._state is None:
            raise RuntimeError("call reset() before step()")
        if action not in (0, 1, 2):  # accepts Python and numpy integers
            raise ValueError(f"action must be 0 (forward), 1 (rotate left) or 2 (rotate right), got {action!r}")
        gain = 0
        collided = False
        if action == FORWARD:
            moved = self._try_forward()
            if moved is None:
                collided = True
            else:
                gain = self._sweep(moved)
                self._swept += gain
        elif action == ROTATE_LEFT:
            self.heading = (self.heading + 1) % 8
        else:
            self.heading = (self.heading - 1) % 8
        self._steps += 1
        # Eq. (3) with Delta S_t / Delta S_max = gain / gain_max (both in cells).
        reward = 2.0 * gain / self.gain_max - 1.0
        if reward > 1.0:  # only with motion_noise: a longer-than-nominal step
            reward = 1.0
        terminated = self._swept >= self._target
        obs, info = self._observe(gain, collided)
        if self.render_mode == "human":
            self.render()
        return obs, reward, terminated, False, info

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array' or 'human'")
            return None
        from sweep_env import render

        if self._state is None:
            raise RuntimeError("call reset() before render()")
        frame = render.draw_frame(self)
        if self.render_mode == "rgb_array":
            return frame
        if self._renderer is None:
            self._renderer = render.HumanWindow(frame.shape[1], frame.shape[0], self.config.render_fps)
        self._renderer.show(frame)
        return None

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # ----------------------------------------------------------- properties
    @property
    def coverage(self) -> float:
        """S_t of eq. (1), as a fraction of the working field."""
        return self._swept / self._working_area

    @property
    def swept_mask(self) -> np.ndarray:
        """Bool (field_size, field_size) array of swept cells."""
        lay = self.layout
        assert lay is not None and self._state is not None
        p = lay.pad
        return self._state.reshape(lay.shape)[p:-p, p:-p] == SWEPT

    @property
    def working_mask(self) -> np.ndarray:
        """Bool (field_size, field_size) array of the working field."""
        lay = self.layout
        assert lay is not None
        p = lay.pad
        return lay.working[p:-p, p:-p]

    # ------------------------------------------------------------- internals
    def _set_layout(self, lay: Layout) -> None:
        self.layout = lay
        self._template = np.where(lay.working, UNSWEPT, NOT_WORKING).astype(np.int8).ravel()
        if self._state is None or self._state.shape != self._template.shape:
            self._state = self._template.copy()
            self._crescents.clear()
        self._reach = lay.reach.ravel()
        lo = int(lay.footprint.min())
        self._footprint = (lay.footprint - lo, lo)
        self._dist_flat = lay.distances.ravel()
        self._reading_flat = lay.readings.ravel()
        self._working_area = lay.working_area
        self._target = goal_cells(self.config.coverage_goal, lay.working_area)

    def _sweep(self, cell: int) -> int:
        """Mark the footprint at ``cell`` swept; return the number of newly swept cells."""
        offsets, lo = self._footprint
        window = self._state[cell + lo :]  # a view: relative offsets avoid an index array per call
        gain = int(_count_nonzero(window.take(offsets) == UNSWEPT))
        window.put(offsets, SWEPT)
        return gain

    def _try_forward(self) -> int | None:
        """Move forward if the footprint stays in the reachable free space; return the new cell."""
        cfg = self.config
        if cfg.noisy_motion:
            len_std, ang_std = cfg.motion_noise
            rng = self.np_random
            length = cfg.step_length + (rng.normal(0.0, len_std) if len_std else 0.0)
            angle = math.radians(45.0 * self.heading + (rng.normal(0.0, ang_std) if ang_std else 0.0))
            vx, vy = length * math.cos(angle), -length * math.sin(angle)
        else:
            vx, vy = self._moves[self.heading]
        nx, ny = self.x + vx, self.y + vy
        lay = self.layout
        col, row = math.floor(nx) + lay.pad, math.floor(ny) + lay.pad
        if not (0 <= row < lay.shape[0] and 0 <= col < lay.shape[1]):
            return None
        cell = row * lay.stride + col
        if not self._reach[cell]:
            return None
        self.x, self.y, self._cell = nx, ny, cell
        return cell

    def _crescent(self, shift: tuple[int, int]) -> tuple[np.ndarray, int]:
        """Crescent of a move by ``shift`` as (offsets from lo, lo) relative to the new cell."""
        cres = self._crescents.get(shift)
        if cres is None:
            flat = geometry.flat_offsets(geometry.crescent_offsets(self.config.robot_radius, shift), self.layout.stride)
            lo = int(flat.min())
            cres = self._crescents[shift] = (flat - lo, lo + shift[1] * self.layout.stride + shift[0])
        return cres

    def front_swept(self) -> float:
        """S'_t: swept fraction of the working cells a noise-free forward move would add (eq. 2)."""
        x, y = self.x, self.y
        vx, vy = self._moves[self.heading]
        offsets, lo = self._crescent((math.floor(x + vx) - math.floor(x), math.floor(y + vy) - math.floor(y)))
        v = self._state[self._cell + lo :].take(offsets)
        sweepable = _count_nonzero(v)
        if sweepable == 0:
            return 1.0
        return (sweepable - _count_nonzero(v == UNSWEPT)) / sweepable

    def _observe(self, gain: int, collided: bool) -> tuple[int, dict[str, Any]]:
        cfg = self.config
        h, cell = self.heading, self._cell
        base = 8 * cell
        dirs = (base + h, base + (h + 2) % 8, base + (h - 2) % 8)  # front, left (+90), right (-90)
        flat = self._dist_flat
        d = [flat.item(i) for i in dirs]
        if cfg.sensor_noise:
            noise = self.np_random.normal(0.0, cfg.sensor_noise, size=3)
            d = [d[i] + float(noise[i]) for i in range(3)]
            rd = [sensors.reading(x, cfg.close_range, cfg.far_range) for x in d]
        else:
            flat = self._reading_flat
            rd = [flat.item(i) for i in dirs]
        fs = self.front_swept()
        alpha = 1 if fs >= cfg.theta else 0
        if cfg.swept_flip_prob and self.np_random.random() < cfg.swept_flip_prob:
            alpha = 1 - alpha
        obs = ((rd[0] * 3 + rd[1]) * 3 + rd[2]) * 2 + alpha
        info = {
            "coverage": self._swept / self._working_area,
            "coverage_gain": gain / self._working_area,
            "front_swept": float(fs),
            "position": (self.x, self.y),
            "heading": h,
            "distances": (d[0], d[1], d[2]),
            "collided": collided,
            "lower_bound_steps": self.lower_bound_steps,
        }
        return obs, info
