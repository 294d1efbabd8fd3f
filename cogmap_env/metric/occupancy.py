"""Log-odds occupancy grids and inverse sonar sensor models.

An `OccupancyGrid` holds log-odds L = log(p / (1 - p)) of each 0.1 m cell being occupied,
float32 [iy, ix], in some frame (a robot's odometry frame or the world). Cell (ix, iy) covers
x in [ox + ix*res, ox + (ix+1)*res), y likewise, with `origin` = (ox, oy) in that frame.
Growable grids extend themselves by chunks when a sensor footprint leaves them; cells keep
their positions in the frame.

Labels (`labels()`): FREE_LABEL (0) where L < FREE_LOGODDS (p < 0.3), OCCUPIED_LABEL (1)
where L > OCCUPIED_LOGODDS (p > 0.7), UNKNOWN_LABEL (-1) otherwise.

`ElfesConeModel` is the Moravec & Elfes sonar cone (the env's default inverse sensor model is
`cogmap_env.metric.beam_model.BeamModel`): for a reading
r, cells inside the 30 deg cone nearer than r - band get `l_free`, cells within +/- band of r
get `l_occ` (unless the reading is at maximum range: then the cone up to r is only cleared),
and log-odds stay within +/- `clamp`. All 16 sonars of a robot are applied in one compiled
call. Other models (`BeamModel`, the paper's network through `FunctionModel`) plug in
through the `SensorModel` protocol (`reach`, `update`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING, Protocol

import numba
import numpy as np

from cogmap_env.robot import SONAR_CONE, SONAR_MAX_RANGE, SONAR_MIN_RANGE, SONAR_POSES

if TYPE_CHECKING:
    from cogmap_env.worlds.world import GroundTruth

UNKNOWN_LABEL = -1
FREE_LABEL = 0
OCCUPIED_LABEL = 1
#: Label thresholds on log-odds: p < 0.3 is free, p > 0.7 is occupied.
FREE_LOGODDS = float(math.log(0.3 / 0.7))
OCCUPIED_LOGODDS = float(math.log(0.7 / 0.3))
#: A reading at or above SONAR_MAX_RANGE - MAX_RANGE_EPS (m) means "no echo".
MAX_RANGE_EPS = 1e-3
#: Cells added on a side when a growable grid grows: at least this many, or half its size.
GROW_CHUNK = 64

# Truth-raster label of reachable free cells (worlds.world.FREE); kept numeric here so the
# kernels need no import. Tracking kernels relabel a FREE cell COVERED the first time a map
# labels it free, so each cell counts once (coverage never decreases).
_TRUTH_FREE = 0
COVERED = 3


# --------------------------------------------------------------------------- grid
class OccupancyGrid:
    """Log-odds occupancy grid [iy, ix] (float32) with `origin` (m) and `resolution` (m/cell).

    Args:
        shape: (ny, nx) cells.
        origin: (x, y) of the lower-left corner of cell [0, 0] in the grid's frame (m).
        resolution: cell size (m).
        growable: whether `ensure` may enlarge the grid (a fixed grid clips updates instead).
        frame: free-form name of the frame ("odom:0", "world"), for humans.
    """

    def __init__(
        self,
        shape: tuple[int, int] = (GROW_CHUNK, GROW_CHUNK),
        origin: tuple[float, float] = (0.0, 0.0),
        resolution: float = 0.1,
        growable: bool = True,
        frame: str = "",
    ) -> None:
        if resolution <= 0:
            raise ValueError(f"resolution must be positive, got {resolution}")
        self.logodds = np.zeros(shape, dtype=np.float32)
        self.origin = (float(origin[0]), float(origin[1]))
        self.resolution = float(resolution)
        self.growable = growable
        self.frame = frame

    @classmethod
    def centred(
        cls, centre: tuple[float, float], half_size: float, resolution: float = 0.1, frame: str = ""
    ) -> OccupancyGrid:
        """A growable grid covering centre +/- half_size (m), cell-aligned to the frame's origin."""
        n = int(math.ceil(half_size / resolution))
        cx = math.floor(centre[0] / resolution)
        cy = math.floor(centre[1] / resolution)
        origin = ((cx - n) * resolution, (cy - n) * resolution)
        return cls((2 * n + 1, 2 * n + 1), origin, resolution, True, frame)

    @classmethod
    def like(cls, truth: GroundTruth) -> OccupancyGrid:
        """An empty fixed grid aligned cell for cell with a ground-truth raster."""
        return cls(truth.labels.shape, truth.origin, truth.resolution, False, "world")

    # ------------------------------------------------------------------ geometry
    @property
    def shape(self) -> tuple[int, int]:
        """(ny, nx) cells."""
        return self.logodds.shape  # type: ignore[return-value]

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """(xmin, ymin, xmax, ymax) covered by the grid (m)."""
        ny, nx = self.shape
        ox, oy = self.origin
        return ox, oy, ox + nx * self.resolution, oy + ny * self.resolution

    def world_to_cell(self, xy: np.ndarray) -> np.ndarray:
        """Integer (ix, iy) of the cells holding points xy (..., 2) in the grid's frame."""
        xy = np.asarray(xy, dtype=np.float64)
        return np.floor((xy - self.origin) / self.resolution).astype(np.int64)

    def cell_centres(self, cells: np.ndarray | None = None) -> np.ndarray:
        """Centres (..., 2) of cells (..., 2) given as (ix, iy); all cells [iy, ix, 2] if None."""
        if cells is None:
            ny, nx = self.shape
            gx, gy = np.meshgrid(np.arange(nx), np.arange(ny))
            cells = np.stack([gx, gy], axis=-1)
        return (np.asarray(cells) + 0.5) * self.resolution + self.origin

    def ensure(self, xmin: float, ymin: float, xmax: float, ymax: float) -> None:
        """Grow (if growable) so that the box (m) lies inside; amortised by chunks."""
        gx0, gy0, gx1, gy1 = self.extent
        if xmin >= gx0 and ymin >= gy0 and xmax <= gx1 and ymax <= gy1:
            return
        if not self.growable:
            return
        ny, nx = self.shape
        res = self.resolution
        pad_x, pad_y = max(GROW_CHUNK, nx // 2), max(GROW_CHUNK, ny // 2)
        left = pad_x + math.ceil((gx0 - xmin) / res) if xmin < gx0 else 0
        right = pad_x + math.ceil((xmax - gx1) / res) if xmax > gx1 else 0
        down = pad_y + math.ceil((gy0 - ymin) / res) if ymin < gy0 else 0
        up = pad_y + math.ceil((ymax - gy1) / res) if ymax > gy1 else 0
        grown = np.zeros((ny + down + up, nx + left + right), dtype=np.float32)
        grown[down : down + ny, left : left + nx] = self.logodds
        self.logodds = grown
        self.origin = (self.origin[0] - left * res, self.origin[1] - down * res)

    # ------------------------------------------------------------------ reading
    def probabilities(self) -> np.ndarray:
        """P(occupied) per cell, float32 [iy, ix]."""
        return (1.0 / (1.0 + np.exp(-self.logodds))).astype(np.float32)

    def labels(self) -> np.ndarray:
        """int8 [iy, ix]: -1 unknown, 0 free (p < 0.3), 1 occupied (p > 0.7)."""
        return labels_of(self.logodds)

    def occupied_points(self) -> np.ndarray:
        """Centres (K, 2) of the cells labelled occupied, in the grid's frame (m)."""
        iy, ix = np.nonzero(self.logodds > OCCUPIED_LOGODDS)
        return self.cell_centres(np.column_stack([ix, iy]))

    def free_points(self) -> np.ndarray:
        """Centres (K, 2) of the cells labelled free, in the grid's frame (m)."""
        iy, ix = np.nonzero(self.logodds < FREE_LOGODDS)
        return self.cell_centres(np.column_stack([ix, iy]))

    def copy(self) -> OccupancyGrid:
        """An independent copy."""
        out = OccupancyGrid((1, 1), self.origin, self.resolution, self.growable, self.frame)
        out.logodds = self.logodds.copy()
        return out

    def resampled(
        self,
        transform: tuple[float, float, float],
        into: OccupancyGrid | None = None,
        clamp: float | None = None,
    ) -> OccupancyGrid:
        """Place this grid into another frame and fuse it there by log-odds addition.

        `transform` (x, y, theta) is this grid's frame expressed in the target frame (a point
        p here is R(theta) p + (x, y) there). Each known cell of `into` takes the nearest
        cell of this grid (pull sampling, no holes). `into` grows to hold the placed grid if
        growable; without `into`, a new growable grid is made. Sums are clamped to +/- `clamp`
        when given. Returns `into`.
        """
        x, y, th = (float(v) for v in transform)
        if into is None:
            into = OccupancyGrid((1, 1), (0.0, 0.0), self.resolution, True, "")
            into.logodds[:] = 0.0
            first = True
        else:
            first = False
        xmin, ymin, xmax, ymax = self.extent
        corners = np.array([[xmin, ymin], [xmax, ymin], [xmax, ymax], [xmin, ymax]])
        c, s = math.cos(th), math.sin(th)
        placed = corners @ np.array([[c, s], [-s, c]]) + (x, y)
        lo, hi = placed.min(axis=0), placed.max(axis=0)
        if first:
            res = into.resolution
            into.origin = (math.floor(lo[0] / res) * res, math.floor(lo[1] / res) * res)
            into.logodds = np.zeros(
                (
                    int(math.ceil((hi[1] - into.origin[1]) / res)) + 1,
                    int(math.ceil((hi[0] - into.origin[0]) / res)) + 1,
                ),
                dtype=np.float32,
            )
        else:
            into.ensure(lo[0], lo[1], hi[0], hi[1])
        _resample_add(
            self.logodds,
            self.origin[0],
            self.origin[1],
            self.resolution,
            into.logodds,
            into.origin[0],
            into.origin[1],
            into.resolution,
            x,
            y,
            th,
            np.inf if clamp is None else float(clamp),
        )
        return into


def labels_of(logodds: np.ndarray) -> np.ndarray:
    """int8 labels (-1 unknown, 0 free, 1 occupied) of a log-odds array (thresholds above)."""
    out = np.full(logodds.shape, UNKNOWN_LABEL, dtype=np.int8)
    out[logodds < FREE_LOGODDS] = FREE_LABEL
    out[logodds > OCCUPIED_LOGODDS] = OCCUPIED_LABEL
    return out


@numba.njit(cache=True)
def _resample_add(src, sox, soy, sres, dst, dox, doy, dres, tx, ty, th, clamp):
    """dst += src placed by (tx, ty, th), nearest source cell per destination cell."""
    c, s = math.cos(th), math.sin(th)
    sny, snx = src.shape
    dny, dnx = dst.shape
    for iy in range(dny):
        py = doy + (iy + 0.5) * dres - ty
        for ix in range(dnx):
            px = dox + (ix + 0.5) * dres - tx
            # inverse rotation: target -> source frame
            qx = c * px + s * py
            qy = -s * px + c * py
            jx = int(math.floor((qx - sox) / sres))
            jy = int(math.floor((qy - soy) / sres))
            if 0 <= jx < snx and 0 <= jy < sny:
                v = src[jy, jx]
                if v != 0.0:
                    w = dst[iy, ix] + v
                    if w > clamp:
                        w = clamp
                    elif w < -clamp:
                        w = -clamp
                    dst[iy, ix] = w


# --------------------------------------------------------------------------- cone kernels
@numba.njit(cache=True, inline="always")
def _sensor_pose(pose, c, s, sp):
    """World pose (m, m, rad) of the sonar mounted at `sp` on a robot at `pose` whose
    heading has cosine c and sine s."""
    return pose[0] + c * sp[0] - s * sp[1], pose[1] + s * sp[0] + c * sp[1], pose[2] + sp[2]


@numba.njit(cache=True, inline="always")
def _edges(sth, half):
    return (math.cos(sth - half), math.sin(sth - half), math.cos(sth + half), math.sin(sth + half))


@numba.njit(cache=True, inline="always")
def _wedge_lines(edges):
    """The wedge's two edges as bounds on x along a horizontal line: per edge k, kind[k]
    (+1: an upper bound x <= sx + slope[k] * dy, -1: a lower bound, 0: horizontal edge,
    then sign[k] * dy >= 0 must hold) and slope[k].

    The wedge lies between the unit edge vectors edges = (e1x, e1y, e2x, e2y),
    counter-clockwise, angle < 180 deg: the half-planes cross(e1, p) >= 0 and
    cross(p, e2) >= 0, p = (dx, dy), i.e. s*ey*dx <= s*ex*dy with s = +1, -1.
    """
    k1, m1, k2, m2 = 0, 0.0, 0, 0.0
    for k in range(2):
        sign = 1.0 if k == 0 else -1.0
        ex, ey = edges[2 * k], edges[2 * k + 1]
        c = sign * ey
        kind = 1 if c > 1e-12 else (-1 if c < -1e-12 else 0)
        slope = ex / ey if kind != 0 else sign * ex
        if k == 0:
            k1, m1 = kind, slope
        else:
            k2, m2 = kind, slope
    return k1, m1, k2, m2


@numba.njit(cache=True, inline="always")
def _wedge(sx, lines, dy):
    """x interval (lo, hi) of the wedge (`_wedge_lines`) on the line dy above its apex;
    lo > hi when the line misses it. Branch-free: the edge kinds vary from cone to cone."""
    k1, m1, k2, m2 = lines
    v1, v2 = sx + m1 * dy, sx + m2 * dy
    lo = max(v1 if k1 < 0 else -math.inf, v2 if k2 < 0 else -math.inf)
    hi = min(v1 if k1 > 0 else math.inf, v2 if k2 > 0 else math.inf)
    miss = ((k1 == 0) & (m1 * dy < 0.0)) | ((k2 == 0) & (m2 * dy < 0.0))
    return (math.inf, -math.inf) if miss else (lo, hi)


@numba.njit(cache=True, inline="always")
def _sector_rows(sy, edges, radius, oy, res, ny):
    """Row range [iy0, iy1) (clipped to [0, ny)) holding the sector's cells: its y extent
    spans the apex, the two edge ends and the arc's top or bottom when the wedge holds it."""
    e1x, e1y, e2x, e2y = edges
    ymin = min(0.0, radius * e1y, radius * e2y)
    ymax = max(0.0, radius * e1y, radius * e2y)
    if e1x >= 0.0 and e2x <= 0.0:  # the wedge holds straight up
        ymax = radius
    if e1x <= 0.0 and e2x >= 0.0:  # ... straight down
        ymin = -radius
    slack = 1e-6  # m: rows are then tested exactly by their chord spans
    iy0 = max(int(math.floor((sy + ymin - slack - oy) / res)), 0)
    iy1 = min(int(math.floor((sy + ymax + slack - oy) / res)) + 1, ny)
    return iy0, iy1


@numba.njit(cache=True, inline="always")
def _row_spans(sx, sy, lines, r2, iy0, iy1, oy, res, ox, inv_res, nx, lo_out, hi_out):
    """Cell ranges [lo_out[k], hi_out[k]) (clipped to [0, nx)) of the rows iy0 + k,
    k < iy1 - iy0, of a sector: cells whose centres lie within squared radius r2 of the
    apex (sx, sy) and inside the wedge `lines` (`_wedge_lines`); (0, 0) where a row misses.

    Branch-free over the rows, so that LLVM vectorises it: a cone's rows are many and
    short, and a per-row branchy span cost more than the row's cells (measured ~30 ns a
    row).
    """
    nxf = float(nx)
    for k in range(iy1 - iy0):
        dy = oy + (iy0 + k + 0.5) * res - sy
        wlo, whi = _wedge(sx, lines, dy)
        w2 = r2 - dy * dy
        w = math.sqrt(max(w2, 0.0))
        lo, hi = max(sx - w, wlo), min(sx + w, whi)
        ok = (w2 >= 0.0) & (hi >= lo)
        # np.ceil / np.floor stay in floats (math's round to int64 first): the same
        # integers, and the loop runs ~20 % faster
        a = min(max(np.ceil((lo - ox) * inv_res - 0.5), 0.0), nxf)
        b = min(max(np.floor((hi - ox) * inv_res - 0.5) + 1.0, 0.0), nxf)
        lo_out[k] = np.int64(a) if ok else 0
        hi_out[k] = np.int64(b) if ok else 0


#: Layout of the ElfesConeModel parameter vector passed to the kernels.
(
    _L_FREE,
    _L_OCC,
    _BAND,
    _HALF,
    _CLAMP,
    _OCC_FLOOR,
    _NOECHO_FLOOR,
    _MIN_RANGE,
    _MAX_RANGE,
    _CLEAR_RANGE,
) = range(10)


@numba.njit(cache=True, inline="always")
def _max_rows(cone, res):
    """An upper bound on the rows (of cells `res` m) that one cone of the model spans."""
    radius = max(cone[_MAX_RANGE] + cone[_BAND], cone[_CLEAR_RANGE])
    return int(2.0 * radius / res) + 4


@numba.njit(cache=True, inline="always")
def _cone_limits(pose, c, s, sp, r, cone):
    """Sensor pose (`_sensor_pose`), whether r is an echo, and the cone's outer and free
    radii (m).

    Readings at max range are no echo and clear up to the clear range only.
    """
    sx, sy, sth = _sensor_pose(pose, c, s, sp)
    hit = r < cone[_MAX_RANGE] - MAX_RANGE_EPS
    band = cone[_BAND]
    if hit:
        r = max(r, cone[_MIN_RANGE])
        return sx, sy, sth, hit, r + band, max(r - band, 0.0)
    r = cone[_CLEAR_RANGE]
    return sx, sy, sth, hit, r, r


# The run kernels come in plain and tracked variants chosen at the call site: one kernel
# holding both loops behind a runtime flag kept LLVM from optimising the plain loop (measured
# 1.7x slower cones). Unsigned indices: numba then skips its negative-index wraparound,
# which otherwise costs several ns per cell here.
# `_mark_run`: runs are short (~11 cells) and of varying length, so a loop over exactly the
# run's cells mispredicts its exit branches on most rows (~15 ns a row). In rows of at least
# _W cells it sweeps fixed windows of _W cells instead (from min(a, nx - _W), so a window
# stays in the row) that leave cells outside the run as they are (masked, branch-free,
# vectorised): one predictable window per typical run. (Windows for the log-odds runs
# measured no faster; _W = 16 or 64 is slower.)
_W = 32


@numba.njit(cache=True, inline="always")
def _clear_run(L, iy, a, b, l_free, lowest):
    """Free increments on L[iy, a:b] (not below `lowest`, never raising a cell)."""
    if b <= a:
        return
    uy = np.uint64(iy)
    for ix in range(np.uint64(a), np.uint64(b)):
        before = L[uy, ix]
        x = before + l_free
        x = x if x > lowest else lowest
        L[uy, ix] = x if x < before else before


@numba.njit(cache=True, inline="always")
def _clear_run_tracked(L, truth, iy, a, b, l_free, lowest):
    """`_clear_run`; returns how many truth-FREE cells became labelled free for the first
    time (and relabels them COVERED in `truth`). Branch-free in the loop."""
    n = np.uint32(0)
    if b <= a:
        return n
    uy = np.uint64(iy)
    for ix in range(np.uint64(a), np.uint64(b)):
        before = L[uy, ix]
        x = before + l_free
        x = x if x > lowest else lowest
        after = x if x < before else before
        L[uy, ix] = after
        t = truth[uy, ix]
        first = (after < FREE_LOGODDS) & (before >= FREE_LOGODDS) & (t == _TRUTH_FREE)
        n = np.uint32(n + np.uint32(first))
        truth[uy, ix] = COVERED if first else t
    return n


@numba.njit(cache=True, inline="always")
def _echo_run(L, iy, a, b, l_occ, clamp, floor):
    """Occupied increments on L[iy, a:b] (up to `clamp`; cells below `floor` are left
    alone)."""
    if b <= a:
        return
    uy = np.uint64(iy)
    for ix in range(np.uint64(a), np.uint64(b)):
        before = L[uy, ix]
        if before < floor:
            continue
        L[uy, ix] = min(before + l_occ, clamp)


@numba.njit(cache=True, inline="always")
def _mark_run(explored, truth, iy, a, b, bit):
    """OR `bit` into explored[iy, a:b]; returns how many reachable free cells (FREE or
    COVERED) were marked first."""
    uy = np.uint64(iy)
    nx = explored.shape[1]
    count = 0
    if nx < _W:
        for ix in range(np.uint64(max(a, 0)), np.uint64(max(b, 0))):
            seen = explored[uy, ix]
            t = truth[uy, ix]
            count += (seen == 0) & ((t == _TRUTH_FREE) | (t == COVERED))
            explored[uy, ix] = seen | bit
        return count
    zero = np.uint32(0)
    while a < b:
        w = min(a, nx - _W)  # the window stays inside the row
        uw = np.uint64(w)
        n = zero
        for j in range(_W):
            ix = uw + np.uint64(j)
            inside = (w + j >= a) & (w + j < b)
            seen = explored[uy, ix]
            t = truth[uy, ix]
            first = (seen == 0) & ((t == _TRUTH_FREE) | (t == COVERED)) & inside
            n = np.uint32(n + np.uint32(first))
            explored[uy, ix] = seen | (bit if inside else zero)
        count += n
        a = w + _W
    return count


@numba.njit(cache=True)
def _cone_update(L, ox, oy, res, pose, ranges, sonar_poses, cone, truth, explored, bit):
    """Apply all sonar cones of one robot to log-odds L; return the tracked counts.

    `cone` is ElfesConeModel.params. Per row of a cone, the cells nearer than r - band form one
    run
    (free), the cells of the echo band the runs on either side of it (occupied); only the
    rows the sector spans are visited.
    With `truth` of L's shape (else an empty array), returns how many truth-FREE cells got a
    free label for the first time (relabelled COVERED in `truth`, so a later echo that
    takes the label away does not uncount them); with `explored` (uint32, L's shape; else
    empty) ORs `bit` into the cones' free regions and returns how many reachable free cells
    it marked first.
    """
    ny, nx = L.shape
    track = truth.shape[0] == ny and truth.shape[1] == nx
    mark = track and explored.shape[0] == ny and explored.shape[1] == nx
    l_free, l_occ, half, clamp = cone[_L_FREE], cone[_L_OCC], cone[_HALF], cone[_CLAMP]
    floor = cone[_OCC_FLOOR]
    inv_res = 1.0 / res
    c, s = math.cos(pose[2]), math.sin(pose[2])
    gain = 0
    new_explored = 0
    rows = _max_rows(cone, res)
    free_lo, free_hi = np.empty(rows, np.int64), np.empty(rows, np.int64)
    reach_lo, reach_hi = np.empty(rows, np.int64), np.empty(rows, np.int64)
    for k in range(sonar_poses.shape[0]):
        r = ranges[k]
        if math.isnan(r):
            continue
        sx, sy, sth, hit, reach, free_lim = _cone_limits(pose, c, s, sonar_poses[k], r, cone)
        edges = _edges(sth, half)
        # no-echo readings (often specular misses) clear only down to the no-echo floor
        lowest = -clamp if hit else cone[_NOECHO_FLOOR]
        # a floor at or above the free threshold cannot label a cell free
        track_free = track and lowest < FREE_LOGODDS
        lines = _wedge_lines(edges)
        iy0, iy1 = _sector_rows(sy, edges, reach, oy, res, ny)
        _row_spans(
            sx, sy, lines, free_lim * free_lim, iy0, iy1, oy, res, ox, inv_res, nx, free_lo, free_hi
        )
        if hit:
            _row_spans(
                sx, sy, lines, reach * reach, iy0, iy1, oy, res, ox, inv_res, nx, reach_lo, reach_hi
            )
        for j in range(iy1 - iy0):
            iy = iy0 + j
            fa, fb = free_lo[j], free_hi[j]
            if track_free:
                gain += _clear_run_tracked(L, truth, iy, fa, fb, l_free, lowest)
            else:
                _clear_run(L, iy, fa, fb, l_free, lowest)
            if mark:
                new_explored += _mark_run(explored, truth, iy, fa, fb, bit)
            if not hit:
                continue
            a, b = reach_lo[j], reach_hi[j]
            if fb <= fa:
                fa, fb = b, b
            _echo_run(L, iy, a, fa, l_occ, clamp, floor)
            _echo_run(L, iy, fb, b, l_occ, clamp, floor)
    return gain, new_explored


@numba.njit(cache=True)
def _apply_increments(L, iy, ix, dl, clamp, truth):
    """L[iy, ix] += dl (clamped); returns how many truth-FREE cells became labelled free for
    the first time (relabelled COVERED in `truth`)."""
    ny, nx = L.shape
    track = truth.shape[0] == ny and truth.shape[1] == nx
    gain = 0
    for k in range(iy.shape[0]):
        j, i = iy[k], ix[k]
        if not (0 <= j < ny and 0 <= i < nx):
            continue
        before = L[j, i]
        after = min(max(before + dl[k], -clamp), clamp)
        L[j, i] = after
        if track and truth[j, i] == _TRUTH_FREE and after < FREE_LOGODDS:
            gain += 1
            truth[j, i] = COVERED
    return gain


@numba.njit(cache=True)
def _replay_cones(L, ox, oy, res, poses, ranges, sonar_poses, cone):
    """Apply a history of readings (T, 16) taken at poses (T, 3) to one robot's grid."""
    no_truth = np.zeros((0, 0), dtype=np.uint8)
    no_explored = np.zeros((0, 0), dtype=np.uint32)
    for t in range(poses.shape[0]):
        _cone_update(
            L,
            ox,
            oy,
            res,
            poses[t],
            ranges[t],
            sonar_poses,
            cone,
            no_truth,
            no_explored,
            np.uint32(0),
        )


_NO_TRUTH = np.zeros((0, 0), dtype=np.uint8)
_NO_EXPLORED = np.zeros((0, 0), dtype=np.uint32)


# --------------------------------------------------------------------------- sensor models
class SensorModel(Protocol):
    """An inverse sensor model: sonar readings at a pose -> log-odds changes of grid cells.

    `reach` is the farthest a reading can touch (m, from the robot's rotation centre), used
    to grow grids before an update. `update` applies the 16 readings `ranges` (m) taken at
    `pose` (x, y, theta in L's frame) to log-odds L [iy, ix] with origin (ox, oy) and cell
    size res; with a `truth` label raster of L's shape it returns how many truth-FREE cells
    got a free label for the first time, relabelling them COVERED in `truth` (0 otherwise).
    """

    def reach(self, ranges: np.ndarray) -> float: ...

    def update(
        self,
        L: np.ndarray,
        origin: tuple[float, float],
        res: float,
        pose: np.ndarray,
        ranges: np.ndarray,
        truth: np.ndarray = _NO_TRUTH,
    ) -> int: ...


class ElfesConeModel:
    """Moravec & Elfes sonar cone model (compiled; all sonars of a robot in one call).

    Args:
        l_free: log-odds added to cells of the cone nearer than r - band (<= 0).
        l_occ: log-odds added to cells within +/- band of the reading r (>= 0).
        band: half-width (m) of the occupied band; default 0.75 cell of 0.1 m.
        clamp: log-odds are kept within +/- clamp.
        protect_free: an echo does not raise cells already labelled free. A reading is the
            nearest echo in the cone, so the echo comes from the arc's cells not yet known
            to be free ("explaining away"): oblique arcs and other robots then leave known
            floor alone, and a map's free labels (coverage) never shrink. The price: a wall
            cell once cleared (a specular miss lets a cone's free region cross a wall seen
            at grazing incidence) stays free, so maps lose walls. Off by default.
        noecho_floor: log-odds floor of the clearing by no-echo (max-range) readings; by
            default half the free threshold, so that no-echo readings, which are mostly
            specular misses that pass through walls, never label a cell free on their own
            (and never lock a wall as free under `protect_free`). None: -clamp.
        cone: full cone angle (rad).
        max_range, min_range: the sonar's range limits (m); readings >= max_range - 1 mm are
            "no echo" and only clear.
        clear_range: how far (m) a no-echo reading clears (default max_range).
        sonar_poses: (S, 3) sonar poses in the robot frame (x, y, heading).
    """

    def __init__(
        self,
        l_free: float = -0.45,
        l_occ: float = 0.9,
        band: float = 0.075,
        clamp: float = 5.0,
        protect_free: bool = False,
        noecho_floor: float | None = FREE_LOGODDS / 2,
        cone: float = SONAR_CONE,
        max_range: float = SONAR_MAX_RANGE,
        min_range: float = SONAR_MIN_RANGE,
        clear_range: float | None = None,
        sonar_poses: np.ndarray = SONAR_POSES,
    ) -> None:
        if not l_free <= 0.0 <= l_occ:
            raise ValueError(f"need l_free <= 0 <= l_occ, got {l_free}, {l_occ}")
        self.l_free, self.l_occ, self.band, self.clamp = l_free, l_occ, band, clamp
        self.half = cone / 2.0
        self.max_range, self.min_range = max_range, min_range
        self.clear_range = max_range if clear_range is None else min(clear_range, max_range)
        floor = FREE_LOGODDS if protect_free else -np.inf
        noecho = -clamp if noecho_floor is None else noecho_floor
        #: Parameter vector read by the kernels (layout: the _L_FREE... indices).
        self.params = np.array(
            [
                l_free,
                l_occ,
                band,
                self.half,
                clamp,
                floor,
                noecho,
                min_range,
                max_range,
                self.clear_range,
            ]
        )
        self.sonar_poses = np.ascontiguousarray(sonar_poses, dtype=np.float64)
        self._mount = float(np.max(np.hypot(self.sonar_poses[:, 0], self.sonar_poses[:, 1])))

    def reach(self, ranges: np.ndarray) -> float:
        """Farthest distance (m) from the robot centre that `ranges` can touch."""
        return min(float(np.max(ranges)), self.max_range) + self.band + self._mount

    def update(
        self,
        L: np.ndarray,
        origin: tuple[float, float],
        res: float,
        pose: np.ndarray,
        ranges: np.ndarray,
        truth: np.ndarray = _NO_TRUTH,
    ) -> int:
        """Apply the readings to L (see SensorModel); returns the tracked free-label gain."""
        gain, _ = _cone_update(
            L,
            origin[0],
            origin[1],
            res,
            np.asarray(pose, np.float64),
            np.asarray(ranges, np.float64),
            self.sonar_poses,
            self.params,
            truth,
            _NO_EXPLORED,
            np.uint32(0),
        )
        return gain


class FunctionModel:
    """Generic inverse model from a callable P(occupied | s1, s2, theta, d) (slower path).

    `predict` takes a (K, 4) float array of (s1, s2, theta, d) and returns K probabilities:
    s1, s2 are the two readings (m) whose sonar headings are closest to the cell's bearing
    theta (rad, robot frame), d the cell's distance (m) from the robot centre; the paper's
    network input (DESIGN.md section 5.1). Every cell whose centre lies within `radius` (m)
    of the robot gets log-odds log(P / (1 - P)) * `weight`, clamped to +/- `clamp`.
    """

    def __init__(
        self,
        predict: Callable[[np.ndarray], np.ndarray],
        radius: float = 3.0,
        weight: float = 1.0,
        clamp: float = 5.0,
        sonar_poses: np.ndarray = SONAR_POSES,
    ) -> None:
        self.predict, self.radius, self.weight, self.clamp = predict, radius, weight, clamp
        self.headings = np.asarray(sonar_poses, np.float64)[:, 2]

    def reach(self, ranges: np.ndarray) -> float:
        """Farthest distance (m) from the robot centre that an update touches."""
        return self.radius

    def increments(
        self, origin: tuple[float, float], res: float, pose: np.ndarray, ranges: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Cells (iy, ix) and their log-odds increments for one reading set."""
        x, y, th = (float(v) for v in pose)
        n = int(math.ceil(self.radius / res)) + 1
        cx, cy = math.floor((x - origin[0]) / res), math.floor((y - origin[1]) / res)
        ix, iy = np.meshgrid(np.arange(cx - n, cx + n + 1), np.arange(cy - n, cy + n + 1))
        ix, iy = ix.ravel(), iy.ravel()
        dx = origin[0] + (ix + 0.5) * res - x
        dy = origin[1] + (iy + 0.5) * res - y
        d = np.hypot(dx, dy)
        keep = d <= self.radius
        ix, iy, dx, dy, d = ix[keep], iy[keep], dx[keep], dy[keep], d[keep]
        bearing = np.arctan2(dy, dx) - th
        bearing = (bearing + np.pi) % (2 * np.pi) - np.pi
        diff = np.abs((bearing[:, None] - self.headings[None, :] + np.pi) % (2 * np.pi) - np.pi)
        order = np.argsort(diff, axis=1)[:, :2]
        ranges = np.asarray(ranges, np.float64)
        feats = np.column_stack([ranges[order[:, 0]], ranges[order[:, 1]], bearing, d])
        p = np.clip(np.asarray(self.predict(feats), np.float64).reshape(-1), 1e-6, 1 - 1e-6)
        return iy, ix, (np.log(p / (1 - p)) * self.weight).astype(np.float32)

    def update(
        self,
        L: np.ndarray,
        origin: tuple[float, float],
        res: float,
        pose: np.ndarray,
        ranges: np.ndarray,
        truth: np.ndarray = _NO_TRUTH,
    ) -> int:
        """Apply the readings to L (see SensorModel); returns the tracked free-label gain."""
        iy, ix, dl = self.increments(origin, res, pose, ranges)
        return int(_apply_increments(L, iy, ix, dl, np.float32(self.clamp), truth))


def update_grid(
    grid: OccupancyGrid, pose: np.ndarray, ranges: np.ndarray, model: SensorModel | None = None
) -> None:
    """Apply one robot's readings `ranges` (m) taken at `pose` (grid frame) to `grid`."""
    model = model or DEFAULT_MODEL
    reach = model.reach(ranges)
    grid.ensure(pose[0] - reach, pose[1] - reach, pose[0] + reach, pose[1] + reach)
    model.update(grid.logodds, grid.origin, grid.resolution, pose, ranges)


def replay_readings(
    grid: OccupancyGrid, poses: np.ndarray, ranges: np.ndarray, model: SensorModel
) -> None:
    """Apply a history of readings `ranges` (T, 16) (m) taken at `poses` (T, 3) (grid
    frame) to `grid`, grown first to hold them all (one compiled call for an ElfesConeModel)."""
    if not len(poses):
        return
    poses = np.ascontiguousarray(poses, dtype=np.float64)
    ranges = np.ascontiguousarray(ranges, dtype=np.float64)
    r = model.reach(ranges.max(axis=0))
    lo, hi = poses[:, :2].min(axis=0) - r, poses[:, :2].max(axis=0) + r
    grid.ensure(lo[0], lo[1], hi[0], hi[1])
    if isinstance(model, ElfesConeModel):
        ox, oy = grid.origin
        _replay_cones(
            grid.logodds, ox, oy, grid.resolution, poses, ranges, model.sonar_poses, model.params
        )
        return
    if hasattr(model, "replay"):  # a model with a compiled replay of its own (BeamModel)
        model.replay(grid.logodds, grid.origin, grid.resolution, poses, ranges)
        return
    for pose, rr in zip(poses, ranges, strict=True):
        model.update(grid.logodds, grid.origin, grid.resolution, pose, rr)


#: The name ElfesConeModel had before issue 19 (README, saved configs).
ConeModel = ElfesConeModel

DEFAULT_MODEL = ElfesConeModel()


# --------------------------------------------------------------------------- observations
@numba.njit(cache=True)
def _crop(L, ox, oy, res, x, y, th, size, out):
    c, s = math.cos(th), math.sin(th)
    ny, nx = L.shape
    half = size / 2.0
    for row in range(size):
        fwd = (half - row - 0.5) * res
        for col in range(size):
            left = (half - col - 0.5) * res
            px = x + c * fwd - s * left
            py = y + s * fwd + c * left
            jx = int(math.floor((px - ox) / res))
            jy = int(math.floor((py - oy) / res))
            v = 127
            if 0 <= jx < nx and 0 <= jy < ny:
                lv = L[jy, jx]
                if lv < FREE_LOGODDS:
                    v = 255
                elif lv > OCCUPIED_LOGODDS:
                    v = 0
            out[row, col] = v


def egocentric_crop(grid: OccupancyGrid, pose: np.ndarray, size: int = 64) -> np.ndarray:
    """Robot-centred, heading-up crop (size, size) uint8 of `grid` at its own resolution.

    Row 0 is ahead of the robot, column 0 to its left; the robot sits at the centre. Values:
    0 occupied, 127 unknown (also outside the grid), 255 free. `pose` is in the grid's frame.
    """
    out = np.empty((size, size), dtype=np.uint8)
    _crop(
        grid.logodds,
        grid.origin[0],
        grid.origin[1],
        grid.resolution,
        float(pose[0]),
        float(pose[1]),
        float(pose[2]),
        size,
        out,
    )
    return out
