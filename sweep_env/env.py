"""``SweepFieldEnv``: the on-line sweeping task of the LCRS paper as a Gymnasium env."""

from __future__ import annotations

from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np

from sweep_env import noise, observations, render, sensors
from sweep_env.config import config_from
from sweep_env.dynamics import Field, lower_bound_steps
from sweep_env.layout import Layout, episode_seed, pinned_layout, seeded_layout
from sweep_env.steering import action_space, steering_action

FORWARD, ROTATE_LEFT, ROTATE_RIGHT = 0, 1, 2
ACTION_NAMES = ("forward", "rotate_left", "rotate_right")


class SweepFieldEnv(gym.Env):
    """A disk robot sweeping a square field with random obstacles (Yasutomi et al., LCRS).

    Observation: ``Discrete(54)``, see :func:`sweep_env.encode_obs`
    (front, left, right readings in {none, far, close} and alpha of eq. 2); with
    ``obs_mode="features"`` or ``"egocentric"`` the spaces of :mod:`sweep_env.observations`.
    Actions: 0 forward, 1 rotate left 45 degrees, 2 rotate right 45 degrees; with ``action_mode="continuous"``
    a (forward, turn) pair in [-1, 1] (:mod:`sweep_env.steering`).
    Reward: eq. (3), ``2 * gain / gain_max - 1`` with the gain in swept cells and
    ``gain_max`` (Delta S_max) the cells a forward move adds on fresh ground (``reward_mode``:
    :mod:`sweep_env.rewards`).
    Terminates at the first step with coverage S_t >= ``coverage_goal``.

    All keyword arguments are those of :class:`sweep_env.SweepConfig`.
    """

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 30}

    def __init__(self, render_mode: str | None = None, **kwargs: Any) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}")
        self.config = cfg = config_from(kwargs)
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": cfg.render_fps}
        self.observation_space = observations.observation_space(cfg)
        self.action_space = action_space(cfg)
        self.field = Field(cfg, 1)
        self.ego = observations.EgoMaps(cfg) if cfg.obs_mode == "egocentric" else None
        if self.ego is not None:
            self.field.listeners.append(self.ego)
        self.pinned: Layout | None = pinned_layout(cfg)
        self.layout: Layout | None = self.pinned
        if self.pinned is not None:
            self.field.set_layout(self.pinned)
        self._screen = render.Screen(render_mode, cfg.render_fps)  # opens a window only when shown
        self._started = False
        self._t, self._return, self._reading = 0, 0.0, None  # the overlay's step, return and last reading

    # ------------------------------------------------------------------ API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[int, dict[str, Any]]:
        """Start an episode; ``options={"layout_seed": k}`` chooses its layout (an unpinned env only)."""
        super().reset(seed=seed)
        cfg = self.config
        layout_seed = episode_seed(cfg, self.np_random, options)
        self.layout = self.pinned or seeded_layout(cfg, layout_seed)
        self.field.use_layout(self.layout, layout_seed)
        f = self.field
        row, col = self.layout.start
        if self.ego is not None:
            self.ego.reset(self.layout, f.body)
        f.reset([(row, col, cfg.start_heading)], noise.draw_seed(self.np_random) if cfg.noisy else 0)
        self._t, self._return = 0, 0.0  # for render_overlay
        self.lower_bound_steps = lower_bound_steps(f.target, f.swept, f.body.max_gain)
        self._started = True
        obs, info = self._observe(0, f.body.gain_max[cfg.start_heading], False)
        if self.render_mode == "human":
            self.render()
        return obs, info

    def step(self, action: Any) -> tuple[int, SupportsFloat, bool, bool, dict[str, Any]]:
        """Apply ``action`` (0 forward, 1 rotate left, 2 rotate right); return the observation, the eq. (3)
        reward, whether the coverage goal is reached, False (the time limit is Gymnasium's), and the info."""
        if not self._started:
            raise RuntimeError("call reset() before step()")
        f = self.field
        if self.config.continuous:
            steer = steering_action(action)
            f.begin_step()
            gain, gain_max, collided, reward = f.steer(0, steer)  # turn, move and eq. (3)
        else:
            if action not in (0, 1, 2):  # accepts Python and numpy integers
                raise ValueError(f"action must be 0 (forward), 1 (rotate left) or 2 (rotate right), got {action!r}")
            f.begin_step()
            gain, gain_max, collided, reward = f.act(0, action)  # the move and eq. (3)
        terminated = f.swept >= f.target
        self._t += 1
        self._return += reward
        obs, info = self._observe(gain, gain_max, collided)
        if self.render_mode == "human":
            self.render()
        return obs, reward, terminated, False, info

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array' or 'human'")
            return None
        if not self._started:
            raise RuntimeError("call reset() before render()")
        frame = render.draw_frame(self)
        if self.config.render_overlay:
            r = self._reading  # S'_t as it is; alpha as observed (flipped on a misread)
            s_t, alpha = (r.front_swept, sensors.decode_obs(r.code).alpha) if r is not None else (None, None)
            lines = render.overlay_lines(self.coverage, self._t, s_t, alpha, self._return)
            render.draw_overlay(frame, lines, self.config.render_scale)
        return self._screen.present(frame)

    def close(self) -> None:
        self._screen.close()

    def get_keys_to_action(self) -> dict[tuple[int, ...], int]:
        """Keyboard play's key map (``gymnasium.utils.play``, examples/play.py): up arrow or W forward, left arrow
        or A rotate left, right arrow or D rotate right."""
        import os

        os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
        import pygame

        keys = {FORWARD: (pygame.K_UP, pygame.K_w), ROTATE_LEFT: (pygame.K_LEFT, pygame.K_a)}
        keys[ROTATE_RIGHT] = (pygame.K_RIGHT, pygame.K_d)
        return {(k,): action for action, ks in keys.items() for k in ks}

    # ----------------------------------------------------------- properties
    @property
    def coverage(self) -> float:
        """S_t of eq. (1), as a fraction of the working field."""
        return self.field.coverage

    @property
    def layout_seed(self) -> int:
        """The seed of this episode's layout (``info["layout_seed"]``; CUSTOM_LAYOUT for a custom map)."""
        return self.field.layout_seed

    @property
    def gain_max(self) -> tuple[int, ...]:
        """Delta S_max of eq. (3) per heading: the cells a forward move adds on fresh ground."""
        return self.field.body.gain_max

    @property
    def swept_mask(self) -> np.ndarray:
        """Bool (field_size, field_size) array of swept cells."""
        from sweep_env.dynamics import SWEPT

        lay = self.layout
        p = lay.pad
        return self.field.state.reshape(lay.shape)[p:-p, p:-p] == SWEPT

    @property
    def working_mask(self) -> np.ndarray:
        """Bool (field_size, field_size) array of the working field."""
        lay = self.layout
        p = lay.pad
        return lay.working[p:-p, p:-p]

    def front_swept(self) -> float:
        """S'_t of eq. (2) for the robot as it stands."""
        return self.field.front_swept(0)

    # ------------------------------------------------------------- internals
    def _observe(self, gain: int, gain_max: int, collided: bool) -> tuple[Any, dict[str, Any]]:
        f = self.field
        self._reading = reading = f.observe(0)
        obs = observations.encode(self.config, f, 0, reading, self.ego)
        return obs, f.info(0, gain, gain_max, collided, reading, self.lower_bound_steps)
