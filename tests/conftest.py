"""Shared fixtures. Headless pygame for every test."""

from __future__ import annotations

import os

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")

import pytest  # noqa: E402

OPEN_FIELD = "\n".join(["." * 20] * 20)  # 200 x 200 px, no obstacles


@pytest.fixture
def open_field() -> str:
    return OPEN_FIELD
