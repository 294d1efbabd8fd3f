"""The shipped neural sonar models vs the cone model: held-out quality and inference cost.

Quality, on cells freshly generated (`cogmap_env.harness.sensor_data`, paper agent and
random walk) in generated worlds not used in training: cross-entropy (nats) and ROC-AUC on
the cells in their sonar's line of sight (true occupancy), mean |log-odds| of one reading
on the cells hidden behind something solid (0 is right: the reading says nothing of them).
Models: the local-grid network (`load_grid_network`, gain 1 here: one reading), the first
network (`load_default`, trained on the true occupancy behind the echo too) and the cone
model. Cost: one LocalGrid update (196 cells: inputs, model, Bayes step) per model, the
models taking turns on the same scans (best of several repeats, one core).

Run: .venv/bin/python benchmarks/sensor_network.py [--steps 1500] [--seed 987]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from cogmap_env.harness.sensor_data import HIDDEN, generate_samples
from cogmap_env.mapping.local_grid import LocalGrid
from cogmap_env.mapping.sensor_models import cone_model
from cogmap_env.mapping.sensor_network import (
    cross_entropy,
    load_default,
    load_grid_network,
    roc_auc,
)

WORLDS = ["generated:rooms", "generated:obstacles", "generated:maze"]


def best_time(fn, repeats: int = 5, number: int = 200) -> float:
    """Best mean seconds per call of ``fn()``."""
    fn()
    best = np.inf
    for _ in range(repeats):
        t = time.perf_counter()
        for _ in range(number):
            fn()
        best = min(best, (time.perf_counter() - t) / number)
    return best


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--steps", type=int, default=1500, help="env steps per held-out world")
    p.add_argument("--seed", type=int, default=987)
    args = p.parse_args()
    grid_net = load_grid_network()
    one_reading = load_grid_network()
    one_reading.gain = 1.0
    models = {"grid network": one_reading, "first network": load_default(), "cone": cone_model}
    xs, ys = [], []
    for i, policy in enumerate(("paper", "random")):
        x, y = generate_samples(WORLDS, args.steps, args.seed + i, labels="visible", policy=policy)
        xs.append(x)
        ys.append(y)
    x, y = np.vstack(xs), np.concatenate(ys)
    known = y != HIDDEN
    print(f"held-out cells: {len(y)} from {2 * len(WORLDS)} unseen worlds ({known.sum()} seen)")
    for name, model in models.items():
        prob = np.asarray(model(*x.T.astype(np.float64)))
        q = np.clip(prob[~known], 1e-7, 1 - 1e-7)
        print(
            f"{name:<14} cross-entropy {cross_entropy(prob[known], y[known]):.4f}  "
            f"ROC-AUC {roc_auc(prob[known], y[known]):.4f}  "
            f"hidden |log-odds| {np.mean(np.abs(np.log(q / (1 - q)))):.3f}"
        )
    rng = np.random.default_rng(0)
    poses = [np.array([0.01 * k, 0.0, 0.3 + 0.02 * k]) for k in range(50)]
    scans = [(rng.uniform(0.3, 3.0, 16), pose) for pose in poses]
    grids = {"network": LocalGrid(grid_net), "first network": LocalGrid(models["first network"]),
             "cone": LocalGrid(cone_model)}  # fmt: skip
    best = dict.fromkeys(grids, np.inf)
    for _ in range(5):
        for name, grid in grids.items():

            def run(g=grid) -> None:
                for ranges, pose in scans:
                    g.update(ranges, pose)

            best[name] = min(best[name], best_time(run, repeats=1, number=20) / len(scans))
    for name, t in best.items():
        print(f"LocalGrid update ({name}): {t * 1e6:.1f} us")


if __name__ == "__main__":
    main()
