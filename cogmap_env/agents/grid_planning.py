"""Grid planning helpers for the frontier agent: cropping, traversal costs, Dijkstra, frontiers.

All arrays are [iy, ix] like `cogmap_env.metric.occupancy`; cells are given as (ix, iy) pairs.
Distances from `distance_field` are in cells weighted by the traversal cost (multiply by the
resolution for metres).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from cogmap_env.metric.occupancy import FREE_LABEL, OCCUPIED_LABEL, UNKNOWN_LABEL, OccupancyGrid

_DY = np.array([-1, -1, -1, 0, 0, 1, 1, 1], dtype=np.int64)
_DX = np.array([-1, 0, 1, -1, 1, -1, 0, 1], dtype=np.int64)
_STEP = np.array(
    [math.sqrt(2.0), 1.0, math.sqrt(2.0), 1.0, 1.0, math.sqrt(2.0), 1.0, math.sqrt(2.0)]
)


def crop_known(grid: OccupancyGrid, margin: int = 2) -> OccupancyGrid:
    """A fixed grid (a view, no copy) of the bounding box of `grid`'s labelled cells + `margin`.

    Growable grids carry large unknown borders; planning on the crop is much cheaper.
    """
    labelled = grid.labels() != UNKNOWN_LABEL
    rows = np.flatnonzero(labelled.any(axis=1))
    if rows.size == 0:
        return grid
    cols = np.flatnonzero(labelled.any(axis=0))
    L = grid.logodds
    ny, nx = L.shape
    y0, y1 = max(int(rows[0]) - margin, 0), min(int(rows[-1]) + margin + 1, ny)
    x0, x1 = max(int(cols[0]) - margin, 0), min(int(cols[-1]) + margin + 1, nx)
    res = grid.resolution
    out = OccupancyGrid((1, 1), (grid.origin[0] + x0 * res, grid.origin[1] + y0 * res), res, False)
    out.logodds = L[y0:y1, x0:x1]
    out.frame = grid.frame
    return out


@numba.njit(cache=True)
def _fill_gaps(labels, out):
    ny, nx = labels.shape
    for iy in range(ny):
        for ix in range(nx):
            v = labels[iy, ix]
            out[iy, ix] = v
            if v != UNKNOWN_LABEL or iy == 0 or ix == 0 or iy == ny - 1 or ix == nx - 1:
                continue
            for m in range(4):
                dy, dx = _DY[m], _DX[m]
                if (
                    labels[iy + dy, ix + dx] == FREE_LABEL
                    and labels[iy - dy, ix - dx] == FREE_LABEL
                ):
                    out[iy, ix] = FREE_LABEL
                    break


def fill_gaps(labels: np.ndarray) -> np.ndarray:
    """Labels with one-cell unknown slivers inside free space (sonar cone gaps) made free.

    An unknown cell becomes free when both cells on opposite sides of it (left-right,
    up-down or a diagonal pair) are free.
    """
    out = np.empty_like(labels)
    _fill_gaps(labels, out)
    return out


@numba.njit(cache=True)
def _costs(labels, lethal_cells, soft_cells, soft_penalty, lethal_penalty, cost, lethal):
    ny, nx = labels.shape
    clear = np.full((ny, nx), np.inf)  # chamfer (1, sqrt 2) distance to occupied, in cells
    for iy in range(ny):
        for ix in range(nx):
            if labels[iy, ix] == OCCUPIED_LABEL:
                clear[iy, ix] = 0.0
    for sweep in range(2):
        for j in range(ny):
            iy = j if sweep == 0 else ny - 1 - j
            for i in range(nx):
                ix = i if sweep == 0 else nx - 1 - i
                best = clear[iy, ix]
                for m in range(4):  # the neighbours already visited in this sweep
                    k = m if sweep == 0 else 7 - m
                    yy, xx = iy + _DY[k], ix + _DX[k]
                    if 0 <= yy < ny and 0 <= xx < nx:
                        best = min(best, clear[yy, xx] + _STEP[k])
                clear[iy, ix] = best
    span = max(soft_cells - lethal_cells, 1e-6)
    for iy in range(ny):
        for ix in range(nx):
            d = clear[iy, ix]
            lethal[iy, ix] = d <= lethal_cells
            if labels[iy, ix] != FREE_LABEL:
                cost[iy, ix] = np.inf
            elif d <= lethal_cells:
                cost[iy, ix] = 1.0 + lethal_penalty
            else:
                cost[iy, ix] = 1.0 + soft_penalty * min(max((soft_cells - d) / span, 0.0), 1.0)


def traversal_cost(
    labels: np.ndarray,
    resolution: float,
    lethal_radius: float,
    soft_radius: float,
    soft_penalty: float = 4.0,
    lethal_penalty: float = 20.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Per-cell cost of entering a cell (float64, inf = impassable) and the lethal mask.

    Only free cells are passable. A free cell whose centre is within `lethal_radius` (m,
    chamfer distance) of an occupied cell's centre is lethal (the robot would touch it): it
    costs 1 + `lethal_penalty`, and `distance_field` enters it only to escape from where the
    robot stands. Free cells within `soft_radius` cost up to 1 + `soft_penalty`, linearly.
    """
    lethal_cells, soft_cells = lethal_radius / resolution, soft_radius / resolution
    cost = np.empty(labels.shape)
    lethal = np.empty(labels.shape, dtype=np.bool_)
    _costs(labels, lethal_cells, soft_cells, soft_penalty, lethal_penalty, cost, lethal)
    return cost, lethal


#: Dial's algorithm works on integer edge weights: a cell cost c and a step of 1 or sqrt 2
#: cells weigh round(c * _COST_SCALE) * (_ORTHO or _DIAG).
_COST_SCALE = 4
_ORTHO, _DIAG = 5, 7
_UNREACHED = np.iinfo(np.int64).max


@numba.njit(cache=True)
def _dial(cost, lethal, sy, sx, escape, dist, parent):
    """Dijkstra with a circular bucket queue (Dial's algorithm) on integer edge weights."""
    ny, nx = cost.shape
    n = ny * nx
    max_cost = 1
    weight = np.zeros(n, dtype=np.int64)  # 0: impassable
    for iy in range(ny):
        for ix in range(nx):
            c = cost[iy, ix]
            if c != np.inf:
                w = int(c * _COST_SCALE + 0.5)
                weight[iy * nx + ix] = w
                max_cost = max(max_cost, w)
    n_buckets = max_cost * _DIAG + 1
    head = np.full(n_buckets, -1, dtype=np.int64)
    node = np.empty(8 * n + 1, dtype=np.int64)
    after = np.empty(8 * n + 1, dtype=np.int64)
    df = dist.ravel()
    pf = parent.ravel()
    start = sy * nx + sx
    df[start] = 0
    node[0], after[0], head[0] = start, -1, 0
    used, pending, now = 1, 1, 0
    while pending > 0:
        bucket = now % n_buckets
        e = head[bucket]
        if e < 0:
            now += 1
            continue
        head[bucket] = after[e]
        pending -= 1
        k = node[e]
        if df[k] != now:  # stale entry: k was reached by a shorter path since
            continue
        y = k // nx
        x = k - y * nx
        inside = lethal[y, x] or k == start
        for m in range(8):
            yy = y + _DY[m]
            xx = x + _DX[m]
            if yy < 0 or yy >= ny or xx < 0 or xx >= nx:
                continue
            q = yy * nx + xx
            w = weight[q]
            if w == 0:
                continue
            if lethal[yy, xx] and not (
                inside and abs(yy - sy) <= escape and abs(xx - sx) <= escape
            ):
                continue
            nd = now + w * (_ORTHO if _DY[m] == 0 or _DX[m] == 0 else _DIAG)
            if nd < df[q]:
                df[q] = nd
                pf[q] = k
                b = nd % n_buckets
                node[used], after[used], head[b] = q, head[b], used
                used += 1
                pending += 1


def distance_field(
    cost: np.ndarray, lethal: np.ndarray, start: tuple[int, int], escape: int = 5
) -> tuple[np.ndarray, np.ndarray]:
    """Shortest paths from cell `start` (ix, iy) over 8 neighbours: (dist, parent).

    `dist` (float64 [iy, ix], inf where unreachable) is in cost-weighted cells (costs rounded
    to 1/4, diagonal steps weigh 1.4); `parent` holds each reached cell's predecessor as a
    flat index (-1 for the start and unreached cells). The start cell may itself be
    impassable (the robot stands where the map is wrong). Lethal cells are entered only
    from the start or another lethal cell, within `escape` cells (Chebyshev) of the start:
    paths may leave a lethal zone the robot stands in, never cross one elsewhere.
    """
    steps = np.full(cost.shape, _UNREACHED, dtype=np.int64)
    parent = np.full(cost.shape, -1, dtype=np.int64)
    sx, sy = int(start[0]), int(start[1])
    ny, nx = cost.shape
    if 0 <= sx < nx and 0 <= sy < ny:
        _dial(cost, lethal, sy, sx, int(escape), steps, parent)
    dist = np.where(steps == _UNREACHED, np.inf, steps / float(_COST_SCALE * _ORTHO))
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


@numba.njit(cache=True)
def _frontiers(labels, min_size):
    ny, nx = labels.shape
    is_frontier = np.zeros((ny, nx), dtype=np.bool_)
    for iy in range(ny):
        for ix in range(nx):
            if labels[iy, ix] != FREE_LABEL:
                continue
            for m in (1, 3, 4, 6):  # the 4-neighbours; off the grid counts as unknown
                yy, xx = iy + _DY[m], ix + _DX[m]
                if yy < 0 or yy >= ny or xx < 0 or xx >= nx or labels[yy, xx] == UNKNOWN_LABEL:
                    is_frontier[iy, ix] = True
                    break
    seen = np.zeros((ny, nx), dtype=np.bool_)
    cells = np.empty((ny * nx, 2), dtype=np.int64)
    cluster = np.empty(ny * nx, dtype=np.int64)
    n_out = 0
    n_clusters = 0
    for iy in range(ny):
        for ix in range(nx):
            if not is_frontier[iy, ix] or seen[iy, ix]:
                continue
            seen[iy, ix] = True
            first = n_out
            cells[n_out, 0], cells[n_out, 1] = ix, iy
            n_out += 1
            head = first
            while head < n_out:  # breadth-first flood fill, the queue is cells[first:n_out]
                x, y = cells[head, 0], cells[head, 1]
                head += 1
                for m in range(8):
                    yy, xx = y + _DY[m], x + _DX[m]
                    if 0 <= yy < ny and 0 <= xx < nx and is_frontier[yy, xx] and not seen[yy, xx]:
                        seen[yy, xx] = True
                        cells[n_out, 0], cells[n_out, 1] = xx, yy
                        n_out += 1
            if n_out - first < min_size:
                n_out = first
            else:
                cluster[first:n_out] = n_clusters
                n_clusters += 1
    return cells[:n_out].copy(), cluster[:n_out].copy()


def frontier_clusters(labels: np.ndarray, min_size: int) -> tuple[np.ndarray, np.ndarray]:
    """Frontier cells (free with an unknown 4-neighbour; off-grid counts as unknown) in
    8-connected clusters of at least `min_size` cells.

    Returns (cells (M, 2) as (ix, iy), cluster index (M,) in 0..C-1), cells ordered by cluster.
    """
    return _frontiers(labels, int(min_size))
