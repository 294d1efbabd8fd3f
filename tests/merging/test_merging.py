"""Two-map merging: the paper's 180 degree case, random rigid transforms, rejections, noise."""

from __future__ import annotations

import networkx as nx
import numpy as np
import pytest

from cogmap_env.merging import MergeInput, as_merge_input, merge, points_from_labels
from cogmap_env.merging.geometry import (
    apply,
    compose,
    fit_rigid,
    invert,
    transform_error,
)
from cogmap_env.merging.icp import icp
from cogmap_env.merging.synthetic import (
    SyntheticWorld,
    make_map,
    overlapping_regions,
    random_pose,
    random_world,
    true_transform,
)
from cogmap_env.merging.verification import verify

DEG = np.pi / 180.0


def paper_world() -> SyntheticWorld:
    """An L-shaped room with five boxes, like the paper's two-robot experiment."""
    room = np.array([[0, 0], [12, 0], [12, 6], [8, 6], [8, 10], [0, 10]], dtype=float)
    boxes = np.array(
        [[2, 2, 4, 3], [6, 1.5, 7, 4], [9.5, 2, 10.5, 3.5], [2, 6, 3.5, 8], [5, 7, 6, 8.5]],
        dtype=float,
    )
    return SyntheticWorld(room, boxes)


def error_at_centroid(result_t, truth, m: MergeInput) -> tuple[float, float]:
    return transform_error(result_t, truth, m.occupied.mean(axis=0))


def assert_recovered(result, pose_a, pose_b, map_b: MergeInput, max_dist: float) -> None:
    """The merge is accepted and its transform within `max_dist` m and 1 deg of the truth."""
    assert result.accepted, result.reason
    dist, ang = error_at_centroid(result.transform, true_transform(pose_a, pose_b), map_b)
    assert dist < max_dist and ang < 1.0 * DEG


def test_geometry_roundtrip() -> None:
    rng = np.random.default_rng(0)
    t = (1.5, -2.0, 2.5)
    pts = rng.uniform(-5, 5, size=(20, 2))
    assert np.allclose(apply(invert(t), apply(t, pts)), pts)
    assert np.allclose(apply(compose(t, invert(t)), pts), pts)
    fitted = fit_rigid(pts, apply(t, pts))
    assert np.allclose(fitted, t)


def test_paper_case_rotated_180_and_shifted() -> None:
    world = paper_world()
    rng = np.random.default_rng(1)
    pose_a = (0.0, 0.0, 0.0)
    pose_b = (3.0, -1.5, np.pi)  # the second robot's frame: turned round and shifted
    map_a = make_map(world, (-0.1, -0.1, 8.5, 10.1), pose_a, rng)
    map_b = make_map(world, (2.5, -0.1, 12.1, 10.1), pose_b, rng)
    result = merge(map_a, map_b)
    truth = true_transform(pose_a, pose_b)
    assert result.accepted, result.reason
    dist, ang = transform_error(result.transform, truth)
    assert dist < 0.05 and ang < 1.0 * DEG
    assert abs(abs(result.transform[2]) - np.pi) < 1.0 * DEG
    # The correspondences name the same world corner in both maps.
    assert len(result.matches) >= 7
    ga, gb = map_a.corner_graph, map_b.corner_graph
    for na, nb in result.matches:
        pa = np.array(ga.nodes[na]["pos"])
        pb = apply(truth, np.array([gb.nodes[nb]["pos"]]))[0]
        assert np.hypot(*(pa - pb)) < 0.05
        assert ga.nodes[na]["kind"] == gb.nodes[nb]["kind"]
    assert result.acceptance_index > 0.97 and result.overlap > 0.4


@pytest.mark.parametrize("seed", range(8))
def test_random_rigid_transforms_recovered(seed: int) -> None:
    rng = np.random.default_rng(100 + seed)
    world = random_world(rng)
    overlap = rng.uniform(0.4, 0.9)
    region_a, region_b = overlapping_regions(rng, world.bounds, (10.0, 10.0), overlap)
    pose_a, pose_b = random_pose(rng), random_pose(rng)  # any rotation: thetas differ
    map_a = make_map(world, region_a, pose_a, rng, corner_noise=0.01)
    map_b = make_map(world, region_b, pose_b, rng, corner_noise=0.01)
    result = merge(map_a, map_b)
    assert_recovered(result, pose_a, pose_b, map_b, 0.1)


@pytest.mark.parametrize("seed", range(3))
def test_non_rectified_maps_use_edge_directions(seed: int) -> None:
    rng = np.random.default_rng(200 + seed)
    world = random_world(rng)
    region_a, region_b = overlapping_regions(rng, world.bounds, (10.0, 10.0), 0.6)
    pose_a, pose_b = random_pose(rng), random_pose(rng)
    map_a = make_map(world, region_a, pose_a, rng)
    map_b = make_map(world, region_b, pose_b, rng)
    for m in (map_a, map_b):
        del m.corner_graph.graph["theta"]
    result = merge(map_a, map_b)
    assert_recovered(result, pose_a, pose_b, map_b, 0.1)


@pytest.mark.parametrize("seed", range(4))
def test_different_worlds_are_rejected(seed: int) -> None:
    rng = np.random.default_rng(300 + seed)
    map_a = make_map(random_world(rng), (1, 1, 15, 15), random_pose(rng), rng)
    map_b = make_map(random_world(rng), (1, 1, 15, 15), random_pose(rng), rng)
    result = merge(map_a, map_b)
    assert not result.accepted
    assert result.reason


@pytest.mark.parametrize("seed", range(4))
def test_disjoint_parts_of_one_world_are_rejected(seed: int) -> None:
    rng = np.random.default_rng(400 + seed)
    world = random_world(rng)
    map_a = make_map(world, (0, 0, 9.5, 20), random_pose(rng), rng)
    map_b = make_map(world, (10.5, 0, 20, 20), random_pose(rng), rng)
    result = merge(map_a, map_b)
    assert not result.accepted
    assert result.reason


@pytest.mark.parametrize("seed", range(3))
def test_odometry_like_noise_still_merges(seed: int) -> None:
    rng = np.random.default_rng(500 + seed)
    world = random_world(rng)
    region_a, region_b = overlapping_regions(rng, world.bounds, (10.0, 10.0), 0.6)
    pose_a, pose_b = random_pose(rng), random_pose(rng)
    noise = {"corner_noise": 0.05, "point_noise": 0.02, "theta_noise": 1.0 * DEG}
    map_a = make_map(world, region_a, pose_a, rng, **noise)
    map_b = make_map(world, region_b, pose_b, rng, **noise)
    result = merge(map_a, map_b)
    assert_recovered(result, pose_a, pose_b, map_b, 0.15)


def test_verification_refuses_a_shifted_transform_and_icp_recovers_it() -> None:
    world = paper_world()
    rng = np.random.default_rng(2)
    map_a = make_map(world, (-0.1, -0.1, 12.1, 10.1), (0, 0, 0), rng)
    map_b = make_map(world, (-0.1, -0.1, 12.1, 10.1), (1.0, 2.0, 0.5), rng)
    truth = true_transform((0, 0, 0), (1.0, 2.0, 0.5))
    assert verify(map_a, map_b, truth).accepted
    off = (truth[0] + 0.7, truth[1] - 0.4, truth[2] + 2 * DEG)
    bad = verify(map_a, map_b, off)
    assert not bad.accepted and bad.occupied_index < 0.5
    refined = icp(map_a.occupied, map_b.occupied, (truth[0] + 0.2, truth[1] - 0.15, truth[2] + DEG))
    dist, ang = transform_error(refined.transform, truth, map_b.occupied.mean(axis=0))
    assert dist < 0.03 and ang < 0.3 * DEG and refined.inlier_ratio > 0.9


def test_empty_and_cornerless_maps_give_no_merge() -> None:
    empty = MergeInput(nx.Graph(theta=0.0), np.zeros((0, 2)))
    world = paper_world()
    full = make_map(world, (-0.1, -0.1, 12.1, 10.1))
    for a, b in ((empty, full), (full, empty), (empty, empty)):
        result = merge(a, b)
        assert not result.accepted and result.transform is None and result.reason


def test_as_merge_input_duck_typing() -> None:
    world = paper_world()
    m = make_map(world, (-0.1, -0.1, 12.1, 10.1))

    class CognitiveMapLike:
        resolution = 0.1

        def corner_graph(self) -> nx.Graph:
            return m.corner_graph

        def occupied_points(self) -> np.ndarray:
            return m.occupied

        def free_points(self) -> np.ndarray:
            return m.free

    class GridLike:
        resolution = 0.5
        origin = (-1.0, 2.0)

        def labels(self) -> np.ndarray:
            return np.array([[1, 0, 2], [0, 0, 1]], dtype=np.uint8)

        def corner_graph(self) -> nx.Graph:
            return m.corner_graph

    adapted = as_merge_input(CognitiveMapLike())
    assert adapted.corner_graph is m.corner_graph and np.array_equal(adapted.free, m.free)
    grid = as_merge_input(GridLike())
    assert np.allclose(grid.occupied, [[-0.75, 2.25], [0.25, 2.75]])
    assert len(grid.free) == 3
    occ, free = points_from_labels(GridLike().labels(), (0.0, 0.0), 1.0)
    assert len(occ) == 2 and len(free) == 3
    assert as_merge_input({"corner_graph": m.corner_graph, "occupied": m.occupied}).free is None
    pair = as_merge_input((m.corner_graph, CognitiveMapLike()))
    assert pair.corner_graph is m.corner_graph and len(pair.occupied) == len(m.occupied)
    with pytest.raises(TypeError):
        as_merge_input(42)
    assert merge(CognitiveMapLike(), m).accepted


@pytest.mark.parametrize("seed", range(3))
def test_maps_without_free_cells_merge_and_reject(seed: int) -> None:
    rng = np.random.default_rng(600 + seed)
    world = random_world(rng)
    region_a, region_b = overlapping_regions(rng, world.bounds, (10.0, 10.0), 0.6)
    pose_a, pose_b = random_pose(rng), random_pose(rng)
    map_a = make_map(world, region_a, pose_a, rng, with_free=False)
    map_b = make_map(world, region_b, pose_b, rng, with_free=False)
    result = merge(map_a, map_b)
    assert_recovered(result, pose_a, pose_b, map_b, 0.1)
    stranger = make_map(random_world(rng), (1, 1, 15, 15), random_pose(rng), rng, with_free=False)
    assert not merge(stranger, map_b).accepted
