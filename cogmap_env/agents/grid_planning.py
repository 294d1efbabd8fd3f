"""Grid planning helpers for the frontier agent: cropping, traversal costs, Dijkstra, frontiers.

All arrays are [iy, ix] like `cogmap_env.occupancy`; cells are given as (ix, iy) pairs.
Distances from `distance_field` are in cells weighted by the traversal cost (multiply by the
resolution for metres).
"""

from __future__ import annotations

import heapq
import math

import numba
import numpy as np
from scipy import ndimage

from cogmap_env.occupancy import FREE_LABEL, OCCUPIED_LABEL, UNKNOWN_LABEL, OccupancyGrid

_EIGHT = np.ones((3, 3), dtype=bool)
_DY = np.array([-1, -1, -1, 0, 0, 1, 1, 1], dtype=np.int64)
_DX = np.array([-1, 0, 1, -1, 1, -1, 0, 1], dtype=np.int64)
_STEP = np.array(
    [math.sqrt(2.0), 1.0, math.sqrt(2.0), 1.0, 1.0, math.sqrt(2.0), 1.0, math.sqrt(2.0)]
)


def crop_known(grid: OccupancyGrid, margin: int = 2) -> OccupancyGrid:
    """A fixed grid (a view, no copy) of the bounding box of `grid`'s touched cells plus `margin`.

    Growable grids carry large untouched borders; planning on the crop is much cheaper.
    """
    L = grid.logodds
    rows = np.flatnonzero(L.any(axis=1))
    if rows.size == 0:
        return grid
    cols = np.flatnonzero(L.any(axis=0))
    ny, nx = L.shape
    y0, y1 = max(int(rows[0]) - margin, 0), min(int(rows[-1]) + margin + 1, ny)
    x0, x1 = max(int(cols[0]) - margin, 0), min(int(cols[-1]) + margin + 1, nx)
    res = grid.resolution
    out = OccupancyGrid((1, 1), (grid.origin[0] + x0 * res, grid.origin[1] + y0 * res), res, False)
    out.logodds = L[y0:y1, x0:x1]
    out.frame = grid.frame
    return out


def fill_gaps(labels: np.ndarray) -> np.ndarray:
    """Labels with thin unknown slivers inside free space (sonar cone gaps) relabelled free.

    Unknown cells that a 3x3 morphological closing of the free region covers become free.
    """
    free = labels == FREE_LABEL
    closed = ndimage.binary_closing(free, structure=_EIGHT)
    out = labels.copy()
    out[closed & (labels == UNKNOWN_LABEL)] = FREE_LABEL
    return out


def traversal_cost(
    labels: np.ndarray,
    resolution: float,
    lethal_radius: float,
    soft_radius: float,
    soft_penalty: float = 4.0,
    lethal_penalty: float = 20.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Per-cell cost of entering a cell (float64, inf = impassable) and the lethal mask.

    Only free cells are passable. A free cell whose centre is within `lethal_radius` (m) of an
    occupied cell is lethal (the robot would touch it): it costs 1 + `lethal_penalty` and
    `distance_field` enters it only from another lethal cell (to escape after starting
    there). Free cells within `soft_radius` cost up to 1 + `soft_penalty`, linearly.
    """
    occupied = labels == OCCUPIED_LABEL
    if occupied.any():
        clearance = ndimage.distance_transform_edt(~occupied) * resolution
    else:
        clearance = np.full(labels.shape, np.inf)
    span = max(soft_radius - lethal_radius, 1e-6)
    cost = 1.0 + soft_penalty * np.clip((soft_radius - clearance) / span, 0.0, 1.0)
    lethal = clearance <= lethal_radius
    cost[lethal] = 1.0 + lethal_penalty
    cost[labels != FREE_LABEL] = np.inf
    return cost, lethal


@numba.njit(cache=True)
def _dijkstra(cost, lethal, sy, sx, dist, parent, dys, dxs, steps):
    ny, nx = cost.shape
    dist[sy, sx] = 0.0
    heap = [(0.0, sy * nx + sx)]
    while len(heap) > 0:
        d, k = heapq.heappop(heap)
        y = k // nx
        x = k - y * nx
        if d > dist[y, x]:
            continue
        inside = lethal[y, x] or (y == sy and x == sx)
        for m in range(8):
            yy = y + dys[m]
            xx = x + dxs[m]
            if yy < 0 or yy >= ny or xx < 0 or xx >= nx:
                continue
            c = cost[yy, xx]
            if c == np.inf or (lethal[yy, xx] and not inside):
                continue
            nd = d + steps[m] * c
            if nd < dist[yy, xx]:
                dist[yy, xx] = nd
                parent[yy, xx] = k
                heapq.heappush(heap, (nd, yy * nx + xx))


def distance_field(
    cost: np.ndarray, lethal: np.ndarray, start: tuple[int, int]
) -> tuple[np.ndarray, np.ndarray]:
    """Dijkstra from cell `start` (ix, iy) over 8 neighbours: (dist, parent).

    `dist` (float64 [iy, ix], inf where unreachable) is in cost-weighted cells; `parent` holds
    each reached cell's predecessor as a flat index (-1 for the start and unreached cells).
    The start cell may itself be impassable (the robot stands where the map is wrong).
    """
    dist = np.full(cost.shape, np.inf)
    parent = np.full(cost.shape, -1, dtype=np.int64)
    sx, sy = int(start[0]), int(start[1])
    ny, nx = cost.shape
    if 0 <= sx < nx and 0 <= sy < ny:
        _dijkstra(cost, lethal, sy, sx, dist, parent, _DY, _DX, _STEP)
    return dist, parent


def extract_path(parent: np.ndarray, goal: tuple[int, int]) -> np.ndarray:
    """Cells (K, 2) as (ix, iy) from the start to `goal` (ix, iy) along `parent` pointers."""
    nx = parent.shape[1]
    flat = parent.ravel()
    k = int(goal[1]) * nx + int(goal[0])
    chain = [k]
    while flat[k] >= 0:
        k = int(flat[k])
        chain.append(k)
    chain.reverse()
    cells = np.asarray(chain, dtype=np.int64)
    return np.column_stack([cells % nx, cells // nx])


def frontier_cells(labels: np.ndarray) -> np.ndarray:
    """Boolean [iy, ix]: free cells with an unknown 4-neighbour (cells off the grid are unknown)."""
    unknown = np.pad(labels == UNKNOWN_LABEL, 1, constant_values=True)
    near = unknown[:-2, 1:-1] | unknown[2:, 1:-1] | unknown[1:-1, :-2] | unknown[1:-1, 2:]
    return (labels == FREE_LABEL) & near


def frontier_clusters(frontier: np.ndarray, min_size: int) -> tuple[np.ndarray, np.ndarray]:
    """8-connected clusters of frontier cells with at least `min_size` cells.

    Returns (cells (M, 2) as (ix, iy), cluster index (M,) in 0..C-1), cells ordered by cluster.
    """
    labelled, n = ndimage.label(frontier, structure=_EIGHT)
    if n == 0:
        return np.zeros((0, 2), np.int64), np.zeros(0, np.int64)
    sizes = np.bincount(labelled.ravel(), minlength=n + 1)
    keep = sizes >= min_size
    keep[0] = False
    iy, ix = np.nonzero(keep[labelled])
    lab = labelled[iy, ix]
    remap = np.cumsum(keep) - 1
    order = np.argsort(remap[lab], kind="stable")
    return np.column_stack([ix, iy])[order], remap[lab][order]
