"""Inverse sonar models: P(cell occupied | one sonar reading) for the cells of a local grid.

A sensor model is any callable ``model(s1, s2, theta, d) -> P`` on equal-shape float arrays:
``s1``/``s2`` are the readings (m) of the two sonars whose axes point closest to the cell,
``theta`` the cell's bearing (rad) off the nearest sonar's axis and ``d`` its distance (m)
from that sonar. Both polar coordinates are measured from the sonar's own position on the
ring, so the robot's geometry (robot.SONAR_POSES) is accounted for before the model.
"""

from __future__ import annotations

from typing import Protocol

import numba
import numpy as np

from cogmap_env.robot import SONAR_CONE, SONAR_MAX_RANGE, SONAR_POSES


class CellModel(Protocol):
    """Callable (s1, s2, theta, d) arrays -> P(occupied) array of the same shape."""

    def __call__(
        self, s1: np.ndarray, s2: np.ndarray, theta: np.ndarray, d: np.ndarray
    ) -> np.ndarray: ...


def nearest_cone_cell_model(
    s1: np.ndarray,
    s2: np.ndarray,
    theta: np.ndarray,
    d: np.ndarray,
    *,
    band: float = 0.06,
    half_cone: float = SONAR_CONE / 2,
    p_free: float = 0.3,
    p_occ: float = 0.75,
    max_range: float = SONAR_MAX_RANGE,
) -> np.ndarray:
    """P(occupied) of local-grid cells from the classic cone (Moravec & Elfes, simplified) of
    the nearest sonar only: the default `CellModel` of the paper's local grid.

    Inside the cone (``|theta| < half_cone``): free (``p_free``) when ``d < s1 - band``,
    occupied (``p_occ``) when ``|d - s1| <= band`` unless the reading is max range (no echo:
    it only clears), unknown (0.5) beyond. Outside the cone: 0.5. ``s2`` is unused.
    """
    del s2
    d = np.asarray(d, dtype=np.float64)
    out = np.empty(d.shape)
    _cone(
        np.asarray(s1, dtype=np.float64).reshape(-1),
        np.asarray(theta, dtype=np.float64).reshape(-1),
        d.reshape(-1),
        band, half_cone, p_free, p_occ, max_range, out.reshape(-1),
    )  # fmt: skip
    return out


#: The name nearest_cone_cell_model had before issue 19.
cone_model = nearest_cone_cell_model


@numba.njit(cache=True)
def _cone(s1, theta, d, band, half_cone, p_free, p_occ, max_range, out):
    for i in range(d.shape[0]):
        p = 0.5
        if abs(theta[i]) < half_cone:
            if d[i] < s1[i] - band:
                p = p_free
            elif abs(d[i] - s1[i]) <= band and s1[i] < max_range - 1e-6:
                p = p_occ
        out[i] = p


_SONAR_X = np.ascontiguousarray(SONAR_POSES[:, 0])
_SONAR_Y = np.ascontiguousarray(SONAR_POSES[:, 1])
_SONAR_C = np.cos(SONAR_POSES[:, 2])
_SONAR_S = np.sin(SONAR_POSES[:, 2])
#: (x, y, cos heading, sin heading) of the sonars, each (16,), for the compiled kernels.
SONAR_GEOMETRY = (_SONAR_X, _SONAR_Y, _SONAR_C, _SONAR_S)


_N_BINS = 360
_N_CAND = 5


def _candidate_table() -> np.ndarray:
    """(bins, 5) sonars whose headings are closest to each 1-degree bearing bin."""
    bearings = (np.arange(_N_BINS) + 0.5) * 2 * np.pi / _N_BINS - np.pi
    diff = np.abs((bearings[:, None] - SONAR_POSES[None, :, 2] + np.pi) % (2 * np.pi) - np.pi)
    return np.argsort(diff, axis=1, kind="stable")[:, :_N_CAND].astype(np.int64)


_CANDIDATES = _candidate_table()


@numba.njit(cache=True)
def _sensor_inputs(ranges, cx, cy, sx, sy, sc, ss, out):
    n_bins = _CANDIDATES.shape[0]
    for i in range(cx.shape[0]):
        best = -2.0
        second = -2.0
        b1 = 0
        b2 = 0
        a = np.arctan2(cy[i], cx[i])
        row = min(n_bins - 1, int((a + np.pi) / (2 * np.pi) * n_bins))
        for j in range(_CANDIDATES.shape[1]):
            k = _CANDIDATES[row, j]
            vx = cx[i] - sx[k]
            vy = cy[i] - sy[k]
            r = np.sqrt(vx * vx + vy * vy) + 1e-12
            c = (vx * sc[k] + vy * ss[k]) / r
            if c > best:
                second = best
                b2 = b1
                best = c
                b1 = k
            elif c > second:
                second = c
                b2 = k
        vx = cx[i] - sx[b1]
        vy = cy[i] - sy[b1]
        out[i, 0] = ranges[b1]
        out[i, 1] = ranges[b2]
        out[i, 2] = np.arctan2(-vx * ss[b1] + vy * sc[b1], vx * sc[b1] + vy * ss[b1])
        out[i, 3] = np.sqrt(vx * vx + vy * vy)


def sensor_inputs(ranges: np.ndarray, cells_xy: np.ndarray) -> np.ndarray:
    """Model inputs (N, 4) = (s1, s2, theta, d) for cells (N, 2) given in the robot frame (m).

    The nearest sonars are searched among the five whose headings are closest to the
    cell's bearing from the rotation centre (this covers both side sonars of a side).

    ``ranges`` (16,) are the sonar readings (m) in robot.SONAR_POSES order.
    """
    cells_xy = np.asarray(cells_xy, dtype=np.float64)
    out = np.empty((cells_xy.shape[0], 4))
    _sensor_inputs(
        np.asarray(ranges, dtype=np.float64),
        np.ascontiguousarray(cells_xy[:, 0]),
        np.ascontiguousarray(cells_xy[:, 1]),
        *SONAR_GEOMETRY,
        out,
    )
    return out
