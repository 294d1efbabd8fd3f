"""Partitions tile the bounds; the topological graph plans through doors."""

from __future__ import annotations

import networkx as nx
import numpy as np
import pytest

from cogmap_env.mapping.partitions import FREE, OBSTACLE, Partitions, split_around
from cogmap_env.mapping.topological_graph import build_graph, shortest_path, waypoints
from cogmap_env.robot import BODY_WIDTH

BOUNDS = (0.0, 0.0, 10.0, 6.0)
OBSTACLES = [(1.0, 1.0, 2.0, 2.5), (4.0, 0.0, 5.0, 2.0), (6.5, 3.0, 8.0, 4.5), (1.5, 4.0, 3.0, 5.5)]


def _check_tiling(parts: Partitions, obstacles):
    ids, rects, kinds = parts.rects()
    area = (rects[:, 2] - rects[:, 0]) * (rects[:, 3] - rects[:, 1])
    x0, y0, x1, y1 = parts.bounds
    assert np.all(area > 0)
    assert np.isclose(area.sum(), (x1 - x0) * (y1 - y0))
    for i in range(len(rects)):
        for j in range(i + 1, len(rects)):
            a, b = rects[i], rects[j]
            ox = min(a[2], b[2]) - max(a[0], b[0])
            oy = min(a[3], b[3]) - max(a[1], b[1])
            assert ox <= 1e-9 or oy <= 1e-9, "overlap"
    # every partition's label matches the obstacles: sample its centre
    for r, k in zip(rects, kinds):
        cx, cy = (r[0] + r[2]) / 2, (r[1] + r[3]) / 2
        inside = any(o[0] < cx < o[2] and o[1] < cy < o[3] for o in obstacles)
        assert k == (OBSTACLE if inside else FREE)
        if k == OBSTACLE:
            assert any(
                o[0] <= r[0] + 1e-9 and r[2] <= o[2] + 1e-9 and o[1] <= r[1] + 1e-9
                and r[3] <= o[3] + 1e-9 for o in obstacles
            )  # fmt: skip


def test_partitions_tile_bounds_with_correct_labels():
    parts = Partitions(BOUNDS)
    for o in OBSTACLES:
        parts.add_obstacle(o)
    _check_tiling(parts, OBSTACLES)
    n_obst = sum(k == OBSTACLE for k in parts.rects()[2])
    assert n_obst == len(OBSTACLES)


def test_split_connects_corners_to_closest_edges():
    # obstacle near the bottom-left: both lower corners cut downwards (vertical cuts)
    pieces = split_around((0.0, 0.0, 10.0, 10.0), (2.0, 0.5, 4.0, 3.0))
    assert sorted(pieces) == sorted(
        [(2.0, 0.0, 4.0, 0.5), (0.0, 3.0, 10.0, 10.0), (0.0, 0.0, 2.0, 3.0), (4.0, 0.0, 10.0, 3.0)]
    )


def test_incremental_split_touches_only_affected_partitions():
    parts = Partitions(BOUNDS)
    parts.add_obstacle(OBSTACLES[0])
    before = dict(parts.parts)
    new = parts.add_obstacle((8.0, 0.5, 9.0, 1.0))
    untouched = [p for pid, p in before.items() if pid in parts.parts]
    assert untouched and all(parts.parts[p.id] == p for p in untouched)
    assert all(pid not in before for pid in new)
    _check_tiling(parts, [OBSTACLES[0], (8.0, 0.5, 9.0, 1.0)])


def test_same_kind_neighbours_merge():
    parts = Partitions((0.0, 0.0, 4.0, 2.0))
    parts.add_obstacle((1.0, 0.0, 2.0, 2.0))  # a full-height wall splits the map in two
    parts.add_obstacle((2.0, 0.0, 3.0, 2.0))  # its neighbour: the two walls merge
    kinds = sorted(parts.rects()[2])
    assert kinds == [FREE, FREE, OBSTACLE]


def _two_rooms(door_width):
    """Two 4 x 4 rooms side by side, split by a 0.2 m wall with a door centred at y = 2."""
    parts = Partitions((0.0, 0.0, 8.2, 4.0))
    lo, hi = 2.0 - door_width / 2, 2.0 + door_width / 2
    parts.add_obstacle((4.0, 0.0, 4.2, lo))
    parts.add_obstacle((4.0, hi, 4.2, 4.0))
    return parts


def test_shortest_path_goes_through_the_door():
    parts = _two_rooms(0.8)
    g = build_graph(parts)
    a, b = parts.locate(1.0, 1.0), parts.locate(7.0, 3.0)
    path = shortest_path(g, a, b)
    door = parts.locate(4.1, 2.0)
    assert door in path and g.nodes[door]["kind"] == FREE
    for u, v in zip(path[:-1], path[1:]):
        assert g.edges[u, v]["passable"] and g.edges[u, v]["width"] > BODY_WIDTH
    wp = waypoints(g, path, start=(1.0, 1.0), goal=(7.0, 3.0))
    assert np.all((np.diff(wp, axis=0) == 0).any(axis=1)), "axis-parallel legs"
    assert np.allclose(wp[0], (1.0, 1.0)) and np.allclose(wp[-1], (7.0, 3.0))
    # every waypoint is in free space, and the path crosses the wall only in the door
    for p in wp:
        pid = parts.locate(*np.minimum(p, [8.2 - 1e-9, 4.0 - 1e-9]))
        assert pid is None or parts.parts[pid].kind == FREE
    crossing = [p for p in wp if 4.0 <= p[0] <= 4.2]
    assert crossing and all(1.6 <= p[1] <= 2.4 for p in crossing)


def test_narrow_door_is_not_passable():
    parts = _two_rooms(0.3)
    g = build_graph(parts)
    with pytest.raises(nx.NetworkXNoPath):
        shortest_path(g, parts.locate(1.0, 1.0), parts.locate(7.0, 3.0))


def test_transitions_survive_splits():
    parts = Partitions((0.0, 0.0, 4.0, 4.0))
    parts.add_obstacle((1.8, 0.0, 2.2, 1.5))
    a, b = parts.locate(1.0, 0.5), parts.locate(3.0, 0.5)
    mid = parts.locate(2.0, 3.0)
    parts.record_transition(a, mid)
    parts.record_transition(mid, b)
    assert parts.transitions() == {(a, mid), (mid, b)}
    parts.add_obstacle((0.2, 3.5, 0.4, 3.8))  # elsewhere: some partitions are re-cut
    g = build_graph(parts)
    assert len(parts.transitions()) == 2
    assert all(g.edges[u, v]["transition"] for u, v in parts.transitions())
