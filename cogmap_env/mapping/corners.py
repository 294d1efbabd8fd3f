"""Corners of obstacle boundaries and the corner graph (paper sections 2.2 and 3).

Corners are the intersections of consecutive, perpendicular lines (the end of one line
near the end of the other). Each is typed relative to free space: ``convex`` when free
space wraps around it (a box obstacle seen from outside), ``concave`` when free space lies
inside the right angle (a room's inner corner). Lines linked by corners form a boundary
(a closed obstacle or a wall run) with an integer id.

The corner graph (the format the map merger consumes): integer nodes with ``pos`` (x, y)
in metres, ``kind`` and ``obstacle``; edges join consecutive corners along one boundary,
with ``length`` (m); ``graph.graph["theta"]`` is the dominant orientation used to rectify.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import networkx as nx
import numpy as np

from cogmap_env.mapping.line_fitting import (
    Line,
    Rectifier,
    dominant_orientation,
    extract_lines,
    merge_lines,
    wrap_half,
)


@dataclass
class Corner:
    """Intersection ``pos`` (2,) of lines ``lines[0]`` (at its end ``ends[0]``: 0 = t0,
    1 = t1) and ``lines[1]``; ``kind`` "convex"/"concave"; ``boundary`` id."""

    pos: np.ndarray
    lines: tuple[int, int]
    ends: tuple[int, int]
    kind: str = "convex"
    boundary: int = -1


@dataclass
class CornerMap:
    """Lines, corners and boundaries of one map, and its corner graph."""

    theta: float
    lines: list[Line]
    corners: list[Corner]
    normals: np.ndarray  # (L, 2) unit normals of the lines towards free space
    boundary_of_line: np.ndarray  # (L,) boundary id per line
    closed: dict[int, list[int]] = field(default_factory=dict)  # boundary -> corner cycle
    graph: nx.Graph = field(default_factory=nx.Graph)

    def obstacle_rectangles(self, theta: float | None = None) -> list[tuple[float, ...]]:
        """Closed four-corner, all-convex boundaries as (x0, y0, x1, y1) in the frame rotated
        by ``-theta`` (default: the map's own rectified frame)."""
        theta = self.theta if theta is None else theta
        c, s = np.cos(theta), np.sin(theta)
        out = []
        for cyc in self.closed.values():
            if len(cyc) != 4 or any(self.corners[i].kind != "convex" for i in cyc):
                continue
            p = np.array([self.corners[i].pos for i in cyc])
            q = np.column_stack([c * p[:, 0] + s * p[:, 1], -s * p[:, 0] + c * p[:, 1]])
            lo, hi = q.min(axis=0), q.max(axis=0)
            out.append((lo[0], lo[1], hi[0], hi[1]))
        return out


def _intersection_along(a: Line, b: Line) -> float | None:
    """Position (m) along ``a`` (from its centre) where ``b``'s infinite line crosses it
    (None when parallel)."""
    ux, uy, vx, vy = a._ux, a._uy, b._ux, b._uy
    det = -ux * vy + uy * vx
    if abs(det) < 1e-9:
        return None
    rx, ry = b._cx - a._cx, b._cy - a._cy
    return (-rx * vy + ry * vx) / det


def find_corners(
    lines: list[Line], join_dist: float = 0.3, angle_tol: float = np.deg2rad(15.0)
) -> list[Corner]:
    """Corners where an end of one line and an end of a perpendicular line (within
    ``angle_tol``) both lie within ``join_dist`` (m) of the lines' intersection; each line
    end takes part in at most one corner (the closest)."""
    cands = []
    for i, a in enumerate(lines):
        for j in range(i + 1, len(lines)):
            b = lines[j]
            if abs(abs(wrap_half(a.angle - b.angle)) - np.pi / 2) > angle_tol:
                continue
            t = _intersection_along(a, b)
            if t is None:
                continue
            qx, qy = a._cx + t * a._ux, a._cy + t * a._uy
            ta, tb = a.along_of(qx, qy), b.along_of(qx, qy)
            ea = (abs(ta - a.t0), abs(ta - a.t1))
            eb = (abs(tb - b.t0), abs(tb - b.t1))
            if min(ea) <= join_dist and min(eb) <= join_dist:
                end_a, end_b = int(ea[1] < ea[0]), int(eb[1] < eb[0])  # argmin: first on ties
                q = np.array([qx, qy])
                cands.append((min(ea) + min(eb), i, end_a, j, end_b, q))
    cands.sort(key=lambda c: c[0])
    used: set[tuple[int, int]] = set()
    out = []
    for _, i, ei, j, ej, q in cands:
        if (i, ei) in used or (j, ej) in used:
            continue
        used.update([(i, ei), (j, ej)])
        out.append(Corner(q, (i, j), (ei, ej)))
    return out


def _components(n_lines: int, corners: list[Corner]) -> np.ndarray:
    g = nx.Graph()
    g.add_nodes_from(range(n_lines))
    g.add_edges_from(c.lines for c in corners)
    comp = np.full(n_lines, -1)
    for k, nodes in enumerate(sorted(nx.connected_components(g), key=min)):
        comp[list(nodes)] = k
    return comp


def _cycle(lines_in: list[int], corners: list[Corner]) -> list[int] | None:
    """Corner indices around a closed boundary, or None when the boundary is open."""
    at = {}
    for k, c in enumerate(corners):
        for ln in c.lines:
            at.setdefault(ln, []).append(k)
    if any(len(at.get(ln, [])) != 2 for ln in lines_in):
        return None
    g = nx.Graph()
    for ln in lines_in:
        g.add_edge(*at[ln])
    try:
        cyc = nx.find_cycle(g)
    except nx.NetworkXNoCycle:
        return None
    return [e[0] for e in cyc] if len(cyc) == g.number_of_nodes() else None


def points_in_polygon(polygon: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Whether each of ``points`` (K, 2) lies inside ``polygon`` (M, 2), closed implicitly.

    The even-odd crossing rule (as ``matplotlib.path.Path.contains_points``, without
    matplotlib): a horizontal ray from the point crosses the polygon's edges an odd number
    of times. Points on an edge may count either way.
    """
    poly = np.asarray(polygon, dtype=np.float64).reshape(-1, 2)
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    inside = np.zeros(len(pts), dtype=bool)
    if len(poly) < 3:
        return inside
    x, y = pts[:, 0], pts[:, 1]
    for (x0, y0), (x1, y1) in zip(poly, np.roll(poly, -1, axis=0), strict=True):
        if y0 == y1:
            continue
        straddles = (y0 > y) != (y1 > y)
        x_cross = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
        inside ^= straddles & (x < x_cross)
    return inside


def free_normals(
    lines: list[Line],
    corners: list[Corner],
    boundary: np.ndarray,
    closed: dict[int, list[int]],
    points: np.ndarray,
    free_points: np.ndarray | None = None,
) -> np.ndarray:
    """Unit normal of each line pointing to free space.

    A closed boundary is a room (free inside) when some of ``free_points`` (K, 2) (places
    known free, e.g. the robot's trajectory) lie inside it, or, without free points, when
    it encloses another boundary; otherwise an obstacle (free outside). An open run faces
    the nearest free point that projects onto it, else the centroid of ``points``.
    """
    normals = np.array([ln.normal for ln in lines]).reshape(-1, 2)
    mids = np.array([ln.centre + 0.5 * (ln.t0 + ln.t1) * ln.direction for ln in lines])
    mids = mids.reshape(-1, 2)
    fp = None if free_points is None else np.asarray(free_points, dtype=np.float64)
    fp = fp if fp is not None and len(fp) else None
    decided = np.zeros(len(lines), dtype=bool)
    for b, cyc in closed.items():
        poly = np.array([corners[k].pos for k in cyc])
        if fp is not None:
            room = points_in_polygon(poly, fp).any()
        else:
            room = points_in_polygon(poly, mids[boundary != b]).any()
        for i in np.flatnonzero(boundary == b):
            if points_in_polygon(poly, mids[i] + 1e-3 * normals[i])[0] != room:
                normals[i] *= -1
            decided[i] = True
    for i in np.flatnonzero(~decided):
        if fp is None:
            break
        ln = lines[i]
        t = ln.along(fp)
        inside = (t >= ln.t0) & (t <= ln.t1)
        if inside.any():
            off = ln.offset(fp[inside])
            k = np.argmin(np.abs(off))
            if abs(off[k]) > 1e-6:
                normals[i] *= np.sign(off[k])
                decided[i] = True
    centroid = np.asarray(points).mean(axis=0)
    for i in np.flatnonzero(~decided):
        if (centroid - mids[i]) @ normals[i] < 0:
            normals[i] *= -1
    return normals


def _unit_from_corner(line: Line, end: int) -> np.ndarray:
    """Direction along ``line`` from its end ``end`` towards the line's body."""
    return line.direction if end == 0 else -line.direction


#: Concave corners (a room's, where a follower turns in place and its side transducers
#: never see the last 0.3-0.5 m of the wall it approached) join over this distance (m).
CONCAVE_JOIN = 0.5


def analyse_lines(
    lines: list[Line],
    theta: float,
    points: np.ndarray,
    free_points: np.ndarray | None = None,
    join_dist: float = 0.3,
) -> CornerMap:
    """Corners, their types, boundaries and the corner graph of (rectified) ``lines``:
    line ends join within ``join_dist`` (m), or within `CONCAVE_JOIN` at a concave corner."""
    corners = find_corners(lines, join_dist)
    if join_dist < CONCAVE_JOIN:
        wide = _typed_map(lines, theta, find_corners(lines, CONCAVE_JOIN), points, free_points)
        # of the wider joins, only concave corners on line ends not joined already
        used = {(i, e) for c in corners for i, e in zip(c.lines, c.ends)}
        corners += [
            c for c in wide.corners if c.kind == "concave" and not used & set(zip(c.lines, c.ends))
        ]
    cmap = _typed_map(lines, theta, corners, points, free_points)
    cmap.graph = _corner_graph(cmap)
    return cmap


def _typed_map(
    lines: list[Line],
    theta: float,
    corners: list[Corner],
    points: np.ndarray,
    free_points: np.ndarray | None,
) -> CornerMap:
    """The corner map of `lines` joined at `corners`: kinds and boundaries (no graph)."""
    boundary = _components(len(lines), corners)
    closed = {}
    for b in np.unique(boundary):
        cyc = _cycle(list(np.flatnonzero(boundary == b)), corners)
        if cyc is not None:
            closed[int(b)] = cyc
    normals = free_normals(lines, corners, boundary, closed, points, free_points)
    for c in corners:
        (i, j), (ei, ej) = c.lines, c.ends
        ui, uj = _unit_from_corner(lines[i], ei), _unit_from_corner(lines[j], ej)
        c.kind = "convex" if normals[i] @ uj + normals[j] @ ui < 0 else "concave"
        c.boundary = int(boundary[i])
    return CornerMap(theta, lines, corners, normals, boundary, closed)


def _corner_graph(cmap: CornerMap) -> nx.Graph:
    g = nx.Graph(theta=float(cmap.theta))
    at: dict[int, list[int]] = {}
    for k, c in enumerate(cmap.corners):
        for ln in c.lines:
            at.setdefault(ln, []).append(k)
    raw = nx.Graph()
    raw.add_nodes_from(range(len(cmap.corners)))
    for ks in at.values():
        if len(ks) == 2:
            raw.add_edge(*ks)
    order = []
    for comp in sorted(nx.connected_components(raw), key=min):
        sub = raw.subgraph(comp)
        start = min((n for n in comp if sub.degree(n) <= 1), default=min(comp))
        order.extend(nx.dfs_preorder_nodes(sub, start))
    new = {old: i for i, old in enumerate(order)}
    for old in order:
        c = cmap.corners[old]
        g.add_node(
            new[old], pos=(float(c.pos[0]), float(c.pos[1])), kind=c.kind, obstacle=c.boundary
        )
    for a, b in raw.edges:
        length = float(np.linalg.norm(cmap.corners[a].pos - cmap.corners[b].pos))
        g.add_edge(new[a], new[b], length=length)
    return g


def extract_corner_map(
    points: np.ndarray,
    resolution: float,
    weights: np.ndarray | None = None,
    free_points: np.ndarray | None = None,
    rectifier: Rectifier | None = None,
    min_length: float = 0.3,
    merge_dist: float = 0.25,
) -> CornerMap:
    """Lines, corners and corner graph of occupied ``points`` (K, 2) (m).

    The dominant orientation comes from ``rectifier`` once it is frozen; before, from its
    current estimate (or the points' neighbourhood PCA) refined by the reliable lines,
    which ``rectifier`` (if given) observes. Lines are extracted along the rectified axes, snapped,
    merged, and their corners found and typed (see :func:`free_normals`).
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    rect = rectifier if rectifier is not None else Rectifier()
    if len(points) < 2:
        return analyse_lines([], rect.theta or 0.0, np.zeros((1, 2)))
    theta = rect.theta
    if not rect.frozen:
        if theta is None:
            theta = dominant_orientation(points, 3 * resolution)
        lines = extract_lines(points, resolution, theta, weights, min_length)
        refined = rect.observe(lines)
        if refined is not None and abs(wrap_half(refined - theta)) > np.deg2rad(1.0):
            lines = extract_lines(points, resolution, refined, weights, min_length)
            theta = refined
    else:
        lines = extract_lines(points, resolution, theta, weights, min_length)
    rect_used = Rectifier(rect.snap_tol)
    rect_used.theta = theta
    lines = merge_lines([rect_used.snap(ln) for ln in lines], dist=merge_dist)
    return analyse_lines(lines, theta, points, free_points)


def corner_graph_from_points(
    points: np.ndarray, resolution: float, free_points: np.ndarray | None = None
) -> nx.Graph:
    """Corner graph of the occupied-cell centres ``points`` (K, 2) of a grid of cell size
    ``resolution`` (m); ``free_points`` (optional) are places known free, used to type
    corners (see :func:`free_normals`)."""
    return extract_corner_map(points, resolution, free_points=free_points).graph
