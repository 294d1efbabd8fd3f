"""Ideal sonar for the mapping tests: ray-box intersection against axis-aligned boxes.

Ground truth lives only here, in the tests; the mapping library sees the ranges alone.
"""

from __future__ import annotations

import numpy as np

from cogmap_env.robot import SONAR_CONE, SONAR_MAX_RANGE, SONAR_MIN_RANGE, SONAR_POSES


def ray_boxes(origins: np.ndarray, dirs: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """Distance along unit ``dirs`` (R, 2) from ``origins`` (R, 2) to the nearest of
    ``boxes`` (B, 4) x0 y0 x1 y1 (slab method); inf where nothing is hit."""
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / dirs[:, None, :]
        t1 = (boxes[None, :, :2] - origins[:, None, :]) * inv
        t2 = (boxes[None, :, 2:] - origins[:, None, :]) * inv
    t1 = np.nan_to_num(t1, nan=-np.inf)
    t2 = np.nan_to_num(t2, nan=np.inf)
    tmin = np.minimum(t1, t2).max(axis=2)
    tmax = np.maximum(t1, t2).min(axis=2)
    hit = tmax >= np.maximum(tmin, 0.0)
    return np.where(hit, np.maximum(tmin, 0.0), np.inf).min(axis=1)


def ideal_sonar(pose: np.ndarray, boxes: np.ndarray, rays: int = 5) -> np.ndarray:
    """(16,) ideal readings at world ``pose``: nearest echo of ``rays`` rays over each cone,
    no noise, no specular loss, clipped to the sonar's range."""
    x, y, th = pose
    c, s = np.cos(th), np.sin(th)
    sx, sy, sh = SONAR_POSES.T
    o = np.column_stack([x + c * sx - s * sy, y + s * sx + c * sy])
    off = np.linspace(-SONAR_CONE / 2, SONAR_CONE / 2, rays)
    ang = (th + sh)[:, None] + off[None, :]
    d = np.stack([np.cos(ang), np.sin(ang)], axis=-1).reshape(-1, 2)
    r = ray_boxes(np.repeat(o, rays, axis=0), d, np.asarray(boxes, float)).reshape(16, rays)
    return np.clip(r.min(axis=1), SONAR_MIN_RANGE, SONAR_MAX_RANGE)


TURN_STEP = np.deg2rad(10.0)


def box_loop(box, clearance=0.6, step=0.05, turn=TURN_STEP, laps=1.1, heading0=0.0):
    """World poses (K, 3) of a robot driving a rectangle ``clearance`` m around ``box``
    (box on its left), turning in place at the corners; starts at heading ``heading0``."""
    x0, y0, x1, y1 = box
    pts = np.array(
        [[x0 - clearance, y0 - clearance], [x1 + clearance, y0 - clearance],
         [x1 + clearance, y1 + clearance], [x0 - clearance, y1 + clearance]]
    )  # fmt: skip
    poses = [(*pts[0], heading0)]
    th, p = heading0, pts[0]
    total, perim = 0.0, 2 * (x1 - x0 + y1 - y0 + 4 * clearance)
    i = 0
    while total < laps * perim:
        a, b = pts[i % 4], pts[(i + 1) % 4]
        target = np.arctan2(b[1] - a[1], b[0] - a[0])
        while abs(np.angle(np.exp(1j * (target - th)))) > 1e-9:
            th += np.clip(np.angle(np.exp(1j * (target - th))), -turn, turn)
            poses.append((*p, th))
        n = int(round(np.linalg.norm(b - a) / step))
        for k in range(1, n + 1):
            p = a + (b - a) * k / n
            total += step
            poses.append((*p, th))
            if total >= laps * perim:
                break
        i += 1
    return np.array(poses)


def to_frame(poses: np.ndarray, origin: np.ndarray) -> np.ndarray:
    """``poses`` (K, 3) expressed in the frame of pose ``origin`` (odometry without noise)."""
    c, s = np.cos(origin[2]), np.sin(origin[2])
    dx, dy = poses[:, 0] - origin[0], poses[:, 1] - origin[1]
    th = np.angle(np.exp(1j * (poses[:, 2] - origin[2])))
    return np.column_stack([c * dx + s * dy, -s * dx + c * dy, th])


def points_to_frame(xy: np.ndarray, origin: np.ndarray) -> np.ndarray:
    """World points (K, 2) in the frame of pose ``origin``."""
    return to_frame(np.column_stack([xy, np.zeros(len(xy))]), origin)[:, :2]


def test_ideal_sonar_reads_a_wall_ahead():
    wall = np.array([[2.0, -5.0, 2.5, 5.0]])
    r = ideal_sonar(np.array([0.0, 0.0, 0.0]), wall)
    # front sonars 3 and 4 sit at x = 0.166 heading +-10 deg; their rays nearest the wall
    # normal are 2.5 deg off it.
    assert np.allclose(r[[3, 4]], (2.0 - 0.166) / np.cos(np.deg2rad(2.5)), atol=1e-9)
    # rear sonars see nothing: max range.
    assert np.all(r[[9, 10, 11, 12, 13, 14]] == SONAR_MAX_RANGE)
