"""The neural sensor model: training, persistence and its edge over the cone model."""

from __future__ import annotations

import numpy as np

from cogmap_env.mapping.local_grid import LocalGrid
from cogmap_env.mapping.sensor_models import nearest_cone_cell_model as cone_model
from cogmap_env.mapping.sensor_models import sensor_inputs
from cogmap_env.mapping.sensor_network import SensorNetwork, cross_entropy, train
from tests.mapping.test_mapping_sonar_sim import ideal_sonar

# a 5 x 4 m room (walls 0.2 m thick) with two boxes: the known wall geometry
BOXES = np.array(
    [[-0.2, -0.2, 5.2, 0.0], [-0.2, 4.0, 5.2, 4.2], [-0.2, 0.0, 0.0, 4.0], [5.0, 0.0, 5.2, 4.0],
     [1.5, 1.5, 2.3, 2.2], [3.4, 2.6, 4.0, 3.4]]
)  # fmt: skip


def _cells(n_poses: int, seed: int):
    """Inputs (N, 4) and true labels of the local-grid cells around random poses."""
    rng = np.random.default_rng(seed)
    cell_xy = LocalGrid().cell_xy
    xs, ys = [], []
    while len(xs) < n_poses:
        pose = np.array([rng.uniform(0.4, 4.6), rng.uniform(0.4, 3.6), rng.uniform(-np.pi, np.pi)])
        b = BOXES[4:]
        if np.any((b[:, 0] - 0.4 < pose[0]) & (pose[0] < b[:, 2] + 0.4) &
                  (b[:, 1] - 0.4 < pose[1]) & (pose[1] < b[:, 3] + 0.4)):  # fmt: skip
            continue
        c, s = np.cos(pose[2]), np.sin(pose[2])
        w = pose[:2] + cell_xy @ np.array([[c, s], [-s, c]])
        occ = np.zeros(len(w), dtype=bool)
        for x0, y0, x1, y1 in BOXES:  # the 0.1 m cell overlaps an obstacle
            occ |= (
                (w[:, 0] > x0 - 0.05)
                & (w[:, 0] < x1 + 0.05)
                & (w[:, 1] > y0 - 0.05)
                & (w[:, 1] < y1 + 0.05)
            )
        xs.append(sensor_inputs(ideal_sonar(pose, BOXES), cell_xy))
        ys.append(occ.astype(float))
    return np.vstack(xs), np.concatenate(ys)


def test_network_learns_a_synthetic_rule():
    rng = np.random.default_rng(0)
    x = rng.uniform(0, 1, (4000, 4))
    y = (x[:, 3] > x[:, 0]).astype(float)  # "the cell lies beyond the echo"
    net = train(x, y, hidden=6, epochs=40, seed=3)
    acc = np.mean((net.predict(x) > 0.5) == (y > 0.5))
    assert acc > 0.9
    assert np.abs(net.w1).max() <= 1.75 and np.abs(net.w2).max() <= 1.75


def test_training_is_reproducible_and_roundtrips(tmp_path):
    rng = np.random.default_rng(1)
    x = rng.uniform(0, 1, (500, 4))
    y = (x[:, 1] > 0.5).astype(float)
    a = train(x, y, hidden=4, epochs=3, seed=7)
    b = train(x, y, hidden=4, epochs=3, seed=7)
    assert np.array_equal(a.w1, b.w1) and a.b2 == b.b2
    a.save(tmp_path / "net.npz")
    c = SensorNetwork.load(tmp_path / "net.npz")
    assert np.array_equal(a.predict(x), c.predict(x))
    p = c(x[:, 0], x[:, 1], x[:, 2], x[:, 3])  # usable as a sensor model
    assert p.shape == (500,) and np.all((p > 0) & (p < 1))


def test_network_beats_cone_model_on_held_out_cells():
    x_train, y_train = _cells(150, seed=0)
    x_test, y_test = _cells(60, seed=1)
    net = train(x_train, y_train, hidden=10, epochs=15, seed=0)
    ce_net = cross_entropy(net.predict(x_test), y_test)
    ce_cone = cross_entropy(cone_model(*x_test.T), y_test)
    assert ce_net < ce_cone
