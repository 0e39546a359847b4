"""Reference computations shared by several test modules (by brute force, independent of the package)."""

from __future__ import annotations


def disk(cx: int, cy: int, r: int = 10) -> set[tuple[int, int]]:
    """Cells (col, row) whose centres lie within r of cell (cx, cy): the footprint, by brute force."""
    return {
        (x, y)
        for x in range(cx - r, cx + r + 1)
        for y in range(cy - r, cy + r + 1)
        if (x - cx) ** 2 + (y - cy) ** 2 <= r * r
    }
