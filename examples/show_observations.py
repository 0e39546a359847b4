"""Pictures of what the robot sees in each observation mode (docs/observations.md).

    python examples/show_observations.py --out docs/figures

Runs RandomBounce for a while on layout seed 0 with ``obs_mode="egocentric"``, then saves the field
with the nine egocentric maps beside it (``obs_egocentric.png``), the discrete state of the same moment
(``obs_discrete.png``) and its seven features (``obs_features.png``), and prints both.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import gymnasium as gym
import numpy as np

import sweep_env
from baselines import RandomBounce
from sweep_env.observations import EGO_CHANNELS, EGO_SCALES, FEATURES


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--steps", type=int, default=600)
    p.add_argument("--out", default="docs/figures")
    args = p.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    env = gym.make("SweepField-v0", layout_seed=0, obs_mode="egocentric", render_mode="rgb_array")
    policy = RandomBounce(seed=0)
    obs, info = env.reset(seed=0)
    code = env.unwrapped._observe(0, 190, False)[0]  # the discrete state behind it
    policy.begin_episode(code)
    for _ in range(args.steps):
        obs, _, _, _, info = env.step(policy.act(env.unwrapped.field.observe(0)[0]))
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from sweep_env.files import replacing

    frame = env.render()
    fig, axes = plt.subplots(3, 4, figsize=(11, 8.4), gridspec_kw={"width_ratios": [2.2, 1, 1, 1]})
    gs = axes[0, 0].get_gridspec()
    for ax in axes[:, 0]:
        ax.remove()
    big = fig.add_subplot(gs[:, 0])
    big.imshow(frame)
    big.set_title(f"the field after {args.steps} steps (heading {info['heading']})")
    big.axis("off")
    for i, s in enumerate(EGO_SCALES):
        for j, name in enumerate(EGO_CHANNELS):
            ax = axes[i, j + 1]
            ax.imshow(obs["maps"][3 * i + j], cmap="gray", vmin=0, vmax=255)
            ax.set_title(f"{name}, {s} px/cell", fontsize=9)
            ax.set_xticks([])
            ax.set_yticks([])
    fig.suptitle("obs_mode='egocentric': 36 x 36 crops, the robot at the centre facing up")
    fig.tight_layout()
    with replacing(out / "obs_egocentric.png") as tmp:
        fig.savefig(tmp, dpi=90, format="png")
    code = env.unwrapped.field.observe(0)[0]
    print("discrete:", code, sweep_env.describe_obs(code))
    print("features:", dict(zip(FEATURES, np.round(obs["features"], 3).tolist(), strict=True)))
    # obs_mode="discrete": the 54-state code of that moment, beside the field.
    fig, ax = plt.subplots(figsize=(5.5, 6))
    ax.imshow(frame)
    ax.axis("off")
    ax.set_title(f"obs_mode='discrete': state {code}\n{sweep_env.describe_obs(code)}", fontsize=9)
    fig.tight_layout()
    with replacing(out / "obs_discrete.png") as tmp:
        fig.savefig(tmp, dpi=80, format="png")
    # obs_mode="features": the seven numbers.
    fig, ax = plt.subplots(figsize=(6, 3))
    ax.barh(list(FEATURES)[::-1], obs["features"][::-1])
    ax.set_xlim(-1.05, 1.05)
    ax.axvline(0, color="k", lw=0.8)
    ax.set_title("obs_mode='features': Box(7,) at the same moment", fontsize=10)
    fig.tight_layout()
    with replacing(out / "obs_features.png") as tmp:
        fig.savefig(tmp, dpi=80, format="png")
    print(f"wrote {out / 'obs_egocentric.png'}, {out / 'obs_discrete.png'}, {out / 'obs_features.png'}")


if __name__ == "__main__":
    main()
