"""What a merge consumes (:class:`MergeInput`) and returns (:class:`MergeResult`).

A corner graph is a ``networkx.Graph``: int nodes with ``pos`` (x, y) in metres in the robot's
own frame, ``kind`` ("convex" or "concave", seen from free space) and ``obstacle`` (id of the
boundary the corner lies on); edges join consecutive corners of one boundary, attr ``length``
(m); ``graph.graph["theta"]`` is the map's dominant orientation (rad), absent when unknown.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import networkx as nx
import numpy as np

from cogmap_env.merging.geometry import Transform

#: Label codes of a map's label raster (the metric grids' convention).
FREE_LABEL, OCCUPIED_LABEL = 0, 1


@dataclass
class MergeInput:
    """One robot's map for merging; every coordinate in metres in that robot's frame.

    ``occupied`` (K, 2) and ``free`` (F, 2) are the centres of occupied and free grid cells of
    size ``resolution`` (m). ``free`` is optional but makes verification much stronger.
    ``source`` is "grid" for a sonar occupancy grid (see :func:`grid_merge_input`) and
    "cognitive_map" for the paper agent's map (:func:`cognitive_map_merge_input`): merging two
    of a kind uses the thresholds calibrated on real maps of that kind
    (``merge.GRID_OPTIONS``, ``merge.COGNITIVE_MAP_OPTIONS``). ``trail`` (T, 2), optional, is
    the path the robot's centre drove (m): floor known for certain, so another map's wall on
    it contradicts a transform more strongly than a wall on floor the sonar saw.
    """

    corner_graph: nx.Graph
    occupied: np.ndarray
    free: np.ndarray | None = None
    resolution: float = 0.1
    source: str = "points"
    trail: np.ndarray | None = None

    def __post_init__(self) -> None:
        self.occupied = np.asarray(self.occupied, dtype=float).reshape(-1, 2)
        if self.free is not None:
            self.free = np.asarray(self.free, dtype=float).reshape(-1, 2)
        self.resolution = float(self.resolution)
        if self.trail is not None:
            self.trail = np.asarray(self.trail, dtype=float).reshape(-1, 2)


@dataclass
class MergeResult:
    """The outcome of merging map B into map A.

    ``transform`` (x, y, theta) takes B's frame into A's (None when no hypothesis was found);
    ``matches`` lists corresponding corners (node_a, node_b); ``score`` is the confidence used
    to join many robots (agreeing overlap cells times the acceptance index); ``overlap`` is the
    share of the smaller map's known cells that the other map also knows; ``acceptance_index``
    is agr / (agr + dis) over that overlap (Birk & Carpin). ``accepted`` False means "no merge",
    ``reason`` says why.
    """

    transform: Transform | None
    matches: list[tuple[int, int]] = field(default_factory=list)
    score: float = 0.0
    accepted: bool = False
    reason: str = ""
    overlap: float = 0.0
    acceptance_index: float = 0.0
    details: dict = field(default_factory=dict)


def points_from_labels(
    labels: np.ndarray,
    origin: tuple[float, float],
    resolution: float,
    occupied_values: tuple[int, ...] = (1,),
    free_values: tuple[int, ...] = (0,),
) -> tuple[np.ndarray, np.ndarray]:
    """Centres (m) of the occupied and free cells of a label raster indexed [iy, ix]."""
    labels = np.asarray(labels)

    def centres(mask: np.ndarray) -> np.ndarray:
        iy, ix = np.nonzero(mask)
        return np.column_stack(
            [origin[0] + (ix + 0.5) * resolution, origin[1] + (iy + 0.5) * resolution]
        )

    return centres(np.isin(labels, occupied_values)), centres(np.isin(labels, free_values))


def grid_input_from_points(
    occupied: np.ndarray,
    free: np.ndarray,
    resolution: float,
    corners: bool = False,
    max_typing_points: int = 20000,
) -> MergeInput:
    """A sonar grid's occupied / free cell centres as a merge input (``source="grid"``).

    With ``corners`` the corner graph is the cognitive-map builder's
    (``corner_graph_from_points``, its corners typed with at most ``max_typing_points``
    evenly subsampled free cells; ~0.15 s for a room); without (the default) it holds no
    corners, only the grid's dominant orientation (``geometry.dominant_orientation``), and
    the merge searches the images (grid corners are rounded arcs: they rarely match).
    """
    from cogmap_env.merging.geometry import dominant_orientation

    occupied = np.asarray(occupied, dtype=float).reshape(-1, 2)
    free = np.asarray(free, dtype=float).reshape(-1, 2)
    if corners:
        from cogmap_env.mapping.corners import corner_graph_from_points

        typing = free[:: max(1, int(np.ceil(len(free) / max_typing_points)))]
        graph = corner_graph_from_points(occupied, resolution, free_points=typing)
    else:
        theta = dominant_orientation(occupied)
        graph = nx.Graph() if theta is None else nx.Graph(theta=theta)
    return MergeInput(graph, occupied, free, resolution, source="grid")


def grid_merge_input(grid: object, corners: bool = False) -> MergeInput:
    """A robot's :class:`~cogmap_env.metric.occupancy.OccupancyGrid` as a merge input: its labels'
    occupied and free cells (:func:`grid_input_from_points`)."""
    return grid_input_from_points(
        grid.occupied_points(), grid.free_points(), grid.resolution, corners
    )


def cognitive_map_merge_input(cmap: object) -> MergeInput:
    """The paper agent's CognitiveMap as a merge input: its corner graph, its edge points
    (occupied) and the floor its local grid saw (free: cells of ``line_resolution`` holding
    a cell seen confidently free, and the trail's cells)."""
    res = cmap.line_resolution
    occupied, _ = cmap.edges.points(cmap.min_hits)
    seen = cmap.edges.free_points(res)
    cells = np.unique(np.floor(np.vstack([seen, cmap.trail]) / res).astype(np.int64), axis=0)
    free = (cells + 0.5) * res
    return MergeInput(
        cmap.corner_graph(), occupied, free, res, source="cognitive_map", trail=cmap.trail
    )


def as_merge_input(obj: object) -> MergeInput:
    """Adapt a map object to a :class:`MergeInput` by duck typing.

    Accepted: a ``MergeInput``; a dict with its field names; an occupancy grid (``logodds``,
    ``occupied_points()``, ``free_points()``: :func:`grid_merge_input`); a CognitiveMap
    (``corner_graph()``, ``edges``, ``trail``: :func:`cognitive_map_merge_input`); an object
    with ``corner_graph()`` and ``occupied_points()`` methods (and optionally ``free_points()``
    and a ``resolution`` attribute); an object with ``labels()`` plus ``origin``,
    ``resolution`` and ``corner_graph()`` (an occupancy grid carrying its corners). The label
    values used are ``obj.OCCUPIED_VALUES`` / ``obj.FREE_VALUES`` when present, else 1 / 0;
    or a pair ``(corners, grid)``: ``corners`` a corner graph or an object with
    ``corner_graph()`` (CognitiveMap), ``grid`` an object with ``occupied_points()``,
    ``free_points()`` and ``resolution`` (OccupancyGrid) in the same frame.
    """
    if isinstance(obj, MergeInput):
        return obj
    if isinstance(obj, dict):
        return MergeInput(**obj)
    if isinstance(obj, tuple) and len(obj) == 2:
        corners, grid = obj
        graph = corners if isinstance(corners, nx.Graph) else corners.corner_graph()
        free = grid.free_points() if hasattr(grid, "free_points") else None
        source = "grid" if hasattr(grid, "logodds") else "points"
        res = getattr(grid, "resolution", 0.1)
        return MergeInput(graph, grid.occupied_points(), free, res, source)
    if hasattr(obj, "corner_graph") and hasattr(obj, "edges") and hasattr(obj, "trail"):
        return cognitive_map_merge_input(obj)
    is_grid = hasattr(obj, "logodds") and hasattr(obj, "free_points")
    if is_grid and hasattr(obj, "occupied_points") and not hasattr(obj, "corner_graph"):
        return grid_merge_input(obj)
    resolution = float(getattr(obj, "resolution", 0.1))
    if hasattr(obj, "corner_graph") and hasattr(obj, "occupied_points"):
        free = obj.free_points() if hasattr(obj, "free_points") else None
        return MergeInput(obj.corner_graph(), obj.occupied_points(), free, resolution)
    if hasattr(obj, "labels") and hasattr(obj, "corner_graph"):
        # A map with a label raster in the metric grids' convention (-1 unknown, 0 free,
        # 1 occupied; cogmap_env.metric.occupancy.labels_of).
        occupied, free = points_from_labels(
            obj.labels(), tuple(obj.origin), resolution, (OCCUPIED_LABEL,), (FREE_LABEL,)
        )
        return MergeInput(obj.corner_graph(), occupied, free, resolution)
    raise TypeError(
        f"cannot merge a {type(obj).__name__}: need a MergeInput, or corner_graph() with "
        "occupied_points() or labels()"
    )
