"""Rigid 2D transforms (x, y, theta) and the least-squares fit between point sets.

A transform ``(x, y, theta)`` maps a point ``p`` of frame B into frame A as
``R(theta) @ p + (x, y)``; metres and radians.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

Transform = tuple[float, float, float]


def wrap(angle):
    """Wrap an angle (rad), scalar or array, to [-pi, pi)."""
    wrapped = (np.asarray(angle, dtype=float) + np.pi) % (2.0 * np.pi) - np.pi
    return float(wrapped) if wrapped.ndim == 0 else wrapped


def rotation(theta: float) -> np.ndarray:
    """The 2 x 2 rotation matrix of angle ``theta`` (rad)."""
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s], [s, c]])


def apply(transform: Transform, points: np.ndarray) -> np.ndarray:
    """Map (K, 2) points (m) through ``transform``."""
    x, y, theta = transform
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    return pts @ rotation(theta).T + (x, y)


def compose(t_ab: Transform, t_bc: Transform) -> Transform:
    """The transform C -> A of ``t_ab`` (B -> A) after ``t_bc`` (C -> B)."""
    x, y = apply(t_ab, np.array([t_bc[:2]]))[0]
    return (float(x), float(y), float(wrap(t_ab[2] + t_bc[2])))


def invert(t_ab: Transform) -> Transform:
    """The transform A -> B of ``t_ab`` (B -> A)."""
    x, y, theta = t_ab
    bx, by = -(rotation(-theta) @ (x, y))
    return (float(bx), float(by), float(wrap(-theta)))


def to_frame(frame: Sequence[float], points: np.ndarray) -> np.ndarray:
    """Points (K, 2) (m) of the parent frame expressed in ``frame`` (x, y m, theta rad): the
    inverse of `from_frame`. Element by element with `math.cos` (the agents' arithmetic),
    where `apply` is a matrix product: the two may differ in the last bit."""
    c, s = math.cos(frame[2]), math.sin(frame[2])
    d = np.asarray(points, dtype=np.float64).reshape(-1, 2) - frame[:2]
    return np.column_stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]])


def from_frame(frame: Sequence[float], points: np.ndarray) -> np.ndarray:
    """Points (K, 2) (m) given in ``frame`` (x, y m, theta rad) expressed in its parent, element
    by element like `to_frame`."""
    c, s = math.cos(frame[2]), math.sin(frame[2])
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    return np.column_stack(
        [frame[0] + c * p[:, 0] - s * p[:, 1], frame[1] + s * p[:, 0] + c * p[:, 1]]
    )


def fit_rigid(src: np.ndarray, dst: np.ndarray, weights: np.ndarray | None = None) -> Transform:
    """Least-squares rigid transform taking ``src`` (K, 2) onto ``dst`` (K, 2) (Kabsch in 2D).

    Needs K >= 2 distinct points; with K == 1 the rotation is 0 and only the shift is fitted.
    """
    src = np.asarray(src, dtype=float).reshape(-1, 2)
    dst = np.asarray(dst, dtype=float).reshape(-1, 2)
    w = np.ones(len(src)) if weights is None else np.asarray(weights, dtype=float)
    w = w / w.sum()
    cs, cd = w @ src, w @ dst
    s, d = src - cs, dst - cd
    num = np.sum(w * (s[:, 0] * d[:, 1] - s[:, 1] * d[:, 0]))
    den = np.sum(w * (s[:, 0] * d[:, 0] + s[:, 1] * d[:, 1]))
    theta = float(np.arctan2(num, den)) if len(src) > 1 else 0.0
    tx, ty = cd - rotation(theta) @ cs
    return (float(tx), float(ty), theta)


def fit_shift(src: np.ndarray, dst: np.ndarray, theta: float) -> Transform:
    """Least-squares shift taking ``src`` onto ``dst`` for a fixed rotation ``theta`` (rad)."""
    src = np.asarray(src, dtype=float).reshape(-1, 2)
    dst = np.asarray(dst, dtype=float).reshape(-1, 2)
    tx, ty = (dst - src @ rotation(theta).T).mean(axis=0)
    return (float(tx), float(ty), float(wrap(theta)))


def transform_error(
    estimate: Transform, truth: Transform, at: np.ndarray | None = None
) -> tuple[float, float]:
    """Translation (m) and absolute rotation (rad) difference between two transforms.

    The translation error is measured at point ``at`` of the source frame (e.g. the map's
    centroid, where it matters) and at the frame origin when ``at`` is None.
    """
    p = np.zeros((1, 2)) if at is None else np.asarray(at, dtype=float).reshape(1, 2)
    d = apply(estimate, p)[0] - apply(truth, p)[0]
    return float(np.hypot(*d)), float(abs(wrap(estimate[2] - truth[2])))


def point_image(
    points: np.ndarray,
    origin: np.ndarray,
    res: float,
    shape: tuple[int, int],
    dtype: type = np.float32,
) -> np.ndarray:
    """Binary image [iy, ix] of `shape` with 1 in the cells (of `res` m, lower-left corner
    at `origin`) that hold any of `points` (K, 2); points outside are dropped."""
    img = np.zeros(shape, dtype=dtype)
    if len(points) == 0:
        return img
    idx = np.floor((points - origin) / res).astype(np.int64)
    ok = (idx[:, 0] >= 0) & (idx[:, 1] >= 0) & (idx[:, 0] < shape[1]) & (idx[:, 1] < shape[0])
    img[idx[ok, 1], idx[ok, 0]] = 1.0
    return img


def dominant_orientation(
    points: np.ndarray, bin_size: float = 0.1, step: float = np.deg2rad(1.0), min_gain: float = 1.1
) -> float | None:
    """Dominant wall orientation (rad, in [-pi/4, pi/4)) of occupied cell centres, or None.

    For each rotation in ``step`` over 90 deg the points are projected on the two rotated
    axes and binned (``bin_size`` m); walls along those axes pile into few bins, so the
    orientation maximising the summed squared bin counts wins (refined by a parabola through
    its neighbours). None when that peak is not ``min_gain`` times the median over rotations
    (no dominant pair of perpendicular directions), or with too few points.
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(pts) < 20:
        return None
    pts = pts - pts.mean(axis=0)
    angles = np.arange(-np.pi / 4, np.pi / 4, step)
    c, s = np.cos(angles)[:, None], np.sin(angles)[:, None]
    scores = np.zeros(len(angles))
    for proj in (c * pts[:, 0] + s * pts[:, 1], -s * pts[:, 0] + c * pts[:, 1]):
        idx = np.floor(proj / bin_size).astype(np.int64)
        idx -= idx.min(axis=1, keepdims=True)
        width = int(idx.max()) + 1
        flat = (idx + np.arange(len(angles))[:, None] * width).ravel()
        counts = np.bincount(flat, minlength=len(angles) * width).astype(float)
        scores += (counts.reshape(len(angles), width) ** 2).sum(axis=1)
    k = int(np.argmax(scores))
    if scores[k] < min_gain * np.median(scores):
        return None
    lo, mid, hi = scores[k - 1], scores[k], scores[(k + 1) % len(scores)]
    denom = lo - 2.0 * mid + hi
    offset = 0.5 * (lo - hi) / denom if denom < 0 else 0.0
    return float(wrap((angles[k] + offset * step) * 4.0) / 4.0)


def true_relative_transform(start_a: np.ndarray, start_b: np.ndarray) -> Transform:
    """The transform taking robot B's start (odometry) frame into robot A's, from world poses."""
    return compose(invert(tuple(float(v) for v in start_a)), tuple(float(v) for v in start_b))
