"""Metrics and the metric mapper: coverage, explored, accuracy, acceptance index."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cogmap_env.metric import scores as metrics
from cogmap_env.metric.mapper import MetricMapper
from cogmap_env.metric.occupancy import ConeModel, OccupancyGrid
from cogmap_env.robot import CONTROL_PERIOD
from cogmap_env.sim.odometry import Odometry, OdometryModel
from cogmap_env.sim.sonar import SONAR_PRESETS, SonarRing
from cogmap_env.worlds.world import FREE, SOLID, UNREACHABLE, GroundTruth, World

#: A 4 x 3 m box with two obstacles; two robots.
BOX = World.from_dict(
    {
        "bounds": [0, 0, 4, 3],
        "rectangles": [[1.8, 1.2, 2.2, 1.8], [0.0, 1.45, 0.6, 1.55]],
        "starts": [[0.6, 0.6, 0.0], [3.4, 2.4, math.pi]],
    }
)


def sweep(start: np.ndarray, waypoints: list[tuple[float, float]]) -> list[np.ndarray]:
    """A kinematic path: turn on the spot at each waypoint, then drive to the next."""
    poses, pose = [], np.array(start, dtype=float)
    for wx, wy in waypoints:
        for _ in range(36):  # a full turn at 10 deg per step
            pose = pose + [0.0, 0.0, math.radians(10)]
            poses.append(pose.copy())
        heading = math.atan2(wy - pose[1], wx - pose[0])
        pose[2] = heading
        n = max(1, int(math.hypot(wx - pose[0], wy - pose[1]) / 0.05))
        for x, y in zip(
            np.linspace(pose[0], wx, n + 1)[1:], np.linspace(pose[1], wy, n + 1)[1:], strict=True
        ):
            pose = np.array([x, y, heading])
            poses.append(pose.copy())
    return poses


def run_sweep(
    odometry: OdometryModel | None = None,
    seed: int = 0,
    sonar: str = "pioneer",
    model: ConeModel | None = None,
) -> tuple[MetricMapper, list]:
    paths = [
        sweep(BOX.starts[0], [(0.6, 0.6), (1.2, 2.4), (2.0, 0.6)]),
        sweep(BOX.starts[1], [(3.4, 2.4), (2.8, 0.6), (2.0, 2.4)]),
    ]
    n = min(len(p) for p in paths)
    truth = BOX.raster(0.1)
    ring = SonarRing(BOX.segments, SONAR_PRESETS[sonar])
    rng = np.random.default_rng(seed)
    mapper = MetricMapper(2, truth, sensor_model=model)
    odo = Odometry(2, odometry or OdometryModel())
    mapper.reset(BOX.starts)
    odo.reset(BOX.starts, rng)
    series = []
    for t in range(n):
        true = np.array([paths[0][t], paths[1][t]])
        true[:, 2] = np.remainder(true[:, 2] + np.pi, 2 * np.pi) - np.pi
        odo.update(true, rng, CONTROL_PERIOD)
        gains = mapper.update(odo.estimate, ring.read(true, rng), true, ring.sight)
        series.append((mapper.coverage, mapper.explored, gains.copy()))
    return mapper, series


@pytest.fixture(scope="module")
def exact_run() -> tuple[MetricMapper, list]:
    return run_sweep()


def test_coverage_is_zero_at_reset() -> None:
    mapper = MetricMapper(2, BOX.raster(0.1))
    mapper.reset(BOX.starts)
    assert mapper.coverage == 0.0 and mapper.explored == 0.0 and mapper.coverage_area == 0.0
    assert metrics.coverage(mapper.merged_map().labels(), BOX.raster(0.1)) == 0.0


def test_coverage_follows_the_map(exact_run) -> None:
    """Coverage is the net correct free knowledge of the map as it is: it grows with
    exploration, and dips only where an echo takes a free label back."""
    mapper, series = exact_run
    cov = np.array([s[0] for s in series])
    assert cov[-1] > 0.5
    assert np.diff(cov).min() > -0.01
    assert np.count_nonzero(np.diff(cov) > 0) > 5 * np.count_nonzero(np.diff(cov) < 0)
    truth = BOX.raster(0.1)
    labels = mapper.merged_map().labels()
    assert mapper.coverage == pytest.approx(
        metrics.net_coverage(labels, truth, mapper.explored_bits, mapper.mixed)
    )


def test_sweep_coverage_grows_and_matches_metrics(exact_run) -> None:
    mapper, series = exact_run
    cov = np.array([s[0] for s in series])
    explored = np.array([s[1] for s in series])
    assert cov[-1] > 0.5
    assert np.all(explored >= cov - 1e-12) and np.all(np.diff(explored) >= 0.0)
    truth = BOX.raster(0.1)
    labels = mapper.merged_map().labels()
    # only seen cells count, and wrong free labels are subtracted: at most the free share
    assert mapper.coverage <= metrics.coverage(labels, truth) + 1e-12
    gains = np.sum([s[2] for s in series], axis=0)
    assert gains.sum() == pytest.approx(mapper.coverage_area)
    assert np.all(gains > 0)  # both robots contributed
    assert mapper.accuracy() > 0.7  # far echo arcs stand on open floor (no echo clears)
    assert metrics.steps_to(cov, 0.25) < metrics.steps_to(cov, 0.5) <= len(cov)


def test_robot_maps_placed_by_true_starts_match_the_merged_map(exact_run) -> None:
    mapper, series = exact_run
    truth = BOX.raster(0.1)
    fused = None
    for grid, start in zip(mapper.robot_maps(), BOX.starts, strict=True):
        assert grid.frame.startswith("odom")
        fused = grid.resampled(start, into=fused or _world_grid(truth), clamp=5.0)
    agreement = metrics.acceptance_index(fused.labels(), mapper.merged_map().labels())
    # not equal: in the merged map each robot's rays are also occluded by the other's walls,
    # and a teammate's echoes mark no arc there (each robot's own grid knows no teammate)
    assert agreement > 0.8


def _world_grid(truth: GroundTruth) -> OccupancyGrid:
    return OccupancyGrid.like(truth)


def test_accuracy_drops_with_large_drift(exact_run) -> None:
    exact, _ = exact_run
    drift = OdometryModel(0.02, 0.005, 0.02, 0.005, 0.15, 0.25)
    drifted, series = run_sweep(drift, seed=3)
    assert drifted.accuracy() < exact.accuracy() - 0.05
    assert drifted.acceptance_index() < exact.acceptance_index()
    # explored uses true poses: drift does not change it much
    assert drifted.explored == pytest.approx(exact.explored, abs=0.05)


def test_acceptance_index_and_accuracy_of_truth() -> None:
    truth = BOX.raster(0.1)
    own = metrics.truth_map_labels(truth)
    assert metrics.acceptance_index(own, truth) == 1.0
    assert metrics.acceptance_index(truth.labels, truth.labels) == 1.0
    assert metrics.accuracy(own, truth) == 1.0
    assert metrics.coverage(own, truth) == 1.0
    flipped = own.copy()
    flipped[own == 0] = 1
    assert metrics.acceptance_index(flipped, truth) < 0.5
    assert metrics.acceptance_index(np.full_like(own, -1), truth) == 0.0


def test_accuracy_tolerates_one_cell_of_occupied_offset() -> None:
    labels = np.full((7, 7), FREE, dtype=np.uint8)
    labels[3, 3] = SOLID
    labels[0, 0] = UNREACHABLE
    m = np.full((7, 7), -1, dtype=np.int8)
    m[3, 4] = 1  # one cell off: correct
    m[3, 5] = 1  # two cells off (and two from the raster's edge): wrong
    m[0, 3] = 1  # on the edge, next to the enclosing wall: correct
    m[1, 1] = 0  # free on free: correct
    m[3, 3] = 0  # free on solid: wrong
    assert metrics.accuracy(m, labels) == pytest.approx(3 / 5)
    assert metrics.coverage(m, labels) == pytest.approx(1 / 47)
    # of the 4 floor cells labelled ([3, 4], [3, 5], [0, 3], [1, 1]) one is occupied two
    # cells from the wall: the occupied label that accuracy counts wrong
    assert metrics.false_occupied_share(m, labels) == pytest.approx(1 / 4)
    assert metrics.false_occupied_share(m, labels, tolerance=2) == 0.0
    assert metrics.false_occupied_share(np.full_like(m, -1), labels) == 0.0


def test_steps_to_overlap_and_summary() -> None:
    assert metrics.steps_to([0.1, 0.4, 0.6, 0.95], 0.5) == 3
    assert metrics.steps_to([0.1, 0.2], 0.5) is None
    bits = np.array([[0, 1, 2, 3]], dtype=np.uint32)
    assert metrics.overlap_ratio(bits) == pytest.approx(1 / 3)
    truth = BOX.raster(0.1)
    summary = metrics.episode_summary([0.2, 0.6], metrics.truth_map_labels(truth), truth, 0.7)
    assert summary["coverage"] == 1.0 and summary["steps_to_50"] == 2
    assert summary["steps_to_90"] is None and summary["explored"] == 0.7
