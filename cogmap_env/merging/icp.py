"""Iterative closest point refinement of a transform B -> A on occupied cell centres.

Point-to-line by default (each A point's line normal from its nearest neighbours, which suits
walls sampled on a grid), point-to-point on request. Outliers are rejected by a distance
threshold that shrinks geometrically from ``max_dist`` to ``min_dist`` (m); pairs farther than
the current threshold are ignored.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from cogmap_env.merging.geometry import Transform, apply, compose, fit_rigid, wrap


@dataclass
class IcpResult:
    """Refined transform B -> A, inlier count and share (of B's points), RMS inlier distance (m)."""

    transform: Transform
    inliers: int
    inlier_ratio: float
    rmse: float
    iterations: int


def _normals(points: np.ndarray, tree: cKDTree, k: int = 6) -> np.ndarray:
    """Unit normals (K, 2) of the local line through each point's k nearest neighbours."""
    k = min(k, len(points))
    _, idx = tree.query(points, k=k)
    nb = points[idx.reshape(len(points), -1)]
    d = nb - nb.mean(axis=1, keepdims=True)
    sxx = (d[..., 0] ** 2).sum(1)
    syy = (d[..., 1] ** 2).sum(1)
    sxy = (d[..., 0] * d[..., 1]).sum(1)
    angle = 0.5 * np.arctan2(2.0 * sxy, sxx - syy)  # direction of the line
    return np.column_stack([-np.sin(angle), np.cos(angle)])


class IcpTarget:
    """Map A's occupied points prepared once (KD-tree, normals) for several ICP runs."""

    def __init__(self, points: np.ndarray) -> None:
        self.points = np.asarray(points, dtype=float).reshape(-1, 2)
        self.tree = cKDTree(self.points)
        self._normals: np.ndarray | None = None

    @property
    def normals(self) -> np.ndarray:
        if self._normals is None:
            self._normals = _normals(self.points, self.tree)
        return self._normals


def icp(
    target: IcpTarget | np.ndarray,
    source: np.ndarray,
    initial: Transform,
    max_dist: float = 0.6,
    min_dist: float = 0.15,
    shrink: float = 0.7,
    iterations: int = 20,
    point_to_line: bool = True,
    tol: float = 5e-4,
) -> IcpResult:
    """Refine ``initial`` (B -> A) so that ``source`` (B's points) lies on ``target`` (A's)."""
    tgt = target if isinstance(target, IcpTarget) else IcpTarget(target)
    src = np.asarray(source, dtype=float).reshape(-1, 2)
    transform = tuple(float(v) for v in initial)
    threshold = max_dist
    done = 0
    if len(src) == 0 or len(tgt.points) < 2:
        return IcpResult(transform, 0, 0.0, 0.0, 0)
    for _ in range(iterations):
        done += 1
        moved = apply(transform, src)
        dist, idx = tgt.tree.query(moved, distance_upper_bound=threshold)
        ok = np.isfinite(dist)
        if ok.sum() < 3:
            break
        p, q = moved[ok], tgt.points[idx[ok]]
        if point_to_line:
            n = tgt.normals[idx[ok]]
            # Linearised: minimise sum(((I + dtheta J) p + t - q) . n)^2 over (tx, ty, dtheta).
            a = np.column_stack([n[:, 0], n[:, 1], p[:, 0] * n[:, 1] - p[:, 1] * n[:, 0]])
            b = ((q - p) * n).sum(1)
            sol = np.linalg.solve(a.T @ a + 1e-9 * np.eye(3), a.T @ b)
            step = (float(sol[0]), float(sol[1]), float(np.clip(sol[2], -0.3, 0.3)))
        else:
            step = fit_rigid(p, q)
        transform = compose(step, transform)
        converged = np.hypot(step[0], step[1]) < tol and abs(step[2]) < tol
        if converged and threshold <= min_dist:
            break
        threshold = min_dist if converged else max(min_dist, threshold * shrink)
    moved = apply(transform, src)
    dist, _ = tgt.tree.query(moved, distance_upper_bound=min_dist)
    ok = np.isfinite(dist)
    rmse = float(np.sqrt(np.mean(dist[ok] ** 2))) if ok.any() else 0.0
    return IcpResult(
        (transform[0], transform[1], float(wrap(transform[2]))),
        int(ok.sum()),
        float(ok.mean()),
        rmse,
        done,
    )
