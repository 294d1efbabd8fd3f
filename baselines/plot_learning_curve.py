"""Plot a PPO run's learning curve (episode reward and coverage) from its TensorBoard logs.

Usage: python baselines/plot_learning_curve.py runs/ppo --out runs/ppo/learning_curve.png
"""

from __future__ import annotations

import argparse
import glob
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
from matplotlib.ticker import FuncFormatter
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator


def scalars(run: Path, tag: str) -> tuple[list[int], list[float]]:
    """(steps, values) of a scalar tag over all event files of a run."""
    steps, values = [], []
    for f in sorted(glob.glob(str(run / "tb" / "*" / "events*"))):
        acc = EventAccumulator(f)
        acc.Reload()
        if tag in acc.Tags()["scalars"]:
            for e in acc.Scalars(tag):
                steps.append(e.step)
                values.append(e.value)
    return steps, values


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("run", type=Path)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    fig, axes = plt.subplots(1, 3, figsize=(14, 3.5))
    for ax, tag, label in (
        (axes[0], "rollout/ep_rew_mean", "episode reward (per robot)"),
        (axes[1], "episode/coverage", "merged-map coverage at episode end"),
        (axes[2], "episode/collisions", "collisions per episode (team)"),
    ):
        steps, values = scalars(args.run, tag)
        ax.plot(steps, values)
        ax.xaxis.set_major_formatter(FuncFormatter(lambda x, _: f"{x / 1e6:g}"))
        ax.set_xlabel("decisions (millions; x action repeat = robot steps)")
        ax.set_title(label)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    out = args.out or args.run / "learning_curve.png"
    fig.savefig(out, dpi=110)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
