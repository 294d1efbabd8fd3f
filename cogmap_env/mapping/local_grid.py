"""The robot-centred local occupancy grid of the paper (section 2.1), integrated by eq. (1).

14 x 14 cells of 0.1 m around the robot (the robot on the central 4 x 4), moving and
rotating with it. Each step every cell gets P(occupied | readings) from a sensor model and
is fused with its previous value by Bayes' rule in log-odds (eq. (1)).

Moving with the robot: the grid is attached to an *anchor* pose that follows the odometry
estimate. When the robot has moved a cell or more, the anchor moves by whole cells (an exact
shift); when it has turned more than ``rotate_tol``, the previous grid is resampled onto
the new anchor (cell centres from the previous pose to the current one, nearest cell).
Between re-anchorings the readings are integrated at the robot's exact offset from the
anchor, so sub-cell motions never drag the map along with the robot.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from cogmap_env.mapping.sensor_models import (
    SONAR_GEOMETRY,
    CellModel,
    _sensor_inputs,
    nearest_cone_cell_model,
)


def bayes_update(l_prev: np.ndarray | float, p: np.ndarray | float, l0: float = 0.0) -> np.ndarray:
    """Eq. (1) in log-odds: ``l_t = l_{t-1} + log(p / (1 - p)) - l_0``.

    ``l_prev``: previous log-odds of occupancy, ``p``: P(occupied | current reading) from the
    sensor model, ``l0``: prior log-odds (0 for the prior 0.5).
    """
    p = np.asarray(p, dtype=np.float64)
    return l_prev + np.log(p / (1.0 - p)) - l0


def probability(logodds: np.ndarray | float) -> np.ndarray:
    """P(occupied) from log-odds."""
    return 1.0 / (1.0 + np.exp(-np.asarray(logodds, dtype=np.float64)))


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@numba.njit(cache=True)
def _cells_and_inputs(anchor, pose, cell_xy, ranges, sx, sy, sc, ss, world, robot, inputs):
    """Cell centres in the odometry frame (``world``) and robot frame (``robot``), and the
    sensor-model inputs of every cell."""
    ca, sa = np.cos(anchor[2]), np.sin(anchor[2])
    cp, sp = np.cos(pose[2]), np.sin(pose[2])
    for i in range(cell_xy.shape[0]):
        x, y = cell_xy[i, 0], cell_xy[i, 1]
        wx = anchor[0] + ca * x - sa * y
        wy = anchor[1] + sa * x + ca * y
        world[i, 0] = wx
        world[i, 1] = wy
        dx, dy = wx - pose[0], wy - pose[1]
        robot[i, 0] = cp * dx + sp * dy
        robot[i, 1] = -sp * dx + cp * dy
    _sensor_inputs(ranges, robot[:, 0], robot[:, 1], sx, sy, sc, ss, inputs)


@numba.njit(cache=True)
def _bayes_step(logodds, p, clamp):
    """In-place eq. (1) (prior 0.5) with saturation at +/-clamp."""
    for i in range(logodds.shape[0]):
        q = min(max(p[i], 1e-6), 1.0 - 1e-6)
        v = logodds[i] + np.log(q / (1.0 - q))
        logodds[i] = min(clamp, max(-clamp, v))


@numba.njit(cache=True)
def _evidence_step(logodds, evidence, clamp):
    """In-place eq. (1) (prior 0.5) from the readings' log-odds ``evidence``, saturated at
    +/-clamp."""
    for i in range(logodds.shape[0]):
        logodds[i] = min(clamp, max(-clamp, logodds[i] + evidence[i]))


@numba.njit(cache=True)
def _resample(grid, old, new, res):
    """Previous grid (anchor ``old``) read at the cell centres of anchor ``new``; 0 outside."""
    n = grid.shape[0]
    out = np.zeros_like(grid)
    c_o, s_o = np.cos(old[2]), np.sin(old[2])
    c_n, s_n = np.cos(new[2]), np.sin(new[2])
    half = n / 2.0
    for iy in range(n):
        for ix in range(n):
            lx = (ix - half + 0.5) * res
            ly = (iy - half + 0.5) * res
            wx = new[0] + c_n * lx - s_n * ly - old[0]
            wy = new[1] + s_n * lx + c_n * ly - old[1]
            ox = c_o * wx + s_o * wy
            oy = -s_o * wx + c_o * wy
            jx = int(np.floor(ox / res + half))
            jy = int(np.floor(oy / res + half))
            if 0 <= jx < n and 0 <= jy < n:
                out[iy, ix] = grid[jy, jx]
    return out


class LocalGrid:
    """Robot-centred log-odds grid (``logodds`` [iy, ix] in the anchor frame, x forward).

    ``sensor_model``: callable (s1, s2, theta, d) -> P (default:
    :func:`nearest_cone_cell_model`); one with a ``log_odds(inputs (N, 4)) -> (N,)`` method
    (a SensorNetwork) gives the log-odds straight. ``clamp``: log-odds saturation so that
    cells can change their mind.
    """

    def __init__(
        self,
        sensor_model: CellModel = nearest_cone_cell_model,
        size: int = 14,
        resolution: float = 0.1,
        clamp: float = 4.0,
        rotate_tol: float = np.deg2rad(5.0),
    ) -> None:
        self.sensor_model = sensor_model
        self.size = size
        self.resolution = resolution
        self.clamp = clamp
        self.rotate_tol = rotate_tol
        self.logodds = np.zeros((size, size))
        self.anchor: np.ndarray | None = None
        idx = (np.arange(size) - size / 2 + 0.5) * resolution
        gx, gy = np.meshgrid(idx, idx)
        #: (N, 2) cell centres in the anchor frame, row-major [iy, ix].
        self.cell_xy = np.column_stack([gx.ravel(), gy.ravel()])
        n = size * size
        self._world = np.zeros((n, 2))
        self._robot = np.zeros((n, 2))
        #: (N, 4) sensor-model inputs (s1, s2, theta, d) of the last update.
        self.inputs = np.zeros((n, 4))

    def reset(self) -> None:
        """Forget everything (prior 0.5 everywhere)."""
        self.logodds[:] = 0.0
        self.anchor = None

    def _follow(self, pose: np.ndarray) -> None:
        a = self.anchor
        if a is None:
            self.anchor = pose.copy()
            return
        if abs(_wrap(pose[2] - a[2])) > self.rotate_tol:
            new = pose.copy()
        else:
            c, s = math.cos(a[2]), math.sin(a[2])
            dx, dy = pose[0] - a[0], pose[1] - a[1]
            res = self.resolution
            kx, ky = round((c * dx + s * dy) / res), round((-s * dx + c * dy) / res)
            if kx == 0 and ky == 0:
                return
            new = np.array([a[0] + (c * kx - s * ky) * res, a[1] + (s * kx + c * ky) * res, a[2]])
        self.logodds = _resample(self.logodds, a, new, self.resolution)
        self.anchor = new

    def cells_world(self) -> np.ndarray:
        """(N, 2) cell centres in the odometry frame (m), row-major [iy, ix], as of the
        last update."""
        return self._world

    def update(self, ranges: np.ndarray, odom_pose: np.ndarray) -> None:
        """Integrate one sonar scan ``ranges`` (16,) m taken at ``odom_pose`` (x, y, theta)."""
        pose = np.asarray(odom_pose, dtype=np.float64)
        self._follow(pose)
        inp = self.inputs
        ranges = np.asarray(ranges, dtype=np.float64)
        _cells_and_inputs(
            self.anchor, pose, self.cell_xy, ranges, *SONAR_GEOMETRY, self._world, self._robot, inp
        )
        log_odds = getattr(self.sensor_model, "log_odds", None)
        if log_odds is not None:
            _evidence_step(self.logodds.reshape(-1), log_odds(inp), self.clamp)
            return
        p = np.asarray(self.sensor_model(inp[:, 0], inp[:, 1], inp[:, 2], inp[:, 3]), np.float64)
        _bayes_step(self.logodds.reshape(-1), p, self.clamp)

    def probabilities(self) -> np.ndarray:
        """P(occupied) per cell [iy, ix]."""
        return probability(self.logodds)

    def cells_above(self, p_min: float) -> np.ndarray:
        """Odometry-frame centres (K, 2) of the cells with P(occupied) > ``p_min``."""
        mask = self.logodds.ravel() > np.log(p_min / (1.0 - p_min))
        return self.cells_world()[mask]

    def cells_below(self, p_max: float) -> np.ndarray:
        """Odometry-frame centres (K, 2) of the cells with P(occupied) < ``p_max``."""
        mask = self.logodds.ravel() < np.log(p_max / (1.0 - p_max))
        return self.cells_world()[mask]
