"""N-robot merging (spanning tree, unmerged robots), fusion, drawing and the baseline."""

from __future__ import annotations

import numpy as np

from cogmap_env.merging import fuse, merge, merge_all
from cogmap_env.merging.correlation_baseline import correlation_merge
from cogmap_env.merging.drawing import draw_fused, draw_match
from cogmap_env.merging.geometry import transform_error
from cogmap_env.merging.synthetic import make_map, random_pose, random_world, true_transform

DEG = np.pi / 180.0


def three_robots_and_a_stranger(seed: int = 7):
    rng = np.random.default_rng(seed)
    world = random_world(rng)
    regions = [(0, 0, 10, 10), (5, 3, 15, 13), (9, 7, 20, 20)]
    poses = [random_pose(rng) for _ in regions]
    maps = [make_map(world, r, p, rng, corner_noise=0.02) for r, p in zip(regions, poses)]
    stranger = make_map(random_world(rng), (0, 0, 10, 10), random_pose(rng), rng)
    return maps + [stranger], poses, world


def test_three_robots_join_one_frame_and_a_stranger_stays_out() -> None:
    maps, poses, _ = three_robots_and_a_stranger()
    result = merge_all(maps)
    assert result.reference == 0
    assert result.groups[0] == [0, 1, 2]
    assert result.unmerged == [3] and result.transforms[3] is None
    # robots 0 and 2 hardly overlap: robot 2 reaches frame 0 through robot 1 if need be
    assert len(result.tree_edges) == 2
    for i in (1, 2):
        truth = true_transform(poses[0], poses[i])
        dist, ang = transform_error(result.transforms[i], truth, maps[i].occupied.mean(axis=0))
        assert dist < 0.1 and ang < 1.0 * DEG
    assert not any(result.pairwise[(i, 3)].accepted for i in range(3))
    for dist, ang in result.loop_errors.values():  # the merges left out agree with the tree
        assert dist < 0.1 and ang < 1.0 * DEG


def test_fuse_collapses_shared_corners(tmp_path) -> None:
    maps, poses, _ = three_robots_and_a_stranger()
    result = merge_all(maps)
    fused = fuse(maps, result.transforms)
    total = sum(m.corner_graph.number_of_nodes() for m in maps[:3])
    graph = fused.corner_graph
    assert graph.number_of_nodes() < total
    shared = [n for n, d in graph.nodes(data=True) if len({r for r, _ in d["members"]}) > 1]
    assert len(shared) >= 5
    assert {r for _, d in graph.nodes(data=True) for r, _ in d["members"]} == {0, 1, 2}
    # fused walls sit where robot 0 sees them
    from scipy.spatial import cKDTree

    dist, _ = cKDTree(fused.occupied).query(maps[0].occupied)
    assert np.mean(dist < 0.11) > 0.95
    assert len(fused.free) > len(maps[0].free)
    assert draw_fused(fused, tmp_path / "fused.png").stat().st_size > 1000


def test_draw_match_writes_png(tmp_path) -> None:
    maps, _, _ = three_robots_and_a_stranger()
    res = merge(maps[0], maps[1])
    path = draw_match(maps[0], maps[1], res, tmp_path / "match.png")
    assert path.exists() and path.stat().st_size > 1000


def test_correlation_baseline_finds_a_large_overlap() -> None:
    rng = np.random.default_rng(11)
    world = random_world(rng, size=(12.0, 12.0), n_boxes=6)
    pose_a, pose_b = random_pose(rng), random_pose(rng)
    map_a = make_map(world, (0, 0, 10, 10), pose_a, rng)
    map_b = make_map(world, (2, 2, 12, 12), pose_b, rng)
    transform, peak = correlation_merge(map_a, map_b, coarse_step=3 * DEG, coarse_res=0.25)
    dist, ang = transform_error(transform, true_transform(pose_a, pose_b), map_b.occupied.mean(0))
    assert peak > 0 and dist < 0.3 and ang < 2.0 * DEG
