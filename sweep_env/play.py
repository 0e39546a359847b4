"""Drive the robot from the keyboard, in a pygame window (``examples/play.py``).

Keys: Up or W forward; Left or A rotate left 45 degrees; Right or D rotate right; R a new episode; Esc, Q or
closing the window ends. A press acts at once; a held key repeats one action every :data:`REPEAT_MS` ms, a pace a
person can steer with (a full turn takes 8 actions, 1.2 s held). An episode that ends starts the next one.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np

REPEAT_MS = 150
"""Milliseconds between the actions of a held key."""


def _quit_keys() -> tuple[tuple[int, ...], int]:
    import pygame

    return (pygame.K_ESCAPE, pygame.K_q), pygame.K_r


def play(
    env: gym.Env,
    seed: int | None = None,
    zoom: float = 2.0,
    repeat_ms: int = REPEAT_MS,
    on_step: Callable[[int, float, dict[str, Any]], None] | None = None,
) -> int:
    """Run ``env`` (``render_mode="rgb_array"``) from the keyboard until Esc, Q or the window closes; return the
    steps taken. ``on_step(action, reward, info)`` hears of each step."""
    import pygame

    if env.render_mode != "rgb_array":
        raise ValueError(f"play needs render_mode='rgb_array', got {env.render_mode!r}")
    if not zoom > 0:
        raise ValueError(f"zoom must be > 0, got {zoom!r}")
    actions = {keys[0]: a for keys, a in env.unwrapped.get_keys_to_action().items()}  # the env's key map
    quit_keys, reset_key = _quit_keys()
    pygame.display.init()
    pygame.display.set_caption("SweepField: arrows or WAD to move, R new episode, Esc or Q to quit")
    env.reset(seed=seed)
    frame = env.render()
    size = (int(frame.shape[1] * zoom), int(frame.shape[0] * zoom))
    screen = pygame.display.set_mode(size)
    clock = pygame.time.Clock()
    steps, next_repeat = 0, 0

    def step(action: int) -> None:
        nonlocal steps
        _, reward, terminated, truncated, info = env.step(action)
        steps += 1
        if on_step is not None:
            on_step(action, float(reward), info)
        if terminated or truncated:
            env.reset()

    try:
        while True:
            now = pygame.time.get_ticks()
            for event in pygame.event.get():
                if event.type == pygame.QUIT or (event.type == pygame.KEYDOWN and event.key in quit_keys):
                    return steps
                if event.type == pygame.KEYDOWN and event.key == reset_key:
                    env.reset()
                elif event.type == pygame.KEYDOWN and event.key in actions:
                    step(actions[event.key])  # a press acts at once, then repeats while held
                    next_repeat = now + repeat_ms
            pressed = pygame.key.get_pressed()
            held = next((a for k, a in actions.items() if pressed[k]), None)
            if held is not None and now >= next_repeat:
                step(held)
                next_repeat = now + repeat_ms
            frame = env.render()
            surf = pygame.surfarray.make_surface(np.ascontiguousarray(frame.transpose(1, 0, 2)))
            screen.blit(pygame.transform.scale(surf, size), (0, 0))
            pygame.display.flip()
            clock.tick(60)
    finally:
        pygame.display.quit()
