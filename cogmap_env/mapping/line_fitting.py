"""Obstacle edges (paper section 2.2): straight lines through occupied cells.

- :func:`fit_line`: chi-square straight-line fit by orthogonal regression (total least
  squares), so vertical walls fit as well as horizontal ones; a :class:`Line` keeps its
  weighted moments, so merging two lines is adding moments and refitting.
- :func:`merge_lines`: a new line joins a previous one when aligned (angle tolerance) and
  closer than ``dist`` (offset and gap).
- :class:`Rectifier`: the first reliable lines fix the map's dominant orientation; later
  lines snap to it (parallel or perpendicular) when within a tolerance.
- :func:`extract_lines`: straight runs of occupied cells along the rectified axes (segment
  growing on a raster, no Hough), each fitted by :func:`fit_line`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numba
import numpy as np
from scipy.spatial import cKDTree


def wrap_half(a: float) -> float:
    """Angle of an undirected line, wrapped to [-pi/2, pi/2)."""
    return (a + np.pi / 2) % np.pi - np.pi / 2


def wrap_quarter(a: float) -> float:
    """Angle modulo a right angle, wrapped to [-pi/4, pi/4)."""
    return (a + np.pi / 4) % (np.pi / 2) - np.pi / 4


@dataclass
class Line:
    """A fitted straight segment (metres, radians).

    ``moments`` = (W, Sx, Sy, Sxx, Sxy, Syy) of the weighted points; ``n`` point count;
    ``centre`` weighted centroid; ``angle`` direction in [-pi/2, pi/2); ``chi2`` sum of
    squared orthogonal residuals over ``sigma**2`` (weights normalised to mean 1); ``t0 <= t1``
    the extent of the
    points along the direction, measured from ``centre``.
    """

    moments: np.ndarray
    n: int
    centre: np.ndarray
    angle: float
    chi2: float
    t0: float
    t1: float
    sigma: float
    #: Unit direction (cos angle, sin angle) and left normal (-sin angle, cos angle).
    direction: np.ndarray = field(init=False, repr=False)
    normal: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        c, s = math.cos(self.angle), math.sin(self.angle)
        self.direction = np.array([c, s])
        self.normal = np.array([-s, c])
        # plain floats for the scalar helpers (numpy on 2-vectors costs microseconds a call)
        self._cx, self._cy = float(self.centre[0]), float(self.centre[1])
        self._ux, self._uy = c, s
        self._ends = (
            (self._cx + self.t0 * c, self._cy + self.t0 * s),
            (self._cx + self.t1 * c, self._cy + self.t1 * s),
        )

    @property
    def length(self) -> float:
        return self.t1 - self.t0

    @property
    def endpoints(self) -> np.ndarray:
        """(2, 2) end points (m)."""
        return np.array(self._ends)

    def offset(self, points: np.ndarray) -> np.ndarray:
        """Signed orthogonal distances (m) of ``points`` (K, 2) from the line."""
        return (np.atleast_2d(points) - self.centre) @ self.normal

    def along(self, points: np.ndarray) -> np.ndarray:
        """Positions (m) of ``points`` (K, 2) along the line, from ``centre``."""
        return (np.atleast_2d(points) - self.centre) @ self.direction

    def offset_of(self, x: float, y: float) -> float:
        """`offset` of one point (x, y) (m), in plain floats."""
        return (y - self._cy) * self._ux - (x - self._cx) * self._uy

    def along_of(self, x: float, y: float) -> float:
        """`along` of one point (x, y) (m), in plain floats."""
        return (x - self._cx) * self._ux + (y - self._cy) * self._uy


def _moments(points: np.ndarray, w: np.ndarray) -> np.ndarray:
    x, y = points[:, 0], points[:, 1]
    return np.array([w.sum(), w @ x, w @ y, w @ (x * x), w @ (x * y), w @ (y * y)])


def line_from_moments(
    m: np.ndarray,
    n: int,
    ends: np.ndarray,
    sigma: float = 0.03,
    angle: float | None = None,
) -> Line:
    """Line of the moments ``m``; TLS direction unless ``angle`` is imposed (a snapped line).

    ``ends`` (K, 2): points whose projections give the extent (the fitted points or the end
    points of merged lines).
    """
    w = m[0]
    c = m[1:3] / w
    cxx = m[3] / w - c[0] ** 2
    cxy = m[4] / w - c[0] * c[1]
    cyy = m[5] / w - c[1] ** 2
    if angle is None:
        angle = 0.5 * np.arctan2(2.0 * cxy, cxx - cyy)
    angle = wrap_half(angle)
    s, co = np.sin(angle), np.cos(angle)
    resid = max(0.0, s * s * cxx - 2 * s * co * cxy + co * co * cyy)
    t = (ends - c) @ np.array([co, s])
    chi2 = n * resid / sigma**2
    return Line(m, int(n), c, float(angle), float(chi2), t.min(), t.max(), sigma)


def fit_line(points: np.ndarray, weights: np.ndarray | None = None, sigma: float = 0.03) -> Line:
    """Orthogonal-regression (total least squares) fit of ``points`` (K, 2), K >= 2.

    ``weights`` per point (default 1); ``sigma`` (m) the point scatter used for chi2.
    """
    points = np.asarray(points, dtype=np.float64)
    w = np.ones(len(points)) if weights is None else np.asarray(weights, dtype=np.float64)
    return line_from_moments(_moments(points, w), len(points), points, sigma)


def merge_two(a: Line, b: Line, angle: float | None = None) -> Line:
    """The line refitted to the points of ``a`` and ``b`` together."""
    return line_from_moments(
        a.moments + b.moments, a.n + b.n, np.vstack([a.endpoints, b.endpoints]), a.sigma, angle
    )


def mergeable(a: Line, b: Line, angle_tol: float, dist: float) -> bool:
    """Aligned within ``angle_tol`` and closer than ``dist`` (orthogonal offset and end gap)."""
    if abs(wrap_half(a.angle - b.angle)) > angle_tol:
        return False
    (p, q), (r, t) = a._ends, b._ends
    if (
        max(abs(a.offset_of(*r)), abs(a.offset_of(*t))) > dist
        and max(abs(b.offset_of(*p)), abs(b.offset_of(*q))) > dist
    ):
        return False
    t0, t1 = a.along_of(*r), a.along_of(*t)
    gap = max(min(t0, t1) - a.t1, a.t0 - max(t0, t1), 0.0)
    return gap < dist


def merge_lines(
    lines: list[Line], angle_tol: float = np.deg2rad(5.0), dist: float = 0.25
) -> list[Line]:
    """Merge every pair of :func:`mergeable` lines until none is left; angles are kept
    when both lines share one (snapped lines stay snapped)."""
    lines = list(lines)
    changed = True
    while changed:
        changed = False
        for i in range(len(lines)):
            for j in range(i + 1, len(lines)):
                a, b = lines[i], lines[j]
                if mergeable(a, b, angle_tol, dist):
                    same = abs(wrap_half(a.angle - b.angle)) < 1e-9
                    lines[i] = merge_two(a, b, a.angle if same else None)
                    del lines[j]
                    changed = True
                    break
            if changed:
                break
    return lines


class Rectifier:
    """The map's dominant orientation ``theta`` (rad, in [-pi/4, pi/4)) and line snapping.

    While not ``frozen``, :meth:`observe` sets ``theta`` to the length-weighted mean
    (modulo pi/2) of the reliable lines it is shown (at least ``min_length`` long,
    ``min_points`` points, chi2 per point <= ``max_chi2``); it freezes once they total
    ``freeze_length`` metres: the first reliable lines fix the orientation. (10 m: lines fitted
    while a wall is still seen from one end only can be a few degrees off; 6 m froze a 2 x 2 m
    box's map at 3 deg in the env.) :meth:`snap` turns a line parallel or perpendicular to
    ``theta`` when within ``snap_tol``.
    """

    def __init__(
        self,
        snap_tol: float = np.deg2rad(10.0),
        min_length: float = 0.5,
        min_points: int = 6,
        max_chi2: float = 4.0,
        freeze_length: float = 10.0,
    ) -> None:
        self.snap_tol = snap_tol
        self.min_length = min_length
        self.min_points = min_points
        self.max_chi2 = max_chi2
        self.freeze_length = freeze_length
        self.theta: float | None = None
        self.frozen = False

    def reliable(self, line: Line) -> bool:
        return (
            line.length >= self.min_length
            and line.n >= self.min_points
            and line.chi2 <= self.max_chi2 * line.n
        )

    def observe(self, lines: list[Line]) -> float | None:
        """Update ``theta`` from the reliable ``lines`` unless frozen; returns ``theta``."""
        if not self.frozen:
            good = [ln for ln in lines if self.reliable(ln)]
            if good:
                lengths = [ln.length for ln in good]
                self.theta = quarter_mean([ln.angle for ln in good], lengths)
                self.frozen = sum(lengths) >= self.freeze_length
        return self.theta

    def fix(self, theta: float) -> None:
        """Freeze the orientation at ``theta`` (rad, taken modulo pi/2), measured by other
        means (e.g. the side sonar pairs along walls before odometry drifts)."""
        self.theta = wrap_quarter(theta)
        self.frozen = True

    def snap(self, line: Line) -> Line:
        """``line`` refitted along the nearest dominant axis when within ``snap_tol``."""
        if self.theta is None:
            return line
        a = wrap_quarter(line.angle - self.theta)
        if abs(a) >= self.snap_tol:
            return line
        return line_from_moments(line.moments, line.n, line.endpoints, line.sigma, line.angle - a)


def quarter_mean(angles, weights) -> float:
    """Weighted circular mean of angles modulo pi/2, in [-pi/4, pi/4)."""
    a = 4.0 * np.asarray(angles)
    w = np.asarray(weights, dtype=np.float64)
    return wrap_quarter(0.25 * np.arctan2(w @ np.sin(a), w @ np.cos(a)))


def dominant_orientation(points: np.ndarray, radius: float = 0.3) -> float:
    """Dominant wall orientation (rad, modulo pi/2) of ``points`` (K, 2) from neighbourhood
    PCA within ``radius`` (m), weighted by how line-like each neighbourhood is."""
    points = np.asarray(points, dtype=np.float64)
    if len(points) < 3:
        return 0.0
    tree = cKDTree(points)
    k = min(12, len(points))
    dist, idx = tree.query(points, k=k, distance_upper_bound=radius)
    valid = np.isfinite(dist)
    idx = np.where(valid, idx, 0)
    nb = points[idx] - points[:, None, :]
    nb = np.where(valid[..., None], nb, 0.0)
    cnt = valid.sum(axis=1)
    mx = nb.sum(axis=1) / cnt[:, None]
    cxx = (nb[..., 0] ** 2).sum(axis=1) / cnt - mx[:, 0] ** 2
    cyy = (nb[..., 1] ** 2).sum(axis=1) / cnt - mx[:, 1] ** 2
    cxy = (nb[..., 0] * nb[..., 1]).sum(axis=1) / cnt - mx[:, 0] * mx[:, 1]
    ang = 0.5 * np.arctan2(2 * cxy, cxx - cyy)
    tr = cxx + cyy
    lin = np.sqrt((cxx - cyy) ** 2 + 4 * cxy**2) / np.maximum(tr, 1e-12)
    w = np.where(cnt >= 3, lin, 0.0)
    if w.sum() == 0:
        return 0.0
    return quarter_mean(ang, w)


@numba.njit(cache=True)
def _row_runs(mask, max_gap, min_cells):
    """Runs of True along each row of ``mask`` allowing gaps of ``max_gap`` cells:
    (R, 3) rows of (row, first, last) with last - first + 1 >= min_cells."""
    out = []
    ny, nx = mask.shape
    for r in range(ny):
        start = -1
        last = -1
        for c in range(nx):
            if mask[r, c]:
                if start < 0:
                    start = c
                elif c - last - 1 > max_gap:
                    if last - start + 1 >= min_cells:
                        out.append((r, start, last))
                    start = c
                last = c
        if start >= 0 and last - start + 1 >= min_cells:
            out.append((r, start, last))
    res = np.empty((len(out), 3), dtype=np.int64)
    for i in range(len(out)):
        res[i, 0], res[i, 1], res[i, 2] = out[i]
    return res


def _bands(occ: np.ndarray, max_gap: int, min_cells: int) -> list[tuple[int, int, int, int]]:
    """Horizontal bands of ``occ`` [iy, ix]: (row0, row1, col0, col1) inclusive.

    Runs are searched on pairs of adjacent rows (so a wall that steps by one row stays one
    run); runs in adjacent rows that overlap join one band.
    """
    pair = occ.copy()
    pair[:-1] |= occ[1:]
    runs = _row_runs(pair, max_gap, min_cells)
    n = len(runs)
    parent = list(range(n))

    def find(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    by_row: dict[int, list[int]] = {}
    for i, r in enumerate(runs[:, 0]):
        by_row.setdefault(int(r), []).append(i)
    for i in range(n):
        for j in by_row.get(int(runs[i, 0]) + 1, []):
            if runs[i, 1] <= runs[j, 2] and runs[j, 1] <= runs[i, 2]:
                parent[find(i)] = find(j)
    groups: dict[int, list[int]] = {}
    for i in range(n):
        groups.setdefault(find(i), []).append(i)
    out = []
    for g in groups.values():
        rr = runs[g]
        out.append(
            (int(rr[:, 0].min()), int(rr[:, 0].max()) + 1, int(rr[:, 1].min()), int(rr[:, 2].max()))
        )
    return out


def _densest_strip(idx: np.ndarray, across: np.ndarray, w: np.ndarray, res: float) -> np.ndarray:
    """The points ``idx`` within 0.75 ``res`` of the heaviest two-cell strip of their
    ``across`` coordinate: the wall itself, without the ends of perpendicular walls and the
    scattered cells that a band's bounding box also holds."""
    v, wv = across[idx], w[idx]
    bins = np.floor((v - v.min()) / res).astype(np.int64)
    hist = np.bincount(bins, weights=wv)
    pair = hist + np.append(hist[1:], 0.0)
    k = int(np.argmax(pair))
    inside = (bins == k) | (bins == k + 1)
    centre = float(np.average(v[inside], weights=wv[inside]))
    return idx[np.abs(v - centre) <= 0.75 * res]


def extract_lines(
    points: np.ndarray,
    resolution: float,
    theta: float = 0.0,
    weights: np.ndarray | None = None,
    min_length: float = 0.3,
    max_gap: int = 1,
    sigma: float = 0.03,
) -> list[Line]:
    """Straight runs of ``points`` (K, 2) along the axes ``theta`` and ``theta + pi/2``.

    The points are rotated by ``-theta`` and rasterised at ``resolution`` (m); runs of at
    least ``min_length`` (m) with gaps of at most ``max_gap`` cells are grown along rows and
    columns, only on boundary cells (a filled obstacle contributes its outline; cells that
    continue across a run on both sides belong to a perpendicular wall); each run's densest
    strip across its direction (the wall, not the ends of walls joining it) is fitted by
    :func:`fit_line` (with up to two passes of outlier rejection) in the input frame.
    """
    points = np.asarray(points, dtype=np.float64)
    if len(points) < 2:
        return []
    w = np.ones(len(points)) if weights is None else np.asarray(weights, dtype=np.float64)
    c, s = np.cos(theta), np.sin(theta)
    q = np.column_stack([c * points[:, 0] + s * points[:, 1], -s * points[:, 0] + c * points[:, 1]])
    lo = q.min(axis=0) - 1.5 * resolution  # grid-aligned inputs land mid-cell
    ij = np.floor((q - lo) / resolution).astype(np.int64)
    nx, ny = ij.max(axis=0) + 2
    occ = np.zeros((ny, nx), dtype=bool)
    occ[ij[:, 1], ij[:, 0]] = True
    inner = occ.copy()
    inner[1:-1, 1:-1] = occ[1:-1, 1:-1] & occ[:-2, 1:-1] & occ[2:, 1:-1]
    inner[1:-1, 1:-1] &= occ[1:-1, :-2] & occ[1:-1, 2:]
    inner[0, :] = inner[-1, :] = inner[:, 0] = inner[:, -1] = False
    edge = occ & ~inner
    keep = edge[ij[:, 1], ij[:, 0]]
    min_cells = max(2, int(np.ceil(min_length / resolution - 1e-9)))
    lines = []
    for transposed in (False, True):
        grid = edge.T if transposed else edge
        a, b = (0, 1) if transposed else (1, 0)
        # cells continued on both sides across the run direction belong to a perpendicular
        # edge: a smeared wall (two or three cells thick) must not make runs across itself
        across = np.zeros_like(grid)
        across[1:-1] = grid[:-2] & grid[2:]
        for r0, r1, c0, c1 in _bands(grid & ~across, max_gap, min_cells):
            sel = keep & (ij[:, a] >= r0) & (ij[:, a] <= r1) & (ij[:, b] >= c0) & (ij[:, b] <= c1)
            if sel.sum() < 2:
                continue
            idx = _densest_strip(np.flatnonzero(sel), q[:, 1 - b], w, resolution)
            if len(idx) < 2:
                continue
            line = fit_line(points[idx], w[idx], sigma)
            for _ in range(2):
                off = np.abs(line.offset(points[idx]))
                ok = off <= max(0.6 * resolution, 4.5 * np.median(off))
                if ok.all() or ok.sum() < 2:
                    break
                idx = idx[ok]
                line = fit_line(points[idx], w[idx], sigma)
            if line.length >= min_length - 1.5 * resolution:
                lines.append(line)
    return lines
