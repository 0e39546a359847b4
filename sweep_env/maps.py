"""Custom maps: an ASCII string or a 2-D array turned into a pixel grid of obstacles."""

from __future__ import annotations

import numpy as np


def parse_layout(layout: object, cell_size: int) -> np.ndarray:
    """Turn a custom map into a square bool pixel grid (True = obstacle).

    ``layout`` is an ASCII string ('#' obstacle, '.' free, one line per row)
    or a 2-D bool (or 0/1 integer) array; each entry becomes a
    ``cell_size`` x ``cell_size`` block of pixels.
    """
    if isinstance(layout, str):
        rows = [line.rstrip() for line in layout.strip("\n").splitlines()]
        if not rows or not rows[0]:
            raise ValueError("layout string is empty")
        width = len(rows[0])
        for r, line in enumerate(rows):
            if len(line) != width:
                raise ValueError(f"layout row {r} has {len(line)} columns, row 0 has {width}")
            for c, ch in enumerate(line):
                if ch not in "#.":
                    raise ValueError(
                        f"layout row {r}, column {c}: unexpected character {ch!r} (use '#' obstacle, '.' free)"
                    )
        cells = np.array([[ch == "#" for ch in line] for line in rows], dtype=bool)
    elif isinstance(layout, np.ndarray):
        if layout.ndim != 2 or layout.size == 0:
            raise ValueError(f"layout array must be 2-D and non-empty, got shape {layout.shape}")
        if layout.dtype == bool:
            cells = layout.copy()
        elif np.issubdtype(layout.dtype, np.integer):
            bad = np.argwhere((layout != 0) & (layout != 1))
            if len(bad):
                r, c = bad[0]
                raise ValueError(f"layout array row {r}, column {c}: value {layout[r, c]} is not 0 or 1")
            cells = layout.astype(bool)
        else:
            raise ValueError(f"layout array must have dtype bool (or 0/1 integers), got {layout.dtype}")
    else:
        raise ValueError(f"layout must be an ASCII string or a 2-D numpy bool array, got {type(layout).__name__}")
    h, w = cells.shape
    if h != w:
        raise ValueError(f"layout must be square (the paper's field is), got {h} rows x {w} columns")
    px = w * cell_size
    if not 50 <= px <= 4000:
        raise ValueError(f"layout is {w} cells x layout_cell_size={cell_size} = {px} px; the field must be 50..4000 px")
    return np.kron(cells, np.ones((cell_size, cell_size), dtype=bool))
