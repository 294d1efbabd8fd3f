"""Merges that must be refused (symmetric rooms, rooms sharing their outer walls) and the
pieces behind issue 16: free-space evidence of the cognitive map, obstacle outlines in the
partitions, the dominant orientation of a grid's walls."""

from __future__ import annotations

import numpy as np
import pytest

from cogmap_env.mapping import CognitiveMap
from cogmap_env.mapping.edge_points import EdgePointMap
from cogmap_env.mapping.partitions import OBSTACLE, outline_rectangles
from cogmap_env.merging import merge, true_relative_transform
from cogmap_env.merging.geometry import (
    apply,
    compose,
    dominant_orientation,
    invert,
    rotation,
    transform_error,
    wrap,
)
from cogmap_env.merging.hard_worlds import same_outer_walls, symmetric_room, truth_map
from cogmap_env.merging.inputs import MergeInput
from cogmap_env.merging.merge import COGNITIVE_MAP_OPTIONS, MergeOptions, _options
from cogmap_env.merging.verification import VerifyOptions, trail_clash, verify
from cogmap_env.robot import SONAR_POSES
from cogmap_env.worlds.world import World

POSE_A, POSE_B = (1.0, 1.0, 0.3), (9.0, 6.0, 2.0)


def _pair(world_a, world_b, region_a, region_b):
    return truth_map(world_a, region_a, POSE_A), truth_map(world_b, region_b, POSE_B)


@pytest.mark.parametrize(("fold", "turns"), [(2, ("180 deg",)), (4, ("90 deg", "180 deg"))])
def test_symmetric_rooms_are_refused_naming_the_twin(fold: int, turns: tuple[str, ...]) -> None:
    room = symmetric_room(fold, seed=1)
    whole = room.bounds
    a, b = _pair(room, room, whole, whole)
    res = merge(a, b)
    assert not res.accepted
    assert res.reason.startswith("ambiguous") and any(t in res.reason for t in turns), res.reason
    # the twin ties with the right transform: the refusal is not for lack of evidence
    assert res.acceptance_index > 0.99


def test_partial_maps_of_a_symmetric_room_are_never_merged_wrongly() -> None:
    room = symmetric_room(2, seed=0)
    for region_b in ((3.0, 0.0, 12.0, 8.0), (0.0, 0.0, 12.0, 5.0)):
        a, b = _pair(room, room, (0.0, 0.0, 8.0, 8.0), region_b)
        res = merge(a, b)
        if res.accepted:
            truth = true_relative_transform(np.array(POSE_A), np.array(POSE_B))
            dist, ang = transform_error(res.transform, truth, b.occupied.mean(axis=0))
            assert dist < 0.5 and ang < np.deg2rad(5.0)


def test_rooms_sharing_their_outer_walls_are_not_merged() -> None:
    for i, j in ((0, 1), (1, 2), (2, 3), (1, 3)):
        a, b = _pair(same_outer_walls(i), same_outer_walls(j), (0, 0, 12, 8), (0, 0, 12, 8))
        assert not merge(a, b).accepted, (i, j)


def test_partial_maps_of_an_asymmetric_room_merge_right() -> None:
    room = same_outer_walls(1)
    a, b = _pair(room, room, (0.0, 0.0, 8.0, 8.0), (4.0, 0.0, 12.0, 8.0))
    res = merge(a, b)
    assert res.accepted, res.reason
    truth = true_relative_transform(np.array(POSE_A), np.array(POSE_B))
    dist, ang = transform_error(res.transform, truth, b.occupied.mean(axis=0))
    assert dist < 0.2 and ang < np.deg2rad(2.0)


def test_cognitive_maps_use_their_calibrated_thresholds() -> None:
    m = MergeInput(__import__("networkx").Graph(), np.zeros((3, 2)), source="cognitive_map")
    opt = _options([m, m], {})
    assert opt.verify.min_acceptance == COGNITIVE_MAP_OPTIONS["min_acceptance"]
    assert opt.min_fit == COGNITIVE_MAP_OPTIONS["min_fit"] > MergeOptions().min_fit
    assert _options([m, m], {"min_fit": 7.0}).min_fit == 7.0


def test_edge_map_remembers_the_floor_its_sonar_axes_crossed() -> None:
    edges = EdgePointMap(resolution=0.05, extent=2.0)
    ranges = np.full(16, 2.0)
    for _ in range(2):  # two crossings make a cell free
        edges.clear_beams(np.array([0.0, 0.0, 0.0]), SONAR_POSES, ranges)
    free = edges.free_points(0.1)
    reach = np.hypot(free[:, 0], free[:, 1])
    assert 1.6 < reach.max() < 2.15  # from the sensors to 0.2 m short of the 2 m echoes
    assert edges.count.shape[0] > 40  # the grid grew to hold the rays
    edges.add(np.array([1.0, 0.02]))  # an edge point: its cell is no longer free
    assert not np.any(np.hypot(*(edges.free_points(0.1) - [1.05, 0.05]).T) < 0.01)


def test_outline_rectangles_cover_boxes_and_l_shapes() -> None:
    box = np.array([[0.0, 0.0], [1.5, 0.0], [1.5, 1.0], [0.0, 1.0]])
    (r,) = outline_rectangles(box, margin=0.0)
    assert r == pytest.approx((0.0, 0.0, 1.5, 1.0), abs=0.11)
    ell = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 1.0], [1.0, 1.0], [1.0, 2.0], [0.0, 2.0]])
    rects = outline_rectangles(ell, margin=0.0)
    assert len(rects) == 2
    assert sum((x1 - x0) * (y1 - y0) for x0, y0, x1, y1 in rects) == pytest.approx(3.0, rel=0.1)


def test_an_obstacle_outline_becomes_obstacle_partitions() -> None:
    cmap = CognitiveMap()
    for k in range(60):  # a drive past the box, so that the map's bounds hold it
        cmap.update(np.full(16, 3.0), np.array([-1.0 + 0.07 * k, -1.0, 0.0]))
    cmap.add_obstacle_outline(np.array([[1.0, -0.5], [2.0, -0.5], [2.0, 0.5], [1.0, 0.5]]))
    cmap.corner_map()
    _, rects, kinds = cmap.partitions.rects()
    obstacles = rects[[k == OBSTACLE for k in kinds]]
    assert len(obstacles) >= 1 and len(rects) > 1
    c, s = np.cos(cmap.theta), np.sin(cmap.theta)
    centre = np.array([1.5 * c, -1.5 * s])  # the box centre (1.5, 0) in the rectified frame
    assert any(x0 <= centre[0] <= x1 and y0 <= centre[1] <= y1 for x0, y0, x1, y1 in obstacles)
    assert len(cmap.obstacle_outlines) == 1


@pytest.mark.parametrize("angle", [0.0, 0.3, -0.6, 1.2])
def test_dominant_orientation_of_a_room(angle: float) -> None:
    x = np.arange(0.0, 5.0, 0.1)
    room = np.vstack([np.c_[x, 0 * x], np.c_[x, 0 * x + 3], np.c_[0 * x, x], np.c_[0 * x + 5, x]])
    found = dominant_orientation(room @ rotation(angle).T)
    assert abs(wrap(4 * (found - angle))) / 4 < np.deg2rad(1.0)
    assert dominant_orientation(np.random.default_rng(0).uniform(0, 5, (500, 2))) is None


#: An asymmetric 16 x 10 m hall of five boxes (not one of the benchmark's worlds).
HALL = World.from_dict(
    {
        "name": "hall",
        "bounds": [0, 0, 16, 10],
        "rectangles": [
            [2, 2, 3.5, 3],
            [6, 6, 7, 8.5],
            [10, 2, 12.5, 3.2],
            [13, 6.5, 14, 7.5],
            [4.5, 4.5, 5.2, 5.2],
        ],
    }
)
#: COGNITIVE_MAP_OPTIONS before the deep-clash checks (issue 16).
OLD_COGNITIVE_OPTIONS = {
    "min_acceptance": 0.98,
    "min_occupied_index": 0.85,
    "min_fit": 500.0,
    "rival_fraction": 0.3,
    "rival_acceptance_drop": 0.03,
    "rival_min_occupied": 0.85,
    "deep_weight": 0.0,
    "max_deep_clash": 1.0,
    "rival_max_deep": -1.0,
    "max_verify": 4,
}


def _thick_walls(m: MergeInput, seed: int, share: float = 0.6) -> MergeInput:
    """A perfect map made sonar-like: ``share`` of its wall cells echoed again 0.1-0.4 m off
    the wall in a random direction (thick, offset sonar walls), as a cognitive map."""
    rng = np.random.default_rng(seed)
    k = rng.choice(len(m.occupied), int(share * len(m.occupied)), replace=False)
    d = rng.normal(size=(len(k), 2))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    echoes = m.occupied[k] + d * rng.uniform(0.1, 0.4, (len(k), 1))
    occupied = np.vstack([m.occupied, echoes])
    return MergeInput(m.corner_graph, occupied, m.free, m.resolution, source="cognitive_map")


def _thick_pair(world: World, region_a: tuple, region_b: tuple) -> tuple[MergeInput, MergeInput]:
    a = _thick_walls(truth_map(world, region_a, POSE_A, 0.05), seed=0)
    return a, _thick_walls(truth_map(world, region_b, POSE_B, 0.05), seed=10)


def test_thick_sonar_walls_merge_right_where_the_old_checks_refused() -> None:
    a, b = _thick_pair(HALL, (0, 0, 16, 10), (1, 0, 16, 10))
    old = merge(a, b, **OLD_COGNITIVE_OPTIONS)
    assert not old.accepted and "wall agreement" in old.reason, old.reason
    res = merge(a, b)  # COGNITIVE_MAP_OPTIONS: clashes next to the walls are tolerated
    assert res.accepted, res.reason
    truth = true_relative_transform(np.array(POSE_A), np.array(POSE_B))
    dist, ang = transform_error(res.transform, truth, b.occupied.mean(axis=0))
    assert dist < 0.2 and ang < np.deg2rad(2.0)
    assert res.details["deep_clash_share"] < 0.01


def test_the_twin_of_thick_sonar_walls_is_still_refused_as_ambiguous() -> None:
    room = symmetric_room(2, seed=1)
    a, b = _thick_pair(room, room.bounds, room.bounds)
    res = merge(a, b)
    assert not res.accepted
    assert res.reason.startswith("ambiguous") and "180 deg" in res.reason, res.reason


def test_deep_clashes_count_walls_across_the_other_maps_floor() -> None:
    a = truth_map(HALL, (0, 0, 16, 10), POSE_A, 0.1)
    opt = VerifyOptions(
        min_acceptance=0.0, min_occupied_index=0.0, max_deep_clash=0.05, clash_depth=0.5
    )
    right = verify(a, a, (0.0, 0.0, 0.0), opt)
    assert right.deep_clash == 0 and right.accepted, right.reason
    shifted = verify(a, a, (1.5, 0.0, 0.0), opt)  # every box lands on the floor
    assert shifted.deep_clash_share > 0.05 and not shifted.accepted
    assert "floor" in shifted.reason


def test_trail_clashes_count_walls_on_the_path_the_other_robot_drove() -> None:
    a = truth_map(HALL, (0, 0, 16, 10), POSE_A, 0.1)
    # a path along the hall's bottom, 0.8 m from its wall and clear of the boxes
    world_path = np.column_stack([np.arange(1.0, 15.0, 0.1), np.full(140, 0.8)])
    walls = apply(POSE_A, a.occupied)
    gaps = np.hypot(*(world_path[:, None, :] - walls[None, :, :]).transpose(2, 0, 1))
    assert gaps.min() > 0.3
    driven = MergeInput(
        a.corner_graph, a.occupied, a.free, a.resolution, trail=apply(invert(POSE_A), world_path)
    )
    assert trail_clash(driven, driven, (0.0, 0.0, 0.0)) == 0
    # the world moved up 0.8 m (in A's frame): the bottom wall lands on the path
    up = compose(invert(POSE_A), compose((0.0, 0.8, 0.0), POSE_A))
    assert trail_clash(driven, driven, up) > 100
    assert trail_clash(a, a, up) == 0  # no trail, nothing counted


def test_a_map_that_repeats_itself_is_refused_even_without_a_rival() -> None:
    """Drift can make a symmetric room's right transform fit so badly that it is no rival
    to its twin; a map that lays onto itself under another transform is refused anyway."""
    room = symmetric_room(4, seed=2)
    a, b = _thick_pair(room, room.bounds, room.bounds)
    no_rivals = {"rival_fraction": 10.0, "rival_acceptance_drop": -1.0, "rival_max_deep": -1.0}
    blind = merge(a, b, **no_rivals, self_twin_fraction=-1.0)
    assert blind.accepted, blind.reason  # nothing else would stop a twin here
    res = merge(a, b, **no_rivals)  # COGNITIVE_MAP_OPTIONS: the self-twin check is on
    assert not res.accepted
    assert "matches itself" in res.reason, res.reason
    assert any(f"{turn} deg away" in res.reason for turn in (90, 180, 270)), res.reason


@pytest.mark.parametrize("variant", [1, 2, 3])
def test_an_asymmetric_room_merges_past_the_self_twin_check(variant: int) -> None:
    room = same_outer_walls(variant)
    a, b = _thick_pair(room, room.bounds, room.bounds)
    res = merge(a, b)
    assert res.accepted, res.reason
    truth = true_relative_transform(np.array(POSE_A), np.array(POSE_B))
    dist, ang = transform_error(res.transform, truth, b.occupied.mean(axis=0))
    assert dist < 0.2 and ang < np.deg2rad(2.0)
