"""Scan-to-map matching of one sonar scan against the echoes mapped so far (point-to-line ICP).

The metric mapper integrates each robot's scans at its odometry pose; the Pioneer odometry
drifts a few per cent of the distance travelled, so over an episode a robot's later rays
cross walls it mapped earlier (with an exact sonar, drift is the whole of the false-free
share). Before a scan is integrated, `match_scan` corrects the pose predicted by the
odometry so that the scan's echo endpoints fall on the echoes already mapped there.

The map to match against is an *echo-point grid* aligned with the occupancy grid: per cell,
the running mean position of the echo endpoints that fell in it (m) and their count, so
the match is not bound to the 0.1 m cells (a match to occupancy cells pulls every endpoint
toward a cell centre, up to 5 cm, the same way along a straight wall). Each endpoint's
correspondence is the nearest mean point among its cell's 3 x 3 neighbourhood within
`gate` (m); the residual is its distance along the wall's normal there (the principal axis
of the neighbourhood's points), as in Censi's PL-ICP. Where the points form no line the
endpoint is not used: from a few scans 5 cm apart, a nearest point lies along the wall
where an earlier beam met it, and point-to-point matching would pull each scan back
toward the earlier poses. Residuals are weighted by Cauchy's robust weight of scale `scale`
(m), so a correspondence with another wall or a moved teammate counts little. Each
Gauss-Newton step solves the 3 x 3 normal equations with a prior toward the prediction
(weights in units of one endpoint), and the correction of one scan is
capped at `max_step` (m) and `max_turn` (rad), so a scan that meets no mapped echo leaves
the odometry's prediction alone. It uses only the robot's own readings and the maps built
from the team's readings: the metric pipeline's maps stay what the robots could build.
"""

from __future__ import annotations

import math

import numba
import numpy as np

#: Layout of the matcher's parameters (a slice of `BeamModel.params`).
ITERATIONS, PRIOR_XY, PRIOR_THETA, MAX_STEP, MAX_TURN, MIN_MATCHES, GATE, MEMORY, SCALE = range(9)
N_PARAMS = 9


@numba.njit(cache=True, inline="always")
def wrap(a):
    """Angle a (rad) wrapped to [-pi, pi)."""
    return a - 2.0 * math.pi * math.floor((a + math.pi) / (2.0 * math.pi))


@numba.njit(cache=True, inline="always")
def echo_endpoints(ranges, sonar_poses, max_range, min_range, ex, ey):
    """The echoes' endpoints on their transducers' axes in the robot frame (m) into ex, ey
    (S,); returns how many (no-echo, NaN and too-short readings have none)."""
    n = 0
    for k in range(sonar_poses.shape[0]):
        r = ranges[k]
        if math.isnan(r) or r >= max_range - 1e-3 or r < min_range:
            continue
        a = sonar_poses[k, 2]
        ex[n] = sonar_poses[k, 0] + r * math.cos(a)
        ey[n] = sonar_poses[k, 1] + r * math.sin(a)
        n += 1
    return n


@numba.njit(cache=True)
def add_echo_points(points, ox, oy, res, pose, ranges, sonar_poses, max_range, min_range, memory):
    """Add the scan's echo endpoints at `pose` (x, y, theta in the grid's frame; m, rad) to
    `points` [iy, ix, (sum x, sum y, count)]; a cell's count stays at most `memory` (older
    endpoints weigh less from then on)."""
    ny, nx = points.shape[0], points.shape[1]
    c, s = math.cos(pose[2]), math.sin(pose[2])
    ex = np.empty(sonar_poses.shape[0])
    ey = np.empty(sonar_poses.shape[0])
    for k in range(echo_endpoints(ranges, sonar_poses, max_range, min_range, ex, ey)):
        wx = pose[0] + c * ex[k] - s * ey[k]
        wy = pose[1] + s * ex[k] + c * ey[k]
        ix, iy = int(math.floor((wx - ox) / res)), int(math.floor((wy - oy) / res))
        if not (0 <= ix < nx and 0 <= iy < ny):
            continue
        n = points[iy, ix, 2]
        if n >= memory:
            keep = (memory - 1.0) / n
            points[iy, ix, 0] *= keep
            points[iy, ix, 1] *= keep
            n = memory - 1.0
        points[iy, ix, 0] += wx
        points[iy, ix, 1] += wy
        points[iy, ix, 2] = n + 1.0


@numba.njit(cache=True, inline="always")
def _correspondence(points, ox, oy, res, wx, wy, gate):
    """The nearest mapped mean point to (wx, wy) in its 3 x 3 cells within `gate` (m), and
    the unit normal of the neighbourhood's points there (0, 0: no line); found = False when
    none."""
    ny, nx = points.shape[0], points.shape[1]
    ix, iy = int(math.floor((wx - ox) / res)), int(math.floor((wy - oy) / res))
    best = gate * gate
    px = py = 0.0
    found = False
    sw = sx = sy = sxx = sxy = syy = 0.0
    for j in range(iy - 1, iy + 2):
        if not 0 <= j < ny:
            continue
        for i in range(ix - 1, ix + 2):
            if not 0 <= i < nx:
                continue
            n = points[j, i, 2]
            if n <= 0.0:
                continue
            mx, my = points[j, i, 0] / n, points[j, i, 1] / n
            sw += 1.0
            sx += mx
            sy += my
            sxx += mx * mx
            sxy += mx * my
            syy += my * my
            d = (mx - wx) ** 2 + (my - wy) ** 2
            if d < best:
                best, px, py, found = d, mx, my, True
    nxn = nyn = 0.0
    if found and sw >= 3.0:
        cx, cy = sx / sw, sy / sw
        a, b, d = sxx / sw - cx * cx, sxy / sw - cx * cy, syy / sw - cy * cy
        # eigenvalues of [[a, b], [b, d]]; a line when the small one is well below the large
        half, root = 0.5 * (a + d), math.sqrt(0.25 * (a - d) ** 2 + b * b)
        small, large = half - root, half + root
        if large > 0.0 and small < 0.05 * large:
            # the normal is the eigenvector of the small eigenvalue
            vx, vy = (b, small - a) if abs(b) > 1e-12 else ((1.0, 0.0) if a <= d else (0.0, 1.0))
            norm = math.hypot(vx, vy)
            nxn, nyn = vx / norm, vy / norm
    return found, px, py, nxn, nyn


@numba.njit(cache=True)
def match_scan(points, ox, oy, res, pose, ranges, sonar_poses, p, max_range, min_range, out):
    """Correct `pose` (x, y, theta in the grid's frame; m, rad) so the scan `ranges` (S,)
    (m) fits the echo points mapped so far (module docstring); writes the matched pose into
    `out` (3,) and returns the number of endpoints matched in the last step (0: `out` is
    `pose`). `p` holds the parameters in the order ITERATIONS ... SCALE."""
    out[0], out[1], out[2] = pose[0], pose[1], pose[2]
    iterations, min_matches = int(p[ITERATIONS]), int(p[MIN_MATCHES])
    ex = np.empty(sonar_poses.shape[0])
    ey = np.empty(sonar_poses.shape[0])
    n = echo_endpoints(ranges, sonar_poses, max_range, min_range, ex, ey)
    if n < min_matches or iterations <= 0:
        return 0
    x, y, th = pose[0], pose[1], pose[2]
    used = 0
    for _ in range(iterations):
        c, s = math.cos(th), math.sin(th)
        h00 = h01 = h02 = h11 = h12 = h22 = 0.0
        b0 = b1 = b2 = 0.0
        used = 0
        for k in range(n):
            wx = x + c * ex[k] - s * ey[k]
            wy = y + s * ex[k] + c * ey[k]
            found, px, py, nx_, ny_ = _correspondence(points, ox, oy, res, wx, wy, p[GATE])
            if not found:
                continue
            # d(world endpoint) / d(theta)
            tx, ty = -s * ex[k] - c * ey[k], c * ex[k] - s * ey[k]
            if nx_ == 0.0 and ny_ == 0.0:
                # no line there: a nearest point pulls along the wall toward where the
                # earlier scans' beams met it, i.e. back toward the earlier poses
                continue
            e = nx_ * (px - wx) + ny_ * (py - wy)  # one residual along the wall's normal
            # Cauchy weight: a wrong correspondence (another wall, a moved teammate) counts
            # little
            w = 1.0 / (1.0 + (e / p[SCALE]) ** 2)
            if w < 0.1:
                continue
            used += 1
            jx, jy, jt = nx_, ny_, nx_ * tx + ny_ * ty
            h00 += w * jx * jx
            h01 += w * jx * jy
            h02 += w * jx * jt
            h11 += w * jy * jy
            h12 += w * jy * jt
            h22 += w * jt * jt
            b0 += w * jx * e
            b1 += w * jy * e
            b2 += w * jt * e
        if used < min_matches:
            used = 0
            break
        # the prior pulls back toward the odometry's prediction
        wxy, wth = p[PRIOR_XY], p[PRIOR_THETA]
        h00 += wxy
        h11 += wxy
        h22 += wth
        b0 += wxy * (pose[0] - x)
        b1 += wxy * (pose[1] - y)
        b2 -= wth * wrap(th - pose[2])
        # the symmetric 3 x 3 system by Cramer's rule
        c00 = h11 * h22 - h12 * h12
        c01 = h02 * h12 - h01 * h22
        c02 = h01 * h12 - h02 * h11
        det = h00 * c00 + h01 * c01 + h02 * c02
        if not abs(det) > 1e-12:
            used = 0
            break
        c11 = h00 * h22 - h02 * h02
        c12 = h01 * h02 - h00 * h12
        c22 = h00 * h11 - h01 * h01
        x += (c00 * b0 + c01 * b1 + c02 * b2) / det
        y += (c01 * b0 + c11 * b1 + c12 * b2) / det
        th += (c02 * b0 + c12 * b1 + c22 * b2) / det
    if used == 0:
        return 0
    dx, dy = x - pose[0], y - pose[1]
    d = math.hypot(dx, dy)
    if d > p[MAX_STEP]:
        dx *= p[MAX_STEP] / d
        dy *= p[MAX_STEP] / d
    dt = min(max(wrap(th - pose[2]), -p[MAX_TURN]), p[MAX_TURN])
    out[0], out[1], out[2] = pose[0] + dx, pose[1] + dy, wrap(pose[2] + dt)
    return used
