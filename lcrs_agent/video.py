"""Record one episode of any policy to mp4, streaming frames (constant memory, unlike holding them all)."""

from __future__ import annotations

from os import PathLike
from typing import Any

import gymnasium as gym
import numpy as np

from sweep_env.files import replacing
from sweep_env.runner import EpisodeResult, Policy, run_episode


class _FrameTap(gym.Wrapper):
    """Sends every ``every``-th rendered frame, and the last one, to a writer."""

    def __init__(self, env: gym.Env, writer: Any, every: int) -> None:
        super().__init__(env)
        self._writer, self._every, self._t = writer, every, 0
        self.last_frame: np.ndarray | None = None

    def _emit(self, force: bool) -> None:
        if force or self._t % self._every == 0:
            frame = self.env.render()
            self._writer.send(np.ascontiguousarray(frame))
            self.last_frame = frame

    def reset(self, **kwargs: Any):
        out = self.env.reset(**kwargs)
        self._t = 0
        self._emit(True)
        return out

    def step(self, action: Any):
        out = self.env.step(action)
        self._t += 1
        self._emit(out[2] or out[3])
        return out


def record_episode(
    env: gym.Env, policy: Policy, path: str | PathLike[str], *, seed: int | None = None, every: int = 1, fps: int = 30
) -> tuple[EpisodeResult, np.ndarray]:
    """Run one episode of ``policy`` and write it to ``path`` (mp4); return the result and last frame.

    ``env`` must have ``render_mode="rgb_array"``. Needs imageio-ffmpeg
    (``pip install sweepfield[video]``). The file appears only when complete.
    """
    if env.render_mode != "rgb_array":
        raise ValueError(f"record_episode needs render_mode='rgb_array', got {env.render_mode!r}")
    if not (isinstance(every, int) and every >= 1):
        raise ValueError(f"every must be an integer >= 1, got {every!r}")
    import imageio_ffmpeg

    env.reset(seed=seed)
    h, w = env.render().shape[:2]
    with replacing(path) as tmp:
        writer = imageio_ffmpeg.write_frames(tmp, (w, h), fps=fps, macro_block_size=2, ffmpeg_log_level="error")
        writer.send(None)  # start the generator
        tap = _FrameTap(env, writer, every)
        try:
            result = run_episode(tap, policy, seed=seed)
        finally:
            writer.close()
    return result, tap.last_frame


class _Frames:
    """A frame sink that keeps every frame it is sent (for GIFs, which are short)."""

    def __init__(self) -> None:
        self.frames: list[np.ndarray] = []

    def send(self, frame: np.ndarray) -> None:
        self.frames.append(frame.copy())


def record_gif(
    env: gym.Env,
    policy: Policy,
    path: str | PathLike[str],
    *,
    seed: int | None = None,
    every: int = 10,
    shrink: int = 1,
    fps: int = 20,
) -> EpisodeResult:
    """Run one episode of ``policy`` and write every ``every``-th frame (and the last) to ``path`` as an animated
    GIF, each frame shrunk ``shrink`` times; return the result. Needs Pillow (the ``plot`` extra's matplotlib
    brings it). The file appears only when complete."""
    if env.render_mode != "rgb_array":
        raise ValueError(f"record_gif needs render_mode='rgb_array', got {env.render_mode!r}")
    for name, v in (("every", every), ("shrink", shrink), ("fps", fps)):
        if not (isinstance(v, int) and v >= 1):
            raise ValueError(f"{name} must be an integer >= 1, got {v!r}")
    from PIL import Image

    sink = _Frames()
    result = run_episode(_FrameTap(env, sink, every), policy, seed=seed)
    images = [Image.fromarray(f[::shrink, ::shrink]).quantize(colors=32) for f in sink.frames]
    with replacing(path) as tmp:
        images[0].save(
            tmp,
            format="GIF",
            save_all=True,
            append_images=images[1:],
            duration=round(1000 / fps),
            loop=0,
            optimize=True,
        )
    return result
