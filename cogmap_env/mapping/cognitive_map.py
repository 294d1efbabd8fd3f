"""One robot's cognitive map (the paper's section 2): local grid -> edges -> corners ->
partitions -> topological graph, from sonar ranges and the odometry pose estimate only.

Each :meth:`CognitiveMap.update` (one 100 ms step) integrates the scan into the local grid
and copies its confident cells into the edge-point memory (cheap, compiled). Every
``fit_every`` steps, and whenever a result is asked for, the edge points are turned into
lines, corners, the corner graph and the partitions. Everything is in the robot's odometry
frame; partitions live in the frame rectified by the map's dominant orientation.
"""

from __future__ import annotations

import math
from pathlib import Path

import networkx as nx
import numpy as np

from cogmap_env.mapping.corners import CornerMap, corner_graph_from_points, extract_corner_map
from cogmap_env.mapping.edge_points import EdgePointMap
from cogmap_env.mapping.line_fitting import Rectifier
from cogmap_env.mapping.local_grid import LocalGrid
from cogmap_env.mapping.partitions import FREE, Partitions, outline_rectangles
from cogmap_env.mapping.sensor_models import CellModel, nearest_cone_cell_model
from cogmap_env.mapping.topological_graph import build_graph
from cogmap_env.robot import SONAR_POSES

__all__ = ["CognitiveMap", "corner_graph_from_points", "named_sensor_model"]

#: Names of the local grid's sensor models (:func:`named_sensor_model`).
SENSOR_MODELS = ("network", "cone", "solid_network")


def named_sensor_model(name: str) -> CellModel:
    """The local-grid sensor model called ``name``: "network" (the paper's neural
    interpretation trained for the local grid, `sensor_network.load_grid_network`), "cone"
    (:func:`nearest_cone_cell_model`) or "solid_network" (the first shipped network,
    `sensor_network.load_default`, kept for comparison)."""
    from cogmap_env.mapping.sensor_network import load_default, load_grid_network

    if name == "cone":
        return nearest_cone_cell_model
    if name == "network":
        return load_grid_network()
    if name == "solid_network":
        return load_default()
    raise ValueError(f"unknown sensor model {name!r}; choose one of {SENSOR_MODELS}")


class CognitiveMap:
    """The cognitive map of one robot.

    ``sensor_model``: inverse sonar model of the local grid (a callable or a name of
    :data:`SENSOR_MODELS`; default "cone", `nearest_cone_cell_model`: the network's maps
    merged wrongly once in 200 benchmark pairs, README);
    ``epsilon``: cells with P(occupied) > 1 - epsilon are edge points; ``p_clear``: local
    cells below it erase edge points; ``fit_every``: steps between line/corner/partition
    rebuilds; ``min_hits``: observations an edge point needs; ``line_resolution``: raster
    (m) of the line search.
    """

    def __init__(
        self,
        sensor_model: CellModel | str = "cone",
        epsilon: float = 0.05,
        p_clear: float = 0.15,
        fit_every: int = 50,
        min_hits: float = 2.0,
        line_resolution: float = 0.1,
        edge_resolution: float = 0.05,
        trail_spacing: float = 0.1,
    ) -> None:
        if isinstance(sensor_model, str):
            sensor_model = named_sensor_model(sensor_model)
        self.grid = LocalGrid(sensor_model)
        self.edges = EdgePointMap(edge_resolution)
        self.rectifier = Rectifier()
        self.epsilon = epsilon
        self.p_clear = p_clear
        self._l_occ = math.log((1 - epsilon) / epsilon)
        self._l_free = math.log(p_clear / (1 - p_clear))
        self.fit_every = fit_every
        self.min_hits = min_hits
        self.line_resolution = line_resolution
        self.trail_spacing = trail_spacing
        self.steps = 0
        self._trail = [np.zeros(2)]
        self._trail_arr: np.ndarray | None = None
        self._map: CornerMap | None = None
        self._built_version = -1
        self.partitions: Partitions | None = None
        self._obstacles: list[tuple[float, ...]] = []
        self._outlines: list[np.ndarray] = []
        self._here: int | None = None

    @property
    def theta(self) -> float:
        """Dominant orientation (rad) of the map, 0 until the first reliable line."""
        return self.rectifier.theta or 0.0

    @property
    def trail(self) -> np.ndarray:
        """(K, 2) odometry positions visited, spaced ``trail_spacing`` apart (free space)."""
        if self._trail_arr is None or len(self._trail_arr) != len(self._trail):
            self._trail_arr = np.array(self._trail)
        return self._trail_arr

    def update(self, ranges: np.ndarray, odom_pose: np.ndarray) -> None:
        """Integrate one scan: ``ranges`` (16,) m in robot.SONAR_POSES order, taken at the
        odometry estimate ``odom_pose`` (x, y, theta)."""
        pose = np.asarray(odom_pose, dtype=np.float64)
        g = self.grid
        g.update(ranges, pose)
        self.edges.integrate(g.cells_world(), g.logodds.reshape(-1), self._l_occ, self._l_free)
        self.edges.clear_beams(pose, SONAR_POSES, ranges)
        xy = pose[:2]
        last = self._trail[-1]
        if math.hypot(xy[0] - last[0], xy[1] - last[1]) >= self.trail_spacing:
            self._trail.append(xy.copy())
        self.steps += 1
        if self.steps % self.fit_every == 0:
            self._rebuild()
        if self.partitions is not None:
            self._track(xy)

    def _rectified(self, xy: np.ndarray) -> np.ndarray:
        c, s = np.cos(self.theta), np.sin(self.theta)
        xy = np.atleast_2d(xy)
        return np.column_stack([c * xy[:, 0] + s * xy[:, 1], -s * xy[:, 0] + c * xy[:, 1]])

    def _track(self, xy: np.ndarray) -> None:
        c, s = math.cos(self.theta), math.sin(self.theta)
        here = self.partitions.locate(c * xy[0] + s * xy[1], -s * xy[0] + c * xy[1])
        if here is not None and self._here is not None and here != self._here:
            self.partitions.record_transition(self._here, here)
        self._here = here

    def add_obstacle_outline(self, outline: np.ndarray) -> None:
        """Add an obstacle known by its outline (K, 2) m in the odometry frame (the boundary
        of an obstacle the robot went round): its inside becomes obstacle partitions
        (:func:`~cogmap_env.mapping.partitions.outline_rectangles`), whatever its shape and
        whether or not its corners were all found."""
        outline = np.asarray(outline, dtype=float).reshape(-1, 2)
        if len(outline) >= 3:
            self._outlines.append(outline.copy())
            self._built_version = -1

    @property
    def obstacle_outlines(self) -> list[np.ndarray]:
        """The outlines given to :meth:`add_obstacle_outline` (odometry frame)."""
        return list(self._outlines)

    def _rebuild(self) -> None:
        if self._built_version == self.edges.version and self._map is not None:
            return
        self._built_version = self.edges.version
        pts, w = self.edges.points(self.min_hits)
        self._map = extract_corner_map(
            pts, self.line_resolution, w, free_points=self.trail, rectifier=self.rectifier
        )
        self._update_partitions(pts)

    def _update_partitions(self, pts: np.ndarray) -> None:
        allp = np.vstack([pts, self.trail]) if len(pts) else self.trail
        q = self._rectified(allp)
        r = self.line_resolution
        lo = np.floor(q.min(axis=0) / r - 1) * r
        hi = np.ceil(q.max(axis=0) / r + 1) * r
        bounds = (lo[0], lo[1], hi[0], hi[1])
        outlined = [r for o in self._outlines for r in outline_rectangles(self._rectified(o))]
        cornered = self._map.obstacle_rectangles(self.theta)
        obstacles = [tuple(np.round(o, 3)) for o in outlined + cornered]
        old = self.partitions
        if (
            old is None
            or old.bounds != tuple(float(v) for v in bounds)
            or (obstacles[: len(self._obstacles)] != self._obstacles)
        ):
            self.partitions = Partitions(bounds)
            if old is not None:
                self.partitions.transition_points = old.transition_points
            todo = obstacles
        else:
            todo = obstacles[len(self._obstacles) :]
        for o in todo:
            self.partitions.add_obstacle(o)
        self._obstacles = obstacles
        c, s = math.cos(self.theta), math.sin(self.theta)
        x, y = self._trail[-1]
        self._here = self.partitions.locate(c * x + s * y, -s * x + c * y)

    @property
    def last_corner_map(self) -> CornerMap | None:
        """The corner map of the last periodic rebuild (possibly a few steps stale; None
        before the first), without triggering a rebuild."""
        return self._map

    def corner_map(self) -> CornerMap:
        """Lines, corners and boundaries of the current map (rebuilt if stale)."""
        self._rebuild()
        return self._map

    def corner_graph(self) -> nx.Graph:
        """The corner graph in the odometry frame (format: see corners module docstring)."""
        return self.corner_map().graph

    def topological_graph(self) -> nx.Graph:
        """The partitions' topological graph (topological_graph.build_graph)."""
        self._rebuild()
        return build_graph(self.partitions)

    def to_graphml(self, path: str | Path) -> None:
        """Write the corner graph to GraphML (``pos`` becomes float attrs ``x``, ``y``)."""
        g = nx.Graph(theta=float(self.corner_graph().graph["theta"]))
        for n, d in self.corner_graph().nodes(data=True):
            g.add_node(n, x=d["pos"][0], y=d["pos"][1], kind=d["kind"], obstacle=d["obstacle"])
        g.add_edges_from(self.corner_graph().edges(data=True))
        nx.write_graphml(g, str(path))

    def draw(self, ax) -> None:
        """Draw edge points, lines, corners, partitions and trail on a matplotlib ``ax``."""
        cmap = self.corner_map()
        pts, _ = self.edges.points(self.min_hits)
        if self.partitions is not None:
            c, s = np.cos(self.theta), np.sin(self.theta)
            rot = np.array([[c, -s], [s, c]])
            for p in self.partitions.parts.values():
                x0, y0, x1, y1 = p.rect
                box = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1], [x0, y0]]) @ rot.T
                free = p.kind == FREE
                ax.fill(box[:, 0], box[:, 1], color="0.95" if free else "0.7", zorder=0)
                ax.plot(box[:, 0], box[:, 1], color="0.6", lw=0.5, zorder=1)
        if len(pts):
            ax.scatter(pts[:, 0], pts[:, 1], s=2, color="k", zorder=2)
        for ln in cmap.lines:
            e = ln.endpoints
            ax.plot(e[:, 0], e[:, 1], color="tab:blue", lw=2, zorder=3)
        for kind, colour in (("convex", "tab:red"), ("concave", "tab:green")):
            q = np.array([c.pos for c in cmap.corners if c.kind == kind]).reshape(-1, 2)
            ax.scatter(q[:, 0], q[:, 1], s=40, color=colour, label=kind, zorder=4)
        tr = self.trail
        ax.plot(tr[:, 0], tr[:, 1], color="tab:orange", lw=1, zorder=2)
        ax.set_aspect("equal")
