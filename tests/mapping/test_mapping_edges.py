"""Line fitting, merging, rectification and corners on synthetic occupied points."""

from __future__ import annotations

import numpy as np
import pytest

from cogmap_env.mapping.corners import corner_graph_from_points, extract_corner_map
from cogmap_env.mapping.line_fitting import (
    Rectifier,
    extract_lines,
    fit_line,
    merge_lines,
    wrap_half,
)


def _wall(angle, offset, n=40, length=2.0):
    t = np.linspace(-length / 2, length / 2, n)
    u = np.array([np.cos(angle), np.sin(angle)])
    nrm = np.array([-np.sin(angle), np.cos(angle)])
    return t[:, None] * u + offset * nrm + np.array([0.3, -0.7])


@pytest.mark.parametrize("deg", [0.0, 17.0, 45.0, 89.9, 90.0, -90.0, 133.0])
def test_line_fit_recovers_wall(deg):
    pts = _wall(np.deg2rad(deg), 1.25)
    line = fit_line(pts)
    assert abs(np.rad2deg(wrap_half(line.angle - np.deg2rad(deg)))) < 0.5
    assert np.all(np.abs(line.offset(pts)) < 0.01)
    assert line.n == 40 and line.chi2 < 1e-6
    assert np.isclose(line.length, 2.0)


def test_vertical_wall_from_cells():
    ys = np.arange(0.05, 3.0, 0.1)
    pts = np.column_stack([np.full_like(ys, 1.35), ys])
    (line,) = extract_lines(pts, 0.1)
    assert abs(abs(line.angle) - np.pi / 2) < np.deg2rad(0.5)
    assert np.all(np.abs(line.offset(pts)) < 0.01)


def test_merge_aligned_close_lines_only():
    a = fit_line(_wall(0.0, 0.0, length=1.0) + [0.0, 0.0])
    b = fit_line(_wall(0.0, 0.0, length=1.0) + [1.15, 0.02])  # 0.15 m gap, 2 cm offset
    door = fit_line(_wall(0.0, 0.0, length=1.0) + [3.0, 0.0])  # 0.9 m gap: a door
    cross = fit_line(_wall(np.pi / 2, 0.0, length=1.0))
    merged = merge_lines([a, b, door, cross], dist=0.25)
    assert len(merged) == 3
    long = max(merged, key=lambda ln: ln.length)
    assert long.n == a.n + b.n and np.isclose(long.length, 2.15, atol=0.01)


def test_rectifier_fixes_orientation_and_snaps():
    r = Rectifier(snap_tol=np.deg2rad(10), freeze_length=3.0)
    first = fit_line(_wall(np.deg2rad(30.0), 0.0, length=4.0))
    r.observe([first])
    assert r.frozen and np.isclose(r.theta, np.deg2rad(30.0))
    near_perp = fit_line(_wall(np.deg2rad(30.0 + 90 + 6), 0.0))
    snapped = r.snap(near_perp)
    assert np.isclose(np.rad2deg(wrap_half(snapped.angle - np.deg2rad(120.0))), 0.0, atol=1e-9)
    oblique = fit_line(_wall(np.deg2rad(30.0 + 25), 0.0))
    assert r.snap(oblique).angle == oblique.angle


def _outline(x0, y0, x1, y1, res=0.1):
    xs = np.arange(x0 + res / 2, x1, res)
    ys = np.arange(y0 + res / 2, y1, res)
    pts = np.vstack(
        [np.column_stack([xs, np.full_like(xs, y0 + res / 2)]),
         np.column_stack([xs, np.full_like(xs, y1 - res / 2)]),
         np.column_stack([np.full_like(ys, x0 + res / 2), ys]),
         np.column_stack([np.full_like(ys, x1 - res / 2), ys])]
    )  # fmt: skip
    return np.unique(np.round(pts, 9), axis=0)


def _rot(pts, a):
    c, s = np.cos(a), np.sin(a)
    return pts @ np.array([[c, s], [-s, c]])


def _match(graph, expected, tol):
    pos = np.array([graph.nodes[n]["pos"] for n in sorted(graph.nodes)])
    assert len(pos) == len(expected)
    d = np.linalg.norm(pos[:, None, :] - expected[None, :, :], axis=2)
    assert np.all(d.min(axis=0) < tol) and np.all(d.min(axis=1) < tol)


@pytest.mark.parametrize("deg", [0.0, 20.0, -35.0])
def test_box_corners_convex_from_outline(deg):
    a = np.deg2rad(deg)
    pts = _rot(_outline(1.0, 1.0, 3.0, 2.5), a)
    cmap = extract_corner_map(pts, 0.1)
    assert len(cmap.lines) == 4
    # corners at the centres of the outline's corner cells
    expected = _rot(np.array([[1.05, 1.05], [2.95, 1.05], [2.95, 2.45], [1.05, 2.45]]), a)
    _match(cmap.graph, expected, 0.01)
    assert {c.kind for c in cmap.corners} == {"convex"}
    assert np.isclose(np.rad2deg(wrap_half(cmap.theta - a)) % 90.0, 0.0, atol=0.5) or np.isclose(
        np.rad2deg(wrap_half(cmap.theta - a)) % 90.0, 90.0, atol=0.5
    )


def test_corner_graph_format():
    g = corner_graph_from_points(_outline(0.0, 0.0, 2.0, 1.0), 0.1)
    assert g.number_of_nodes() == 4 and g.number_of_edges() == 4
    assert isinstance(g.graph["theta"], float)
    for n, d in g.nodes(data=True):
        assert isinstance(n, int)
        assert isinstance(d["pos"], tuple) and len(d["pos"]) == 2
        assert d["kind"] == "convex" and d["obstacle"] == 0
    lengths = sorted(d["length"] for *_, d in g.edges(data=True))
    assert np.allclose(lengths, [0.9, 0.9, 1.9, 1.9])


def test_room_with_box_concave_and_convex():
    room = _outline(0.0, 0.0, 6.0, 4.0)
    box = _outline(2.0, 1.5, 3.0, 2.5)
    g = corner_graph_from_points(np.vstack([room, box]), 0.1)
    kinds = {}
    for _, d in g.nodes(data=True):
        kinds.setdefault(d["obstacle"], set()).add(d["kind"])
    assert sorted(map(sorted, kinds.values())) == [["concave"], ["convex"]]
    # with free points the same answer comes from the side of free space
    free = np.array([[1.0, 1.0], [4.0, 3.0], [2.5, 0.8]])
    g2 = corner_graph_from_points(np.vstack([room, box]), 0.1, free_points=free)
    assert sorted(d["kind"] for _, d in g2.nodes(data=True)) == sorted(
        d["kind"] for _, d in g.nodes(data=True)
    )


def test_filled_obstacle_and_open_wall_run():
    xs, ys = np.meshgrid(np.arange(0.05, 1.0, 0.1), np.arange(0.05, 1.0, 0.1))
    filled = np.column_stack([xs.ravel(), ys.ravel()]) + [3.0, 3.0]
    g = corner_graph_from_points(filled, 0.1)
    assert g.number_of_nodes() == 4
    assert {d["kind"] for _, d in g.nodes(data=True)} == {"convex"}
    # an L-shaped wall run seen from inside a room: one concave corner, no edges
    run = np.vstack(
        [np.column_stack([np.arange(0.05, 2.0, 0.1), np.full(20, 0.05)]),
         np.column_stack([np.full(19, 0.05), np.arange(0.15, 2.0, 0.1)])]
    )  # fmt: skip
    g = corner_graph_from_points(run, 0.1, free_points=np.array([[1.0, 1.0]]))
    assert [d["kind"] for _, d in g.nodes(data=True)] == ["concave"]
    assert g.number_of_edges() == 0


def test_edge_map_takes_weighted_sure_points_and_grows():
    from cogmap_env.mapping.edge_points import EdgePointMap

    edges = EdgePointMap(resolution=0.05, extent=2.0)
    version = edges.version
    edges.add(np.array([0.512, -0.311]), weight=2.0)
    edges.add(np.array([0.522, -0.321]), weight=2.0)  # the same 5 cm cell
    edges.add(np.array([5.0, 3.0]), weight=1.0)  # outside the initial 2 x 2 m: it grows
    pts, w = edges.points(min_count=2.0)
    assert edges.version == version + 3
    np.testing.assert_allclose(pts, [[0.517, -0.316]], atol=1e-9)
    np.testing.assert_allclose(w, [4.0])
    pts, _ = edges.points(min_count=1.0)
    assert any(np.allclose(p, [5.0, 3.0]) for p in pts)


def _run_of(x0, y0, x1, y1, step=0.05):
    n = int(round(max(abs(x1 - x0), abs(y1 - y0)) / step)) + 1
    return np.column_stack([np.linspace(x0, x1, n), np.linspace(y0, y1, n)])


def test_concave_corner_joins_walls_that_stop_short() -> None:
    """A follower turns in place 0.5 m before a room's corner, so the wall it approached
    is seen only up to 0.4-0.5 m short of the corner: the corner is still found, concave."""
    walls = np.vstack([_run_of(0.0, 0.0, 0.0, 3.55), _run_of(0.4, 4.0, 3.0, 4.0)])
    cm = extract_corner_map(walls, 0.1, free_points=np.array([[1.0, 2.0], [2.0, 3.0]]))
    assert [c.kind for c in cm.corners] == ["concave"]
    assert np.hypot(*(cm.corners[0].pos - [0.0, 4.0])) < 0.1


def test_convex_corner_needs_the_short_join() -> None:
    """The same 0.4-0.5 m gaps at an obstacle's outer corner are not a corner: a box's
    faces end where the box does."""
    faces = np.vstack([_run_of(0.0, 0.0, 0.0, 3.55), _run_of(0.4, 4.0, 3.0, 4.0)])
    cm = extract_corner_map(faces, 0.1, free_points=np.array([[-1.0, 2.0], [2.0, 5.0]]))
    assert cm.corners == []
