"""The shipped neural sonar model vs the cone model: held-out quality and inference cost.

Quality: cross-entropy (nats) and ROC-AUC on balanced local-grid cells freshly generated
(`cogmap_env.harness.sensor_data`) in generated worlds not used in training. Cost: one
LocalGrid update (196 cells: inputs, model, Bayes step) and one metric-map update through
`network_sensor_model()` (best of several repeats, one core).
Run: .venv/bin/python benchmarks/sensor_network.py [--steps 1500] [--seed 987]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from cogmap_env.harness.sensor_data import generate_samples
from cogmap_env.mapping.local_grid import LocalGrid
from cogmap_env.mapping.sensor_models import cone_model
from cogmap_env.mapping.sensor_network import (
    cross_entropy,
    load_default,
    roc_auc,
)
from cogmap_env.metric.network_model import network_sensor_model
from cogmap_env.metric.occupancy import ConeModel, OccupancyGrid, update_grid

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
    net = load_default()
    x, y = generate_samples(WORLDS, args.steps, args.seed)
    p_net, p_cone = net.predict(x), cone_model(*x.T.astype(np.float64))
    print(f"held-out cells: {len(y)} (balanced) from {len(WORLDS)} unseen worlds")
    print(
        f"cross-entropy: network {cross_entropy(p_net, y):.4f}  cone {cross_entropy(p_cone, y):.4f}"
    )
    print(f"ROC-AUC:       network {roc_auc(p_net, y):.4f}  cone {roc_auc(p_cone, y):.4f}")

    rng = np.random.default_rng(0)
    ranges = rng.uniform(0.3, 3.0, 16)
    pose = np.array([0.0, 0.0, 0.3])
    for name, model in (("network", net), ("cone", cone_model)):
        grid = LocalGrid(model)
        us = best_time(lambda g=grid: g.update(ranges, pose)) * 1e6
        print(f"LocalGrid update ({name}): {us:.1f} us")
    us = best_time(lambda: net.predict(grid.inputs)) * 1e6
    print(f"  of which network predict (196 cells): {us:.1f} us")
    for name, model in (("network", network_sensor_model()), ("cone", ConeModel())):
        occ = OccupancyGrid.centred((0.0, 0.0), 6.0)
        us = best_time(lambda m=model, o=occ: update_grid(o, pose, ranges, m)) * 1e6
        print(f"metric-map update, one robot ({name}): {us:.1f} us")


if __name__ == "__main__":
    main()
