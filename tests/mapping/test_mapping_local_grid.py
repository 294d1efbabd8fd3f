"""Local grid: eq. (1) in log-odds, the sensor inputs and the grid following the robot."""

from __future__ import annotations

import numpy as np

from cogmap_env.mapping.local_grid import LocalGrid, bayes_update, probability
from cogmap_env.mapping.sensor_models import cone_model, sensor_inputs
from cogmap_env.robot import SONAR_MAX_RANGE, SONAR_POSES
from tests.mapping.test_mapping_sonar_sim import ideal_sonar


def test_bayes_update_is_eq1_in_log_odds():
    rng = np.random.default_rng(1)
    l_prev = rng.normal(size=100)
    p = rng.uniform(0.01, 0.99, size=100)
    l0 = np.log(0.3 / 0.7)
    expected = l_prev + np.log(p / (1 - p)) - l0
    assert np.array_equal(bayes_update(l_prev, p, l0), expected)
    # with the prior 0.5 a sequence of readings gives the product form of eq. (1)
    seq = rng.uniform(0.05, 0.95, size=6)
    lo = 0.0
    for q in seq:
        lo = bayes_update(lo, q)
    odds = np.prod(seq / (1 - seq))
    assert np.isclose(probability(lo), odds / (1 + odds))


def test_sensor_inputs_use_nearest_sonar_geometry():
    cell = np.array([[0.069, 0.136 + 0.5]])  # 0.5 m straight out of sonar 0 (heading 90 deg)
    ranges = np.arange(16, dtype=float)
    s1, s2, theta, d = sensor_inputs(ranges, cell)[0]
    assert s1 == 0.0 and s2 == 15.0  # sonar 15 is the other left-pointing sonar
    assert abs(theta) < 1e-12 and np.isclose(d, 0.5)


def test_cone_model_free_occupied_unknown_and_max_range():
    s = np.full(5, 1.0)
    theta = np.array([0.0, 0.0, 0.0, 0.5, 0.0])
    d = np.array([0.5, 1.0, 1.5, 1.0, 1.0])
    p = cone_model(s, s, theta, d)
    assert p[0] < 0.5 and p[1] > 0.5 and p[2] == 0.5 and p[3] == 0.5
    far = cone_model(np.full(2, SONAR_MAX_RANGE), s[:2], np.zeros(2), np.array([1.0, 5.0]))
    assert far[0] < 0.5 and far[1] == 0.5


def test_wall_ahead_becomes_occupied_at_its_distance():
    wall = np.array([[0.6, -5.0, 1.0, 5.0]])
    grid = LocalGrid()
    pose = np.array([0.0, 0.0, 0.0])
    for _ in range(5):
        grid.update(ideal_sonar(pose, wall), pose)
    occ = grid.cells_above(0.95)
    assert len(occ) >= 2
    err = np.abs(occ[:, 0] - 0.6)
    assert np.all(err <= 0.15 + 1e-9) and np.median(err) <= 0.05 + 1e-9
    free = grid.cells_below(0.1)
    assert np.all(free[:, 0] < 0.6)


def test_grid_follows_translation_without_drift():
    """Sub-cell steps must not drag the content: after driving 0.35 m in 0.035 m steps past
    a wall on the left, the wall stays where it is in the odometry frame."""
    wall = np.array([[-5.0, 0.55, 5.0, 1.0]])
    grid = LocalGrid()
    for x in np.arange(0.0, 0.351, 0.035):
        pose = np.array([x, 0.0, 0.0])
        grid.update(ideal_sonar(pose, wall), pose)
    occ = grid.cells_above(0.95)
    assert len(occ) >= 4
    assert np.all(np.abs(occ[:, 1] - 0.55) <= 0.1 + 1e-9)
    assert abs(grid.anchor[0] - 0.3) < 1e-9  # moved by whole cells only


def test_grid_rotates_with_the_robot():
    grid = LocalGrid()
    grid.logodds[10, 7] = 3.0  # one occupied cell ahead-left of the robot
    grid.anchor = np.zeros(3)
    before = grid.cell_xy[10 * 14 + 7].copy()
    grid._follow(np.array([0.0, 0.0, np.pi / 2]))
    iy, ix = np.argwhere(grid.logodds == 3.0)[0]
    c = grid.cell_xy[iy * 14 + ix]
    after_world = np.array([-c[1], c[0]])  # anchor rotated by +90 deg
    assert np.linalg.norm(after_world - before) < 1e-9
    assert SONAR_POSES.shape == (16, 3)
