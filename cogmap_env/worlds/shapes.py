"""Shapes of a world's solids as plain arrays (m): validation of the schema's lists and
polygons, point-in-polygon tests and the outline of a union of rectangles
(`cogmap_env.worlds.world.World` uses them)."""

from __future__ import annotations

from typing import Any

import numpy as np

from cogmap_env.worlds.limits import (
    MAX_COORDINATE,
    MAX_POLYGON_VERTICES,
    MIN_THICKNESS,
    WorldError,
)


def as_array(
    value: Any, shape_tail: tuple[int, ...], what: str, source: str, limit: int | None = None
) -> np.ndarray:
    """`value` as a float array (n, *shape_tail) of finite numbers within MAX_COORDINATE;
    WorldError naming `what` otherwise (also when it has more than `limit` rows)."""
    if value is None:
        value = []
    if isinstance(value, str | bytes | dict | set) or not hasattr(value, "__len__"):
        raise WorldError(
            f"{source}: '{what}' must be a list, got {type(value).__name__} {value!r:.60}"
        )
    if limit is not None and len(value) > limit:
        raise WorldError(f"{source}: '{what}' has {len(value)} entries, over the limit of {limit}")
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError, OverflowError, RecursionError):
        raise WorldError(
            f"{source}: '{what}' must be a list of "
            f"{shape_tail[0] if shape_tail else ''}{'-number lists' if shape_tail else 'numbers'}"
            f" of the same length, got {value!r:.80}"
        ) from None
    if arr.size == 0:
        return np.zeros((0, *shape_tail))
    if arr.ndim != 1 + len(shape_tail) or arr.shape[1:] != shape_tail:
        form = f"{shape_tail[0]}-number lists" if shape_tail else "numbers"
        raise WorldError(f"{source}: '{what}' must be a list of {form}, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise WorldError(f"{source}: '{what}' holds NaN or infinite values")
    if np.abs(arr).max() > MAX_COORDINATE:
        raise WorldError(
            f"{source}: '{what}' holds a coordinate beyond +/-{MAX_COORDINATE:g} m (the limit)"
        )
    return arr


def points_in_polygon(px: np.ndarray, py: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Even-odd test of points (px, py) against a polygon (M, 2)."""
    inside = np.zeros(px.shape, dtype=bool)
    x0, y0 = poly[-1]
    for x1, y1 in poly:
        crosses = (y1 > py) != (y0 > py)
        with np.errstate(divide="ignore", invalid="ignore"):
            xs = (x0 - x1) * (py - y1) / (y0 - y1) + x1
        inside ^= crosses & (px < xs)
        x0, y0 = x1, y1
    return inside


def axis_outline(lines: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Boundary intervals (L, 3) c, a0, a1 of edges on lines `lines` (K,), edges (K, 3):
    a0, a1, side (+1: solid on the positive side of the line, -1: on the negative side).

    A point is on the boundary when exactly one side is solid. All lines are swept at once:
    every edge adds +1 at a0 and -1 at a1 to its side's cover count over the sorted
    (line, a) break points, so the cost is O(K log K) however many edges share a line.
    """
    if len(lines) == 0:
        return np.zeros((0, 3))
    c = np.concatenate([lines, lines])
    a = np.concatenate([edges[:, 0], edges[:, 1]])
    pts, inverse = np.unique(np.column_stack([c, a]), axis=0, return_inverse=True)
    inverse = inverse.reshape(-1)
    k = len(lines)
    delta = np.concatenate([np.ones(k), -np.ones(k)])
    positive = np.concatenate([edges[:, 2] > 0, edges[:, 2] > 0])
    pos = np.cumsum(np.bincount(inverse[positive], delta[positive], minlength=len(pts)))
    neg = np.cumsum(np.bincount(inverse[~positive], delta[~positive], minlength=len(pts)))
    pos, neg = pos[:-1] > 0.5, neg[:-1] > 0.5  # interval m runs from pts[m] to pts[m + 1]
    same_line = pts[:-1, 0] == pts[1:, 0]
    side = np.where(same_line & pos & ~neg, 1, np.where(same_line & neg & ~pos, -1, 0))
    if not side.any():
        return np.zeros((0, 3))
    # runs of equal non-zero side on one line (intervals on a line are contiguous)
    prev = np.concatenate([[0], side[:-1]])
    prev_same = np.concatenate([[False], same_line[:-1]])
    starts = np.flatnonzero((side != 0) & ~((prev == side) & prev_same))
    nxt = np.concatenate([side[1:], [0]])
    next_same = np.concatenate([same_line[1:], [False]])
    ends = np.flatnonzero((side != 0) & ~((nxt == side) & next_same))
    return np.column_stack([pts[starts, 0], pts[starts, 1], pts[ends + 1, 1]])


def rectangle_outline(rects: np.ndarray, decimals: int = 4) -> np.ndarray:
    """Segments (W, 4) of the outline of a union of axis-aligned rectangles (K, 4).

    Edges on the same line are swept together, so shared edges between touching rectangles
    vanish. Overlapping rectangles may leave inner edges, which are harmless for rays.
    Coordinates are rounded to `decimals` first, so that nearly equal lines count as one.
    """
    r = np.round(rects, decimals)
    n = len(r)
    sides = np.concatenate([np.ones(n), -np.ones(n)])
    # horizontal lines y = const: edges along x; vertical lines x = const: edges along y
    h = axis_outline(
        np.concatenate([r[:, 1], r[:, 3]]),
        np.column_stack([np.tile(r[:, 0], 2), np.tile(r[:, 2], 2), sides]),
    )
    v = axis_outline(
        np.concatenate([r[:, 0], r[:, 2]]),
        np.column_stack([np.tile(r[:, 1], 2), np.tile(r[:, 3], 2), sides]),
    )
    return np.vstack(
        [
            np.column_stack([h[:, 1], h[:, 0], h[:, 2], h[:, 0]]),
            np.column_stack([v[:, 0], v[:, 1], v[:, 0], v[:, 2]]),
        ]
    ).reshape(-1, 4)


def polygon_area(poly: np.ndarray) -> float:
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def orientation_signs(p: np.ndarray, q: np.ndarray, r: np.ndarray, tol: float) -> np.ndarray:
    """Sign (-1, 0, 1) of the cross product (q - p) x (r - p), zero within `tol`."""
    cross = (q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1]) - (q[..., 1] - p[..., 1]) * (
        r[..., 0] - p[..., 0]
    )
    return np.where(np.abs(cross) <= tol, 0, np.sign(cross))


def self_intersecting(poly: np.ndarray) -> bool:
    """Whether a closed polygon (M, 2) (no repeated consecutive vertices) is not simple:
    two non-adjacent edges touch, or two adjacent edges fold back onto each other."""
    n = len(poly)
    a, b = poly, np.roll(poly, -1, axis=0)
    scale = float(np.ptp(poly, axis=0).max())
    tol = 1e-12 * scale * scale
    d = b - a
    nxt = np.roll(d, -1, axis=0)
    cross = d[:, 0] * nxt[:, 1] - d[:, 1] * nxt[:, 0]
    dot = (d * nxt).sum(1)
    if np.any((np.abs(cross) <= tol) & (dot < 0)):
        return True
    if n <= 3:
        return False
    ai, bi, aj, bj = a[:, None], b[:, None], a[None, :], b[None, :]
    o1 = orientation_signs(ai, bi, aj, tol)
    o2 = orientation_signs(ai, bi, bj, tol)
    o3 = orientation_signs(aj, bj, ai, tol)
    o4 = orientation_signs(aj, bj, bi, tol)
    crossing = (o1 * o2 <= 0) & (o3 * o4 <= 0)
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    boxes = np.all(
        (np.maximum(lo[:, None], lo[None, :]) <= np.minimum(hi[:, None], hi[None, :]) + tol), -1
    )
    hit = np.where((o1 == 0) & (o2 == 0), boxes, crossing & boxes)
    i, j = np.triu_indices(n, 2)
    keep = ~((i == 0) & (j == n - 1))
    return bool(hit[i[keep], j[keep]].any())


def clean_polygon(
    value: Any, what: str, source: str, bounds: tuple[float, float, float, float]
) -> np.ndarray:
    """A validated polygon (M, 2), counter-clockwise, without repeated vertices."""
    arr = as_array(value, (2,), what, source, MAX_POLYGON_VERTICES)
    if len(arr):
        arr = arr[np.any(arr != np.roll(arr, 1, axis=0), axis=1)]  # repeated vertices
    if len(arr) < 3:
        raise WorldError(f"{source}: {what} needs at least 3 distinct vertices")
    if self_intersecting(arr):
        raise WorldError(f"{source}: {what} is self-intersecting: a polygon must be simple")
    area = polygon_area(arr)
    perimeter = float(np.sum(np.hypot(*(np.roll(arr, -1, 0) - arr).T)))
    if abs(area) <= 1e-12 or 2.0 * abs(area) / perimeter < MIN_THICKNESS / 2 - 1e-9:
        raise WorldError(f"{source}: {what} is thinner than {MIN_THICKNESS} m (or has no area)")
    if area < 0:  # clockwise: Pymunk and the outline want counter-clockwise
        arr = arr[::-1].copy()
    xmin, ymin, xmax, ymax = bounds
    lo, hi = arr.min(0), arr.max(0)
    if hi[0] <= xmin or lo[0] >= xmax or hi[1] <= ymin or lo[1] >= ymax:
        raise WorldError(f"{source}: {what} lies entirely outside bounds {list(bounds)}")
    return arr
