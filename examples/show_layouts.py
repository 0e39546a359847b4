"""Pictures of the layout families: ``python examples/show_layouts.py --out docs/figures``.

Writes ``layouts_<family>.png`` for each family: four layouts (train seeds 0-3) as the env renders them at reset,
obstacles dark, the working field light, what the robot's body cannot reach grey, the robot at the centre.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import sweep_env
from sweep_env.config import LAYOUT_FAMILIES
from sweep_env.render import save_png


def family_picture(family: str, seeds: range = range(4)) -> np.ndarray:
    """The four frames side by side, a white gap between them."""
    frames = []
    for s in seeds:
        env = sweep_env.SweepFieldEnv(layout_family=family, render_mode="rgb_array")
        env.reset(seed=0, options={"layout_seed": s})
        frame = env.render()
        lay = env.layout
        p = lay.pad
        unreachable = ~lay.working[p:-p, p:-p] & ~lay.obstacles
        b = (frame.shape[0] - lay.field_size) // 2
        frame[b : b + lay.field_size, b : b + lay.field_size][unreachable] = (150, 150, 150)
        frames += [frame, np.full((frame.shape[0], 8, 3), 255, dtype=np.uint8)]
    return np.concatenate(frames[:-1], axis=1)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--out", default="docs/figures")
    args = p.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for family in LAYOUT_FAMILIES:
        save_png(family_picture(family), str(out / f"layouts_{family}.png"))
        print(f"wrote {out / f'layouts_{family}.png'}")


if __name__ == "__main__":
    main()
