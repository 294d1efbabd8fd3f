"""Variable-resolution partitions of the rectified map (paper section 2.3).

The bounds start as one free rectangle. Adding a rectangular obstacle (known by its
corners) splits each free partition it overlaps: every obstacle corner is connected to the
closest perpendicular edge of that partition, which leaves the obstacle plus up to four
free rectangles. Adjacent partitions of the same kind then merge when their union is a
rectangle. Only the partitions an obstacle overlaps change. Transitions the robot made
between partitions are remembered as pairs of places, so they survive later splits.

Rectangles are (x0, y0, x1, y1) in metres, x0 < x1, y0 < y1, in the rectified frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

FREE = "free"
OBSTACLE = "obstacle"
_EPS = 1e-9

Rect = tuple[float, float, float, float]


@dataclass(frozen=True)
class Partition:
    """One rectangle ``rect`` of kind ``FREE`` or ``OBSTACLE`` with a stable ``id``."""

    id: int
    rect: Rect
    kind: str

    @property
    def area(self) -> float:
        x0, y0, x1, y1 = self.rect
        return (x1 - x0) * (y1 - y0)

    @property
    def centre(self) -> tuple[float, float]:
        x0, y0, x1, y1 = self.rect
        return (0.5 * (x0 + x1), 0.5 * (y0 + y1))


def shared_boundary(a: Rect, b: Rect) -> tuple[tuple[float, float], tuple[float, float]] | None:
    """Segment ((x, y), (x, y)) along which rectangles ``a`` and ``b`` touch with positive
    length, or None."""
    ax0, ay0, ax1, ay1 = a
    bx0, by0, bx1, by1 = b
    for x in (ax1,) if abs(ax1 - bx0) < _EPS else (ax0,) if abs(ax0 - bx1) < _EPS else ():
        lo, hi = max(ay0, by0), min(ay1, by1)
        if hi - lo > _EPS:
            return ((x, lo), (x, hi))
    for y in (ay1,) if abs(ay1 - by0) < _EPS else (ay0,) if abs(ay0 - by1) < _EPS else ():
        lo, hi = max(ax0, bx0), min(ax1, bx1)
        if hi - lo > _EPS:
            return ((lo, y), (hi, y))
    return None


def split_around(part: Rect, obstacle: Rect) -> list[Rect]:
    """Free rectangles of ``part`` minus ``obstacle`` (already clipped to ``part``): each
    obstacle corner joins the closest perpendicular edge of ``part``, so each corner block
    goes to the side strip its cut leaves it on."""
    X0, Y0, X1, Y1 = part
    a0, b0, a1, b1 = obstacle
    left, right, bottom, top = a0 - X0, X1 - a1, b0 - Y0, Y1 - b1
    bl_h = left <= bottom  # horizontal cut: block joins the bottom strip
    br_h = right <= bottom
    tl_h = left <= top
    tr_h = right <= top
    pieces = [
        (X0 if bl_h else a0, Y0, X1 if br_h else a1, b0),  # bottom
        (X0 if tl_h else a0, b1, X1 if tr_h else a1, Y1),  # top
        (X0, b0 if bl_h else Y0, a0, b1 if tl_h else Y1),  # left
        (a1, b0 if br_h else Y0, X1, b1 if tr_h else Y1),  # right
    ]
    return [r for r in pieces if r[2] - r[0] > _EPS and r[3] - r[1] > _EPS]


def _union(a: Rect, b: Rect) -> Rect | None:
    same_y = abs(a[1] - b[1]) < _EPS and abs(a[3] - b[3]) < _EPS
    same_x = abs(a[0] - b[0]) < _EPS and abs(a[2] - b[2]) < _EPS
    if same_y and (abs(a[2] - b[0]) < _EPS or abs(b[2] - a[0]) < _EPS):
        return (min(a[0], b[0]), a[1], max(a[2], b[2]), a[3])
    if same_x and (abs(a[3] - b[1]) < _EPS or abs(b[3] - a[1]) < _EPS):
        return (a[0], min(a[1], b[1]), a[2], max(a[3], b[3]))
    return None


def outline_rectangles(
    outline: np.ndarray,
    resolution: float = 0.1,
    margin: float = 0.1,
    min_fill: float = 0.8,
    min_side: float = 0.2,
) -> list[Rect]:
    """Rectangles covering the inside of a closed ``outline`` (K, 2) (e.g. the boundary of
    an obstacle the robot went round), in the outline's own (rectified) frame.

    The inside is rasterised at ``resolution`` (cell centres in the polygon). When it fills
    at least ``min_fill`` of its bounding box (a box seen through odometry noise) that box is
    the obstacle; otherwise each row's runs become strips and strips with the same ends on
    consecutive rows merge (an L gives two rectangles). Rectangles grow by ``margin`` (m: the
    boundary is the followed path moved in by the follow distance, rounded at corners);
    those thinner than ``min_side`` (m) are dropped."""
    from cogmap_env.mapping.corners import points_in_polygon

    poly = np.asarray(outline, dtype=float).reshape(-1, 2)
    if len(poly) < 3:
        return []
    lo = np.floor(poly.min(axis=0) / resolution) * resolution
    hi = np.ceil(poly.max(axis=0) / resolution) * resolution
    nx, ny = np.maximum(np.round((hi - lo) / resolution).astype(int), 1)
    xs = lo[0] + (np.arange(nx) + 0.5) * resolution
    ys = lo[1] + (np.arange(ny) + 0.5) * resolution
    gx, gy = np.meshgrid(xs, ys)
    inside = points_in_polygon(poly, np.column_stack([gx.ravel(), gy.ravel()])).reshape(ny, nx)
    if not inside.any():
        return []
    out: list[Rect] = []

    def add(x0: float, y0: float, x1: float, y1: float) -> None:
        if x1 - x0 >= min_side - _EPS and y1 - y0 >= min_side - _EPS:
            out.append(
                (float(x0 - margin), float(y0 - margin), float(x1 + margin), float(y1 + margin))
            )

    if inside.mean() >= min_fill:
        iy, ix = np.nonzero(inside)
        add(*(lo + np.array([ix.min(), iy.min()]) * resolution),
            *(lo + np.array([ix.max() + 1, iy.max() + 1]) * resolution))  # fmt: skip
        return out
    open_strips: dict[tuple[int, int], int] = {}  # (ix0, ix1) -> first row
    for iy in range(ny + 1):
        runs = set()
        if iy < ny:
            row = np.concatenate([[False], inside[iy], [False]]).astype(np.int8)
            d = np.diff(row)
            runs = set(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist()))
        for key in sorted(open_strips):
            if key not in runs:
                row0 = open_strips.pop(key)
                add(lo[0] + key[0] * resolution, lo[1] + row0 * resolution,
                    lo[0] + key[1] * resolution, lo[1] + iy * resolution)  # fmt: skip
        for key in sorted(runs):
            open_strips.setdefault(key, iy)
    return out


class Partitions:
    """The partition set of a map with bounds ``bounds`` (x0, y0, x1, y1)."""

    def __init__(self, bounds: Rect) -> None:
        self.bounds: Rect = tuple(float(v) for v in bounds)
        self.parts: dict[int, Partition] = {0: Partition(0, self.bounds, FREE)}
        self._next = 1
        #: Remembered transitions as pairs of places (x, y) just either side of a boundary.
        self.transition_points: list[tuple[tuple[float, float], tuple[float, float]]] = []

    def _new(self, rect: Rect, kind: str) -> int:
        pid = self._next
        self._next += 1
        self.parts[pid] = Partition(pid, rect, kind)
        return pid

    def add_obstacle(self, rect: Rect) -> list[int]:
        """Insert an obstacle rectangle; returns the ids of the new partitions."""
        bx0, by0, bx1, by1 = self.bounds
        r = (max(rect[0], bx0), max(rect[1], by0), min(rect[2], bx1), min(rect[3], by1))
        if r[2] - r[0] <= _EPS or r[3] - r[1] <= _EPS:
            return []
        new = []
        for p in list(self.parts.values()):
            if p.kind != FREE:
                continue
            x0, y0, x1, y1 = p.rect
            clip = (max(x0, r[0]), max(y0, r[1]), min(x1, r[2]), min(y1, r[3]))
            if clip[2] - clip[0] <= _EPS or clip[3] - clip[1] <= _EPS:
                continue
            del self.parts[p.id]
            new.append(self._new(clip, OBSTACLE))
            new.extend(self._new(piece, FREE) for piece in split_around(p.rect, clip))
        return self._merge(new)

    def _merge(self, ids: list[int]) -> list[int]:
        pending = [i for i in ids if i in self.parts]
        out = set(pending)
        while pending:
            pid = pending.pop()
            if pid not in self.parts:
                continue
            p = self.parts[pid]
            for q in list(self.parts.values()):
                if q.id == pid or q.kind != p.kind:
                    continue
                u = _union(p.rect, q.rect)
                if u is not None:
                    del self.parts[pid], self.parts[q.id]
                    out.discard(pid)
                    out.discard(q.id)
                    nid = self._new(u, p.kind)
                    out.add(nid)
                    pending.append(nid)
                    break
        return sorted(i for i in out if i in self.parts)

    def rects(self) -> tuple[np.ndarray, np.ndarray, list[str]]:
        """Ids (N,), rectangles (N, 4) and kinds of all partitions."""
        ps = list(self.parts.values())
        return (
            np.array([p.id for p in ps]),
            np.array([p.rect for p in ps]).reshape(-1, 4),
            [p.kind for p in ps],
        )

    def locate(self, x: float, y: float) -> int | None:
        """Id of the partition holding (x, y), or None outside the bounds."""
        for p in self.parts.values():
            x0, y0, x1, y1 = p.rect
            if x0 <= x < x1 and y0 <= y < y1:
                return p.id
        return None

    def record_transition(self, p_from: int, p_to: int) -> None:
        """Remember that the robot crossed from partition ``p_from`` to ``p_to``.

        Kept as two places either side of the shared boundary's midpoint, up to 0.25 m deep
        (less in thin partitions), so that later re-cuts of the partitions keep it.
        """
        pf, pt = self.parts[p_from], self.parts[p_to]
        seg = shared_boundary(pf.rect, pt.rect)
        if seg is None:
            self.transition_points.append((pf.centre, pt.centre))
            return
        (sx0, sy0), (sx1, sy1) = seg
        m = np.array([0.5 * (sx0 + sx1), 0.5 * (sy0 + sy1)])
        axis = 0 if sx0 == sx1 else 1  # the boundary's normal axis
        sign = np.sign(pt.centre[axis] - pf.centre[axis])
        depth_f = 0.45 * (pf.rect[axis + 2] - pf.rect[axis])
        depth_t = 0.45 * (pt.rect[axis + 2] - pt.rect[axis])
        a, b = m.copy(), m.copy()
        a[axis] -= sign * min(0.25, depth_f)
        b[axis] += sign * min(0.25, depth_t)
        self.transition_points.append((tuple(a), tuple(b)))

    def transitions(self) -> set[tuple[int, int]]:
        """Remembered transitions as (from id, to id) of the current partitions."""
        out = set()
        for pa, pb in self.transition_points:
            a, b = self.locate(*pa), self.locate(*pb)
            if a is not None and b is not None and a != b:
                out.add((a, b))
        return out
