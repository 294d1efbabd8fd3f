"""Compiled raycasting against wall segments held in a uniform grid, plus moving robots.

The grid (1 m cells for plain worlds, finer for dense maps: `auto_cell`) stores, per cell,
the segments whose bounding box overlaps it (CSR layout). A ray walks the cells it crosses
(Amanatides-Woo) and stops as soon as its nearest hit lies before the current cell's exit,
so the cost is flat in the number of walls.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np


@dataclass(frozen=True)
class SegmentGrid:
    """Uniform grid of segments: `cell_start[c]:cell_start[c+1]` index `cell_items`."""

    segments: np.ndarray  # (W, 4) float64
    origin: np.ndarray  # (2,) lower-left corner (m)
    cell: float  # cell size (m)
    shape: tuple[int, int]  # (nx, ny)
    cell_start: np.ndarray  # (nx*ny + 1,) int64
    cell_items: np.ndarray  # (M,) int64
    lengths: np.ndarray  # (W,) float64 segment lengths (m), `segment_lengths`

    @classmethod
    def build(
        cls, segments: np.ndarray, cell: float | None = None, margin: float = 0.5
    ) -> SegmentGrid:
        """Index (W, 4) segments x0, y0, x1, y1 (m) in cells of `cell` metres (None:
        `auto_cell`)."""
        segs = np.ascontiguousarray(segments, dtype=np.float64)
        if cell is None:
            cell = auto_cell(segs)
        lo = np.minimum(segs[:, :2], segs[:, 2:]).min(0) - margin
        hi = np.maximum(segs[:, :2], segs[:, 2:]).max(0) + margin
        nx, ny = (int(v) for v in np.ceil((hi - lo) / cell))
        c0 = np.floor((np.minimum(segs[:, :2], segs[:, 2:]) - lo) / cell).astype(np.int64)
        c1 = np.floor((np.maximum(segs[:, :2], segs[:, 2:]) - lo) / cell).astype(np.int64)
        # every cell of each segment's bounding box, row by row (vectorised over segments)
        wide = c1[:, 0] - c0[:, 0] + 1
        count = wide * (c1[:, 1] - c0[:, 1] + 1)
        items_arr = np.repeat(np.arange(len(segs), dtype=np.int64), count)
        first = np.cumsum(count) - count
        offset = np.arange(int(count.sum()), dtype=np.int64) - np.repeat(first, count)
        w = wide[items_arr]
        cells_arr = (c0[items_arr, 1] + offset // w) * nx + c0[items_arr, 0] + offset % w
        order = np.argsort(cells_arr, kind="stable")
        counts = np.bincount(cells_arr, minlength=nx * ny)
        start = np.zeros(nx * ny + 1, dtype=np.int64)
        np.cumsum(counts, out=start[1:])
        return cls(
            segs,
            lo.astype(np.float64),
            float(cell),
            (nx, ny),
            start,
            items_arr[order],
            segment_lengths(segs),
        )


#: Segments per occupied cell that `auto_cell` aims at, and its cell size bounds (m).
TARGET_DENSITY = 3.0
MIN_CELL, MAX_CELL = 0.25, 1.0


def auto_cell(segments: np.ndarray) -> float:
    """Grid cell size (m) for (W, 4) segments: 1 m for plain worlds, finer for dense maps.

    A ray tests every segment of each cell it crosses, so dense maps (occupancy-grid maps
    turned into thousands of short wall pieces: ~20 per 1 m cell) get smaller cells, which
    cost more cell steps; the size aims at `TARGET_DENSITY` segments per occupied cell,
    within [MIN_CELL, MAX_CELL]. Hits do not depend on the cell size.
    """
    if len(segments) == 0:
        return MAX_CELL
    mid = np.floor((segments[:, :2] + segments[:, 2:]) / 2.0).astype(np.int64)
    occupied = len(np.unique(mid[:, 0] * 1_000_003 + mid[:, 1]))
    density = len(segments) / occupied
    return float(np.clip(MAX_CELL * np.sqrt(TARGET_DENSITY / density), MIN_CELL, MAX_CELL))


@numba.njit(cache=True, inline="always")
def _ray_param(ox, oy, dx, dy, x0, y0, x1, y1):
    """Ray parameter t (m along the unit ray) of its hit with a segment; inf if none."""
    ex = x1 - x0
    ey = y1 - y0
    denom = dx * ey - dy * ex
    if abs(denom) < 1e-12:
        return math.inf
    px = x0 - ox
    py = y0 - oy
    t = (px * ey - py * ex) / denom
    s = (px * dy - py * dx) / denom
    if t < 0.0 or s < 0.0 or s > 1.0:
        return math.inf
    return t


@numba.njit(cache=True, inline="always")
def _incidence(dx, dy, x0, y0, x1, y1):
    """|cos| of the angle between a unit ray and a segment's normal (computed for the
    nearest hit only: it needs a square root)."""
    ex = x1 - x0
    ey = y1 - y0
    return abs(dx * ey - dy * ex) / math.sqrt(ex * ex + ey * ey)


@numba.njit(cache=True)
def segment_lengths(segs):
    """Lengths (W,) (m) of segments (W, 4), as `_incidence` computes them (bit for bit)."""
    out = np.empty(segs.shape[0])
    for j in range(segs.shape[0]):
        ex = segs[j, 2] - segs[j, 0]
        ey = segs[j, 3] - segs[j, 1]
        out[j] = math.sqrt(ex * ex + ey * ey)
    return out


@numba.njit(cache=True, inline="always")
def segment_incidence(dx, dy, segs, lengths, j):
    """`_incidence` of unit ray (dx, dy) on segment j, with its length from `lengths`
    (`segment_lengths`): the same value, without the square root."""
    ex = segs[j, 2] - segs[j, 0]
    ey = segs[j, 3] - segs[j, 1]
    return abs(dx * ey - dy * ex) / lengths[j]


@numba.njit(cache=True, inline="always")
def cast_ray(ox, oy, fx, fy, dx, dy, max_range, segs, cell, nx, ny, cell_start, cell_items):
    """Nearest hit (t, segment index) of a unit ray from (ox, oy) (m) against the grid's
    segments; (inf, -1) if none. (fx, fy) is the origin in cell units, ``(ox - gx0) /
    cell`` and ``(oy - gy0) / cell`` (shared by the rays of a cone); the hit's incidence is
    `segment_incidence`, computed by the caller where it needs it."""
    best_t = math.inf
    best_j = -1
    ix = int(math.floor(fx))
    iy = int(math.floor(fy))
    step_x = 1 if dx > 0 else -1
    step_y = 1 if dy > 0 else -1
    if dx != 0.0:
        next_x = ((ix + (1 if dx > 0 else 0)) - fx) * cell / dx
        delta_x = cell / abs(dx)
    else:
        next_x = math.inf
        delta_x = math.inf
    if dy != 0.0:
        next_y = ((iy + (1 if dy > 0 else 0)) - fy) * cell / dy
        delta_y = cell / abs(dy)
    else:
        next_y = math.inf
        delta_y = math.inf
    while True:
        if 0 <= ix < nx and 0 <= iy < ny:
            c = iy * nx + ix
            for k in range(cell_start[c], cell_start[c + 1]):
                j = cell_items[k]
                t = _ray_param(ox, oy, dx, dy, segs[j, 0], segs[j, 1], segs[j, 2], segs[j, 3])
                if t < best_t:
                    best_t = t
                    best_j = j
        t_exit = min(next_x, next_y)
        if best_t <= t_exit or t_exit > max_range:
            break
        if next_x < next_y:
            ix += step_x
            next_x += delta_x
        else:
            iy += step_y
            next_y += delta_y
        if (ix < 0 and step_x < 0) or (ix >= nx and step_x > 0):
            break
        if (iy < 0 and step_y < 0) or (iy >= ny and step_y > 0):
            break
    return best_t, best_j


@numba.njit(cache=True)
def robot_corners(poses, footprint):
    """World corners (N, M, 2) of every robot's footprint polygon (M, 2) at poses (N, 3)."""
    n, m = poses.shape[0], footprint.shape[0]
    out = np.empty((n, m, 2))
    for r in range(n):
        c = math.cos(poses[r, 2])
        s = math.sin(poses[r, 2])
        for k in range(m):
            out[r, k, 0] = poses[r, 0] + c * footprint[k, 0] - s * footprint[k, 1]
            out[r, k, 1] = poses[r, 1] + s * footprint[k, 0] + c * footprint[k, 1]
    return out


@numba.njit(cache=True, inline="always")
def cast_ray_robots(ox, oy, dx, dy, poses, corners, candidates, count, bound, reach):
    """Nearest hit (t, robot, edge) nearer than `bound` (m) of a unit ray against the
    footprints (`corners` from `robot_corners`) of the robots ``candidates[:count]`` (in
    increasing index order, from `cone_candidates`); (inf, -1, 0) if none (the hit's
    incidence is `robot_incidence`).

    `reach` (m) bounds every footprint corner's distance from its robot's centre (with a
    margin for rounding): a robot whose centre lies farther than it from the ray, or whose
    nearest possible hit lies beyond the nearest hit so far, is skipped untested. The hit
    is the one the robots' nearest edge gives against any bound (ties: the first robot and
    edge), so ``t < bound`` tells whether a robot blocks a wall hit at `bound`."""
    best_t = bound
    best_r, best_k = -1, 0
    m = corners.shape[1]
    for i in range(count):
        r = candidates[i]
        # cheap reject: distance from the ray to the robot centre, and along the ray
        rx = poses[r, 0] - ox
        ry = poses[r, 1] - oy
        along = rx * dx + ry * dy
        if along < -reach or along - reach > best_t or abs(rx * dy - ry * dx) > reach:
            continue
        for k in range(m):
            q = (k + 1) % m
            ax, ay = corners[r, k, 0], corners[r, k, 1]
            t = _ray_param(ox, oy, dx, dy, ax, ay, corners[r, q, 0], corners[r, q, 1])
            if t < best_t:
                best_t = t
                best_r, best_k = r, k
    if best_r < 0:
        return math.inf, -1, 0
    return best_t, best_r, best_k


@numba.njit(cache=True, inline="always")
def robot_incidence(dx, dy, corners, r, k):
    """`_incidence` of unit ray (dx, dy) on edge k (corner k to k + 1) of robot r's
    footprint (`corners` from `robot_corners`)."""
    q = (k + 1) % corners.shape[1]
    c = corners
    return _incidence(dx, dy, c[r, k, 0], c[r, k, 1], c[r, q, 0], c[r, q, 1])


#: Slack on `cone_spread`'s cosine and sine, far above their rounding.
SPREAD_SLACK = 1e-9


@numba.njit(cache=True)
def cone_spread(offsets):
    """Bounds for the rays of a cone, `offsets` (K,) (rad) from its axis: the least cosine
    and the largest |sine| of those angles, loosened by `SPREAD_SLACK` (`cone_candidates`)."""
    spread = 0.0
    for a in offsets:
        spread = max(spread, abs(a))
    least_cos = math.cos(spread) if spread < math.pi else -1.0
    most_sin = math.sin(spread) if spread < math.pi / 2 else 1.0
    return least_cos - SPREAD_SLACK, most_sin + SPREAD_SLACK


@numba.njit(cache=True, inline="always")
def cone_candidates(ox, oy, ux, uy, poses, skip, spread_cos, spread_sin, reach, out):
    """Write into `out` the robots (rows of poses (N, 3), other than `skip`, increasing)
    that a ray of a cone may hit; return their count.

    The cone's rays leave (ox, oy) (m) within the spread (`cone_spread`) of its axis
    (ux, uy), a unit vector (to within rounding: `reach`'s margin covers it). A robot
    centre at (p, q) along and across the axis is off every ray by at least
    |q| cos - |p| sin, and behind every ray's origin by at least -(p cos + |q| sin) when
    p < 0: beyond `reach` (m), no ray can meet its footprint."""
    count = 0
    for r in range(poses.shape[0]):
        if r == skip:
            continue
        vx = poses[r, 0] - ox
        vy = poses[r, 1] - oy
        p = vx * ux + vy * uy
        q = abs(vx * uy - vy * ux)
        if q * spread_cos - abs(p) * spread_sin > reach:
            continue
        if p < 0.0 and p * spread_cos + q * spread_sin < -reach:
            continue
        out[count] = r
        count += 1
    return count


#: Margin (m) added to a footprint's radius for `cast_ray_robots`' reject tests: far above
#: the rounding of the ray and corner arithmetic (1e-15 m at these distances).
REACH_MARGIN = 1e-6


@numba.njit(cache=True)
def footprint_reach(footprint):
    """Largest distance (m) of a footprint polygon's (M, 2) corners from its centre, plus
    `REACH_MARGIN`: the `reach` of `cast_ray_robots`."""
    reach = 0.0
    for k in range(footprint.shape[0]):
        reach = max(reach, math.sqrt(footprint[k, 0] ** 2 + footprint[k, 1] ** 2))
    return reach + REACH_MARGIN
