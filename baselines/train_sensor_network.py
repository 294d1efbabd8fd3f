"""Train the paper's neural sonar model (Silva et al. 2005, section 2.1; docs/DESIGN.md section
5, item 1) on data the env generates (one file).

A random-walking robot records, every few steps, the (s1, s2, theta, d) inputs and the true
occupancy of its 14 x 14 local-grid cells in many worlds (`cogmap_env.harness.sensor_data`).
The worlds are split: the held-out worlds are never seen in training. The network is trained
with the paper's settings (logistic units, initial weights +/-0.001, learning rate 0.01,
momentum 0.01, weight decay 0.001, weights capped at 1.75, cross-entropy) and compared with
the classic cone model on the held-out cells (cross-entropy in nats, ROC-AUC).

    python baselines/train_sensor_network.py --seed 0 --out cogmap_env/data/sensor_network.npz

Writes the weights to ``--out`` (.npz, no pickles; load with `SensorNetwork.load`).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from cogmap_env.harness.sensor_data import generate_samples
from cogmap_env.mapping.sensor_models import cone_model
from cogmap_env.mapping.sensor_network import INPUT_HIGH, INPUT_LOW, cross_entropy, roc_auc, train

FAMILIES = ["generated:rooms", "generated:obstacles", "generated:maze"]
#: Training worlds (a family repeated is a new world each time) and held-out worlds.
TRAIN_WORLDS = FAMILIES * 6 + ["paper_single", "paper_two_robots"]
HELD_OUT_WORLDS = FAMILIES * 2 + ["ros_turtlebot3_world"]


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--seed", type=int, default=0, help="seeds the worlds, walks, noise, SGD")
    p.add_argument("--worlds", nargs="+", default=TRAIN_WORLDS, help="training worlds")
    p.add_argument("--held-out", nargs="+", default=HELD_OUT_WORLDS, help="held-out worlds")
    p.add_argument("--steps", type=int, default=1500, help="env steps per world")
    p.add_argument("--every", type=int, default=5, help="record the grid every N steps")
    p.add_argument("--sonar", default="pioneer", help="sonar preset of the env")
    p.add_argument("--hidden", type=int, default=8, help="logistic hidden units")
    p.add_argument("--epochs", type=int, default=20)
    p.add_argument("--out", type=Path, default=Path("runs/sensor_network.npz"))
    return p.parse_args(argv)


def evaluate(net, x: np.ndarray, y: np.ndarray) -> dict[str, float]:
    """Held-out cross-entropy (nats) and ROC-AUC of the network and of the cone model."""
    p_net = net.predict(x)
    p_cone = cone_model(*x.T.astype(np.float64))
    return {
        "ce_network": cross_entropy(p_net, y),
        "ce_cone": cross_entropy(p_cone, y),
        "auc_network": roc_auc(p_net, y),
        "auc_cone": roc_auc(p_cone, y),
    }


def main(argv: list[str] | None = None) -> dict[str, float]:
    args = parse_args(argv)
    # distinct seeds for the two sets: held-out worlds never coincide with training worlds
    train_seed, test_seed = np.random.SeedSequence(args.seed).generate_state(2)
    t0 = time.perf_counter()
    x_train, y_train = generate_samples(
        args.worlds, args.steps, int(train_seed), args.sonar, args.every
    )
    x_test, y_test = generate_samples(
        args.held_out, args.steps, int(test_seed), args.sonar, args.every
    )
    t1 = time.perf_counter()
    print(
        f"data: {len(y_train)} training cells from {len(args.worlds)} worlds, "
        f"{len(y_test)} held-out cells from {len(args.held_out)} other worlds "
        f"({t1 - t0:.1f} s)"
    )
    net = train(
        x_train, y_train, hidden=args.hidden, epochs=args.epochs, seed=args.seed,
        low=INPUT_LOW, high=INPUT_HIGH,
    )  # fmt: skip
    t2 = time.perf_counter()
    print(f"trained {args.hidden} hidden units, {args.epochs} epochs ({t2 - t1:.1f} s)")
    scores = evaluate(net, x_test, y_test)
    print(
        f"held-out cross-entropy: network {scores['ce_network']:.4f}  "
        f"cone {scores['ce_cone']:.4f} nats"
    )
    print(
        f"held-out ROC-AUC:       network {scores['auc_network']:.4f}  "
        f"cone {scores['auc_cone']:.4f}"
    )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    net.save(args.out)
    print(f"saved {args.out}")
    return scores


if __name__ == "__main__":
    main()
