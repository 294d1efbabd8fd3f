"""Edge-point memory: the local grid's confident cells kept in the odometry frame.

The local grid forgets what leaves its 1.4 m window; obstacle edges need the whole trail.
Each step the local grid's occupied cells (P > 1 - epsilon) are written into a growable
fine grid (default 0.05 m) that keeps, per cell, the count and the mean position of the
occupied observations; confidently free local cells erase what they cover, so that cone
artefacts that later readings cleared do not survive as edge points. Those cells are
remembered as free (``free``; no longer once an edge point lands there): the floor the
robot's local grid saw, which map merging checks walls against.
"""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True)
def _integrate(count, sum_x, sum_y, free, ox, oy, res, cells, logodds, l_occ, l_free):
    """Erase the cells under local cells below ``l_free`` (marking them free), then add
    those above ``l_occ`` (no longer free); returns the number added, or -1 (nothing done)
    when a cell falls outside the grid."""
    ny, nx = count.shape
    for i in range(cells.shape[0]):
        ix = int(np.floor((cells[i, 0] - ox) / res))
        iy = int(np.floor((cells[i, 1] - oy) / res))
        if not (0 <= ix < nx and 0 <= iy < ny):
            return -1
    for i in range(cells.shape[0]):
        if logodds[i] < l_free:
            ix = int(np.floor((cells[i, 0] - ox) / res))
            iy = int(np.floor((cells[i, 1] - oy) / res))
            if 0 <= ix < nx and 0 <= iy < ny:
                count[iy, ix] = 0.0
                sum_x[iy, ix] = 0.0
                sum_y[iy, ix] = 0.0
                free[iy, ix] = 1
    added = 0
    for i in range(cells.shape[0]):
        if logodds[i] > l_occ:
            ix = int(np.floor((cells[i, 0] - ox) / res))
            iy = int(np.floor((cells[i, 1] - oy) / res))
            if 0 <= ix < nx and 0 <= iy < ny:
                count[iy, ix] += 1.0
                sum_x[iy, ix] += cells[i, 0]
                sum_y[iy, ix] += cells[i, 1]
                free[iy, ix] = 0
                added += 1
    return added


@numba.njit(cache=True)
def _clear_beams(beam, ox, oy, res, pose, sonar_poses, ranges, max_range, short):
    """Count the cells along each sonar axis from the sensor to ``short`` m before its echo
    (echoes beyond ``max_range`` skipped); returns -1 (nothing done) when a ray leaves the
    grid."""
    ny, nx = beam.shape
    c, s = math.cos(pose[2]), math.sin(pose[2])
    for k in range(ranges.shape[0]):
        r = ranges[k]
        if not (r <= max_range) or r - short <= 0.0:
            continue
        sx = pose[0] + c * sonar_poses[k, 0] - s * sonar_poses[k, 1]
        sy = pose[1] + s * sonar_poses[k, 0] + c * sonar_poses[k, 1]
        a = pose[2] + sonar_poses[k, 2]
        ex, ey = sx + math.cos(a) * (r - short), sy + math.sin(a) * (r - short)
        for px, py in ((sx, sy), (ex, ey)):
            ix, iy = math.floor((px - ox) / res), math.floor((py - oy) / res)
            if not (0 <= ix < nx and 0 <= iy < ny):
                return -1
    for k in range(ranges.shape[0]):
        r = ranges[k]
        if not (r <= max_range) or r - short <= 0.0:
            continue
        sx = pose[0] + c * sonar_poses[k, 0] - s * sonar_poses[k, 1]
        sy = pose[1] + s * sonar_poses[k, 0] + c * sonar_poses[k, 1]
        a = pose[2] + sonar_poses[k, 2]
        ca, sa = math.cos(a), math.sin(a)
        n = int((r - short) / res) + 1
        last_x, last_y = -1, -1
        for i in range(n):
            d = i * res
            ix = math.floor((sx + ca * d - ox) / res)
            iy = math.floor((sy + sa * d - oy) / res)
            if ix != last_x or iy != last_y:
                if beam[iy, ix] < 60000:
                    beam[iy, ix] += 1
                last_x, last_y = ix, iy
    return 0


class EdgePointMap:
    """Occupied-cell memory in the odometry frame (``count``, ``sum_x``, ``sum_y`` [iy, ix]),
    with the cells seen confidently free (``free``, uint8)."""

    def __init__(self, resolution: float = 0.05, extent: float = 16.0) -> None:
        self.resolution = resolution
        n = int(round(extent / resolution))
        self.origin = np.array([-extent / 2, -extent / 2])
        self.count = np.zeros((n, n))
        self.sum_x = np.zeros((n, n))
        self.sum_y = np.zeros((n, n))
        self.free = np.zeros((n, n), dtype=np.uint8)
        self.beam = np.zeros((n, n), dtype=np.uint16)
        self.version = 0

    def _grow(self, lo: np.ndarray, hi: np.ndarray) -> None:
        res = self.resolution
        ny, nx = self.count.shape
        top = self.origin + np.array([nx, ny]) * res
        if (lo >= self.origin).all() and (hi < top).all():
            return
        pad_lo = np.maximum(0, np.ceil((self.origin - lo) / res)).astype(int)
        pad_hi = np.maximum(0, np.ceil((hi - top) / res) + 1).astype(int)
        pad_lo = np.where(pad_lo > 0, np.maximum(pad_lo, [nx // 2, ny // 2]), 0)
        pad_hi = np.where(pad_hi > 0, np.maximum(pad_hi, [nx // 2, ny // 2]), 0)
        widths = ((pad_lo[1], pad_hi[1]), (pad_lo[0], pad_hi[0]))
        self.count = np.pad(self.count, widths)
        self.sum_x = np.pad(self.sum_x, widths)
        self.sum_y = np.pad(self.sum_y, widths)
        self.free = np.pad(self.free, widths)
        self.beam = np.pad(self.beam, widths)
        self.origin = self.origin - pad_lo * res

    def integrate(
        self, cells_xy: np.ndarray, logodds: np.ndarray, l_occ: float, l_free: float
    ) -> None:
        """Fold in local-grid cells (centres ``cells_xy`` (N, 2) m, ``logodds`` (N,)):
        cells below ``l_free`` erase what they cover, then cells above ``l_occ`` add."""
        args = (cells_xy, logodds, l_occ, l_free)
        grids = (self.count, self.sum_x, self.sum_y, self.free)
        added = _integrate(*grids, *self.origin, self.resolution, *args)
        if added < 0:
            self._grow(cells_xy.min(axis=0), cells_xy.max(axis=0))
            grids = (self.count, self.sum_x, self.sum_y, self.free)
            added = _integrate(*grids, *self.origin, self.resolution, *args)
        if added:
            self.version += 1

    def add(self, xy: np.ndarray, weight: float = 1.0) -> None:
        """Add one sure obstacle point ``xy`` (2,) m as ``weight`` observations (e.g. a
        side sonar's square-on echo of a wall being followed)."""
        x, y = float(xy[0]), float(xy[1])
        ix = math.floor((x - self.origin[0]) / self.resolution)
        iy = math.floor((y - self.origin[1]) / self.resolution)
        ny, nx = self.count.shape
        if not (0 <= ix < nx and 0 <= iy < ny):
            self._grow(np.array([x, y]), np.array([x, y]))
            ix = math.floor((x - self.origin[0]) / self.resolution)
            iy = math.floor((y - self.origin[1]) / self.resolution)
        self.count[iy, ix] += weight
        self.sum_x[iy, ix] += weight * x
        self.sum_y[iy, ix] += weight * y
        self.version += 1

    def clear_beams(
        self,
        pose: np.ndarray,
        sonar_poses: np.ndarray,
        ranges: np.ndarray,
        max_range: float = 2.5,
        short: float = 0.2,
    ) -> None:
        """Count the cells each sonar's axis crossed before its echo (pose: the robot's
        odometry pose; ``sonar_poses`` (16, 3) robot frame; echoes beyond ``max_range`` m and
        the last ``short`` m before an echo are left out): free-space evidence beyond the
        local grid, for map merging only (it erases no edge point)."""
        args = (np.asarray(pose, np.float64), sonar_poses, np.asarray(ranges, np.float64))
        res = self.resolution
        if _clear_beams(self.beam, *self.origin, res, *args, max_range, short) < 0:
            reach = max_range + 0.5
            p = args[0][:2]
            self._grow(p - reach, p + reach)
            _clear_beams(self.beam, *self.origin, res, *args, max_range, short)

    def free_points(self, resolution: float = 0.1, min_beams: int = 2) -> np.ndarray:
        """Centres (K, 2) m of the cells of side ``resolution`` (a multiple of the grid's)
        holding a cell seen free: by the local grid, or crossed by at least ``min_beams``
        sonar axes; cells holding an edge point are left out."""
        k = max(1, int(round(resolution / self.resolution)))
        ny, nx = self.free.shape
        fine = (self.free > 0) | (self.beam >= min_beams)
        edge = self.count > 0

        def blocks(a: np.ndarray) -> np.ndarray:
            return a[: ny - ny % k, : nx - nx % k].reshape(ny // k, k, nx // k, k).any(axis=(1, 3))

        f = blocks(fine) & ~blocks(edge)
        iy, ix = np.nonzero(f)
        step = k * self.resolution
        return np.column_stack(
            [self.origin[0] + (ix + 0.5) * step, self.origin[1] + (iy + 0.5) * step]
        )

    def points(self, min_count: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
        """Mean positions (K, 2) of the remembered edge cells and their observation counts."""
        iy, ix = np.nonzero(self.count >= min_count)
        c = self.count[iy, ix]
        pts = np.column_stack([self.sum_x[iy, ix] / c, self.sum_y[iy, ix] / c])
        return pts, c
