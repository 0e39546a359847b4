"""Drawing, kept apart from the dynamics: numpy frames and an optional pygame window."""

from __future__ import annotations

import contextlib
import math
from typing import TYPE_CHECKING, Any

import numpy as np

from sweep_env import geometry, sensors, steering
from sweep_env.dynamics import SWEPT, steered_readings

if TYPE_CHECKING:
    from sweep_env.config import SweepConfig
    from sweep_env.dynamics import Field
    from sweep_env.env import SweepFieldEnv
    from sweep_env.layout import Layout

BORDER = 4  # px of wall drawn around the field
COLORS = {
    "wall": (70, 70, 75),
    "unswept": (250, 250, 245),
    "swept": (150, 190, 230),
    "unreachable": (205, 200, 185),
    "robot": (210, 60, 50),
    "heading": (255, 255, 255),
}
RAY_COLORS = ((60, 170, 80), (240, 160, 30), (220, 30, 30))  # none, far, close


ROBOT_COLORS = ((210, 60, 50), (40, 120, 200), (60, 160, 70), (230, 150, 30), (150, 80, 180), (90, 90, 90))


def _base_image(lay: Layout) -> np.ndarray:
    """The static part of the frame for a layout (cached on the layout)."""
    cached = getattr(lay, "_render_base", None)
    if cached is not None:
        return cached
    p, b = lay.pad, BORDER
    sl = (slice(p - b, lay.shape[0] - p + b), slice(p - b, lay.shape[1] - p + b))
    blocked, working = lay.blocked[sl], lay.working[sl]
    img = np.empty(blocked.shape + (3,), dtype=np.uint8)
    img[:] = COLORS["unreachable"]
    img[working] = COLORS["unswept"]
    img[blocked] = COLORS["wall"]
    lay._render_base = img
    return img


def draw_field(
    field: Field, cfg: SweepConfig, robot_colors: tuple[tuple[int, int, int], ...] | None = None
) -> np.ndarray:
    """RGB frame (H, W, 3) uint8: obstacles, unswept/swept working field, unreachable area, robots, rays.

    Robot i is drawn in ``robot_colors[i]`` (default: the single robot's red),
    with its three sensor rays coloured by their noise-free reading.
    """
    lay = field.layout
    img = _base_image(lay).copy()
    p, b = lay.pad, BORDER
    off = p - b  # padded index -> image index
    sl = (slice(off, lay.shape[0] - off), slice(off, lay.shape[1] - off))
    img[field.state.reshape(lay.shape)[sl] == SWEPT] = COLORS["swept"]
    r = cfg.robot_radius
    colors = robot_colors or (COLORS["robot"],)
    for i in range(field.n):
        cell, h = field.cell[i], field.heading[i]
        row, col = divmod(cell, lay.stride)
        if cfg.continuous:  # the rays and the heading along the real heading
            _draw_steered(img, field, cfg, i, off)
            ys, xs = np.divmod(lay.footprint + cell, lay.stride)
            img[ys - off, xs - off] = colors[i % len(colors)]
            _draw_line(img, field.x[i], field.y[i], field.angle[i], r, lay.pad - off, COLORS["heading"])
            continue
        # Sensor rays, coloured by their noise-free reading, out to the first blocked cell.
        for k, d in zip(field.sensor_steps(i), sensors.directions(h), strict=True):
            dx, dy = geometry.HEADING_DIRS[d]
            scale = geometry.step_scale(d)
            dist = field.distance(k, d)
            reading = 2 if dist < cfg.close_range else 1 if dist < cfg.far_range else 0
            steps = k + round(r / scale) if cfg.sensor_model == "band" else k  # from the centre to the obstacle
            reach = min(steps, int((cfg.far_range + r) / scale) + 1)
            t = np.arange(reach)
            img[row + dy * t - off, col + dx * t - off] = RAY_COLORS[reading]
        ys, xs = np.divmod(lay.footprint + cell, lay.stride)
        img[ys - off, xs - off] = colors[i % len(colors)]
        dx, dy = geometry.HEADING_DIRS[h]
        t = np.arange(r + 1)
        img[row + dy * t - off, col + dx * t - off] = COLORS["heading"]

    hgt, wid = img.shape[:2]
    if hgt % 2 or wid % 2:  # video encoders want even sizes
        img = np.pad(img, ((0, hgt % 2), (0, wid % 2), (0, 0)), mode="edge")
    s = cfg.render_scale
    if s > 1:
        img = np.repeat(np.repeat(img, s, axis=0), s, axis=1)
    return img


def _draw_line(img: np.ndarray, x: float, y: float, angle: float, length: float, shift: int, color: Any) -> None:
    """Paint the cells the segment from (x, y) along ``angle`` degrees enters, out to ``length`` px (image index =
    field index + ``shift``)."""
    a = math.radians(angle)
    img[math.floor(y) + shift, math.floor(x) + shift] = color
    for col, row, _ in steering.cells_along(x, y, math.cos(a), -math.sin(a), length):
        if 0 <= row + shift < img.shape[0] and 0 <= col + shift < img.shape[1]:
            img[row + shift, col + shift] = color


def _draw_steered(img: np.ndarray, field: Field, cfg: SweepConfig, i: int, off: int) -> None:
    """Continuous steering: robot i's three rays along its real heading, coloured by their noise-free reading, out
    to the obstacle (the reading plus the radius: a band's centre travels its reading, a ray's starts at the
    edge)."""
    x, y, angle = field.x[i], field.y[i], field.angle[i]
    readings = steered_readings(cfg, field.layout, field.body, x, y, angle)
    for dist, turn in zip(readings, steering.SENSOR_TURNS, strict=True):
        reading = 2 if dist < cfg.close_range else 1 if dist < cfg.far_range else 0
        reach = dist + cfg.robot_radius
        _draw_line(img, x, y, angle + turn, reach, field.layout.pad - off, RAY_COLORS[reading])


def draw_frame(env: SweepFieldEnv) -> np.ndarray:
    """The frame of a single-robot env: :func:`draw_field` of its field."""
    return draw_field(env.field, env.config)


def overlay_lines(
    coverage: float, step: int, front_swept: float | None = None, alpha: int | None = None, ret: float | None = None
) -> list[str]:
    """The text of ``render_overlay``: coverage S_t, the episode's step, S'_t and alpha, the episode return."""
    lines = [f"coverage {100 * coverage:5.1f} %", f"step {step}"]
    if front_swept is not None:
        lines.append(f"S't {front_swept:.2f}  alpha {alpha}")
    if ret is not None:
        lines.append(f"return {ret:.2f}")
    return lines


def draw_overlay(frame: np.ndarray, lines: list[str], scale: int = 1) -> np.ndarray:
    """``frame`` with ``lines`` of text on a dark box in its top-left corner (pygame's default font, which needs
    no display). The frame is changed in place and returned."""
    font = _font(14 * scale)
    pg = _pygame()
    rows = [pg.surfarray.array3d(font.render(t, True, (255, 255, 255), (30, 30, 35))).transpose(1, 0, 2) for t in lines]
    pad = 3 * scale
    h = min(frame.shape[0], sum(r.shape[0] for r in rows) + 2 * pad)
    w = min(frame.shape[1], max(r.shape[1] for r in rows) + 2 * pad)
    frame[:h, :w] = (30, 30, 35)
    y = pad
    for r in rows:
        rh, rw = min(r.shape[0], h - y), min(r.shape[1], w - pad)
        if rh <= 0:
            break
        frame[y : y + rh, pad : pad + rw] = r[:rh, :rw]
        y += r.shape[0]
    return frame


def _pygame():
    import os

    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    import pygame

    return pygame


_FONTS: dict[int, object] = {}


def _font(size: int):
    if size not in _FONTS:
        pg = _pygame()
        pg.font.init()
        _FONTS[size] = pg.font.Font(None, size)
    return _FONTS[size]


def save_png(frame: np.ndarray, path: str) -> None:
    """Write an (H, W, 3) uint8 frame as PNG with pygame (a core dependency); no display needed."""
    import os

    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    import pygame

    from sweep_env.files import replacing

    surf = pygame.surfarray.make_surface(np.ascontiguousarray(frame.transpose(1, 0, 2)))
    with replacing(path) as tmp:
        pygame.image.save(surf, tmp, "png")


class Screen:
    """Where frames go: returned (``rgb_array``) or shown in a pygame window opened on first use (``human``)."""

    def __init__(self, render_mode: str | None, fps: int) -> None:
        self.render_mode, self.fps = render_mode, fps
        self._window: HumanWindow | None = None

    def present(self, frame: np.ndarray) -> np.ndarray | None:
        if self.render_mode == "rgb_array":
            return frame
        if self._window is None:
            self._window = HumanWindow(frame.shape[1], frame.shape[0], self.fps)
        self._window.show(frame)
        return None

    @property
    def open(self) -> bool:
        return self._window is not None

    def close(self) -> None:
        if self._window is not None:
            self._window.close()
            self._window = None


class HumanWindow:
    """A pygame window showing frames at ``fps``; imports pygame only when created."""

    def __init__(self, width: int, height: int, fps: int) -> None:
        import os

        os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
        import pygame

        self._pg = pygame
        pygame.display.init()
        pygame.display.set_caption("SweepField-v0")
        self._screen = pygame.display.set_mode((width, height))
        self._clock = pygame.time.Clock()
        self._fps = fps

    def show(self, frame: np.ndarray) -> None:
        pg = self._pg
        pg.event.pump()
        surf = pg.surfarray.make_surface(np.ascontiguousarray(frame.transpose(1, 0, 2)))
        self._screen.blit(surf, (0, 0))
        pg.display.flip()
        self._clock.tick(self._fps)

    def close(self) -> None:
        if self._pg is not None:
            self._pg.display.quit()
            self._pg = None

    def __del__(self) -> None:
        with contextlib.suppress(Exception):  # interpreter shutdown may have torn pygame down
            self.close()
