"""Topological graph of the partitions and planning on it (paper section 2.5).

Nodes are partitions (attrs ``area`` m^2, ``centre`` (x, y), ``kind``, ``rect``); edges
join adjacent partitions, with the shared ``boundary`` segment, its ``width`` (m),
``passable`` (both free and wider than the robot plus a margin), ``cost`` (m, centre to
boundary midpoint to centre) and ``transition`` (the robot crossed it).
"""

from __future__ import annotations

import networkx as nx
import numpy as np

from cogmap_env.mapping.partitions import FREE, Partitions, shared_boundary
from cogmap_env.robot import BODY_WIDTH


def build_graph(
    partitions: Partitions, robot_width: float = BODY_WIDTH, margin: float = 0.1
) -> nx.Graph:
    """The topological graph of ``partitions`` (see the module docstring)."""
    g = nx.Graph()
    parts = list(partitions.parts.values())
    for p in parts:
        g.add_node(p.id, area=p.area, centre=p.centre, kind=p.kind, rect=p.rect)
    for i, p in enumerate(parts):
        for q in parts[i + 1 :]:
            seg = shared_boundary(p.rect, q.rect)
            if seg is None:
                continue
            (x0, y0), (x1, y1) = seg
            width = float(np.hypot(x1 - x0, y1 - y0))
            mid = np.array([0.5 * (x0 + x1), 0.5 * (y0 + y1)])
            cost = np.linalg.norm(mid - p.centre) + np.linalg.norm(mid - q.centre)
            g.add_edge(
                p.id,
                q.id,
                boundary=seg,
                width=width,
                passable=bool(p.kind == FREE and q.kind == FREE and width > robot_width + margin),
                cost=float(cost),
                transition=False,
            )
    for a, b in partitions.transitions():
        if g.has_edge(a, b):
            g.edges[a, b]["transition"] = True
    return g


def shortest_path(graph: nx.Graph, start_partition: int, target_partition: int) -> list[int]:
    """Partition ids from start to target over passable edges (least ``cost``).

    Raises networkx.NetworkXNoPath when the target cannot be reached.
    """
    sub = graph.edge_subgraph((a, b) for a, b, ok in graph.edges(data="passable") if ok)
    sub = nx.Graph(sub)
    sub.add_nodes_from([start_partition, target_partition])
    return nx.shortest_path(sub, start_partition, target_partition, weight="cost")


def waypoints(
    graph: nx.Graph,
    path: list[int],
    start: tuple[float, float] | None = None,
    goal: tuple[float, float] | None = None,
) -> np.ndarray:
    """Axis-parallel waypoints (K, 2) along ``path`` through the midpoints of the shared
    boundaries, from ``start`` (default: centre of the first partition) to ``goal``
    (default: centre of the last). Each crossing is approached perpendicular to its
    boundary, first aligning along the boundary inside the current (convex) partition."""
    cur = np.array(start if start is not None else graph.nodes[path[0]]["centre"], dtype=float)
    out = [cur.copy()]
    vertical = True
    for a, b in zip(path[:-1], path[1:]):
        (x0, y0), (x1, y1) = graph.edges[a, b]["boundary"]
        mid = np.array([0.5 * (x0 + x1), 0.5 * (y0 + y1)])
        vertical = abs(x0 - x1) < 1e-12
        turn = np.array([cur[0], mid[1]]) if vertical else np.array([mid[0], cur[1]])
        out.extend([turn, mid])
        cur = mid
    end = np.array(goal if goal is not None else graph.nodes[path[-1]]["centre"], dtype=float)
    out.extend([np.array([end[0], cur[1]]) if vertical else np.array([cur[0], end[1]]), end])
    pts = np.array(out)
    keep = np.r_[True, np.any(np.abs(np.diff(pts, axis=0)) > 1e-12, axis=1)]
    return pts[keep]
