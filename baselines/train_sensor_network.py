"""Train the paper's neural sonar model (Silva et al. 2005, section 2.1; docs/DESIGN.md section
5, item 1) on data the env generates (one file).

A robot records, every few steps, the (s1, s2, theta, d) inputs of its 14 x 14 local-grid
cells and their targets in many generated worlds (`cogmap_env.harness.sensor_data`), driven
by the paper agent (along boundaries, as the local grid will be used) and by a random walk.
The worlds are split: the held-out worlds are never seen in training. The default targets
are what eq. (1) of the local grid needs ("visible": the true occupancy of a cell in its
sonar's line of sight, 0.5 for one hidden behind something solid); no-echo readings enter as
their own input value; the paper's SGD (logistic units, cross-entropy, online updates) runs
with momentum 0.9, no weight decay and a loose weight cap, since the paper's cap of 1.75 on
inputs scaled to [0, 1] cannot draw the echo's 0.1 m edge. ``--gain`` scales the log-odds
the network gives (fused by eq. (1) every 100 ms, successive readings are far from
independent). Each world's cells are balanced: every occupied cell, 1.4 times as many free
ones (a reading's log-odds shift by -0.34 toward free: fewer false edge points where a
neighbour's echo arcs across a doorway) and 1.7 times as many hidden ones.
Compared with the classic cone model on the held-out cells: cross-entropy
(nats) and ROC-AUC on the visible cells, mean |log-odds| on the hidden ones (0 is right).

    python baselines/train_sensor_network.py --seed 0 --out cogmap_env/data/grid_sensor_network.npz
    # the first network (solid targets, the paper's settings; cogmap_env/data/sensor_network.npz):
    python baselines/train_sensor_network.py --paper-settings --labels solid --policies random \\
        --hidden 8 --epochs 20 --no-echo none --gain 1 --out cogmap_env/data/sensor_network.npz

Writes the weights to ``--out`` (.npz, no pickles; load with `SensorNetwork.load`).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from cogmap_env.harness.sensor_data import HIDDEN, generate_samples
from cogmap_env.mapping.sensor_models import cone_model
from cogmap_env.mapping.sensor_network import (
    GRID_INPUT_HIGH,
    GRID_NO_ECHO,
    INPUT_HIGH,
    INPUT_LOW,
    cross_entropy,
    roc_auc,
    train,
)

FAMILIES = ["generated:rooms", "generated:obstacles", "generated:maze"]
#: Training worlds (a family repeated is a new world each time) and held-out worlds.
TRAIN_WORLDS = FAMILIES * 6
HELD_OUT_WORLDS = FAMILIES * 2 + ["ros_turtlebot3_world"]


def _optional(text: str) -> float | None:
    return None if text.lower() == "none" else float(text)


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--seed", type=int, default=0, help="seeds the worlds, walks, noise, SGD")
    p.add_argument("--worlds", nargs="+", default=TRAIN_WORLDS, help="training worlds")
    p.add_argument("--held-out", nargs="+", default=HELD_OUT_WORLDS, help="held-out worlds")
    p.add_argument("--steps", type=int, default=1500, help="env steps per world and driver")
    p.add_argument("--every", type=int, default=5, help="record the grid every N steps")
    p.add_argument("--sonar", default="pioneer", help="sonar preset of the env")
    p.add_argument("--labels", default="visible", choices=["visible", "solid"])
    p.add_argument("--policies", default="paper,random", help="drivers, each in every world")
    p.add_argument("--free-share", type=float, default=1.4, help="free cells per occupied")
    p.add_argument("--hidden-share", type=float, default=1.7, help="hidden cells per occupied")
    p.add_argument("--hidden", type=int, default=12, help="logistic hidden units")
    p.add_argument("--epochs", type=int, default=20)
    p.add_argument("--lr", type=float, default=0.02)
    p.add_argument("--momentum", type=float, default=0.9)
    p.add_argument("--decay", type=float, default=0.0)
    p.add_argument("--clip", type=float, default=100.0, help="weight cap")
    p.add_argument("--init", type=float, default=0.1, help="initial weights uniform in +/-")
    p.add_argument(
        "--paper-settings",
        action="store_true",
        help="the paper's SGD: lr 0.01, momentum 0.01, decay 0.001, cap 1.75, init 0.001",
    )
    p.add_argument(
        "--no-echo", type=_optional, default=GRID_NO_ECHO, help="input value (m) of no echo"
    )
    p.add_argument("--gain", type=float, default=0.7, help="log-odds scale of the output")
    p.add_argument("--out", type=Path, default=Path("runs/grid_sensor_network.npz"))
    args = p.parse_args(argv)
    if args.paper_settings:
        args.lr, args.momentum, args.decay, args.clip, args.init = 0.01, 0.01, 0.001, 1.75, 0.001
    return args


def evaluate(net, x: np.ndarray, y: np.ndarray) -> dict[str, float]:
    """Held-out scores of the network and of the cone model: cross-entropy (nats) and
    ROC-AUC on the cells with a 0/1 target, mean |log-odds| on the hidden ones (nan
    without any)."""
    p_net = net.predict(x)
    p_cone = cone_model(*x.T.astype(np.float64))
    known = y != HIDDEN
    out = {
        "ce_network": cross_entropy(p_net[known], y[known]),
        "ce_cone": cross_entropy(p_cone[known], y[known]),
        "auc_network": roc_auc(p_net[known], y[known]),
        "auc_cone": roc_auc(p_cone[known], y[known]),
    }
    for name, p in (("network", p_net), ("cone", p_cone)):
        q = np.clip(p[~known], 1e-7, 1 - 1e-7)
        out[f"hidden_{name}"] = float(np.mean(np.abs(np.log(q / (1 - q))))) if len(q) else np.nan
    return out


def samples(worlds: list[str], seed: int, args: argparse.Namespace) -> tuple[np.ndarray, ...]:
    """Balanced samples of ``worlds`` with every driver of ``args.policies``."""
    xs, ys = [], []
    policies = args.policies.split(",")
    for i, seed_i in enumerate(np.random.SeedSequence(seed).generate_state(len(policies))):
        x, y = generate_samples(
            worlds, args.steps, int(seed_i), args.sonar, args.every,
            labels=args.labels, policy=policies[i], hidden_share=args.hidden_share,
            free_share=args.free_share,
        )  # fmt: skip
        xs.append(x)
        ys.append(y)
    return np.vstack(xs), np.concatenate(ys)


def main(argv: list[str] | None = None) -> dict[str, float]:
    args = parse_args(argv)
    # distinct seeds for the two sets: held-out worlds never coincide with training worlds
    train_seed, test_seed = np.random.SeedSequence(args.seed).generate_state(2)
    t0 = time.perf_counter()
    x_train, y_train = samples(args.worlds, int(train_seed), args)
    x_test, y_test = samples(args.held_out, int(test_seed), args)
    t1 = time.perf_counter()
    print(
        f"data: {len(y_train)} training cells from {len(args.worlds)} worlds, "
        f"{len(y_test)} held-out cells from {len(args.held_out)} other worlds, "
        f"drivers {args.policies} ({t1 - t0:.1f} s)"
    )
    high = INPUT_HIGH if args.no_echo is None else GRID_INPUT_HIGH
    net = train(
        x_train, y_train, hidden=args.hidden, epochs=args.epochs, seed=args.seed,
        lr=args.lr, momentum=args.momentum, decay=args.decay, clip=args.clip, init=args.init,
        low=INPUT_LOW, high=high, no_echo=args.no_echo,
    )  # fmt: skip
    t2 = time.perf_counter()
    print(f"trained {args.hidden} hidden units, {args.epochs} epochs ({t2 - t1:.1f} s)")
    scores = evaluate(net, x_test, y_test)  # one reading's probabilities: gain 1
    net.gain = args.gain
    print(
        f"held-out cross-entropy: network {scores['ce_network']:.4f}  "
        f"cone {scores['ce_cone']:.4f} nats"
    )
    print(
        f"held-out ROC-AUC:       network {scores['auc_network']:.4f}  "
        f"cone {scores['auc_cone']:.4f}"
    )
    print(
        f"hidden cells |log-odds|: network {scores['hidden_network']:.4f}  "
        f"cone {scores['hidden_cone']:.4f} (0: no information, right)"
    )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    net.save(args.out)
    print(f"saved {args.out}")
    return scores


if __name__ == "__main__":
    main()
