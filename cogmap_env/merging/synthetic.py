"""Synthetic rectilinear worlds and partial robot maps of them, for tests and benchmarks.

A world is a rectilinear room outline (counter-clockwise polygon, free inside) with
axis-aligned boxes. A robot's map is what lies inside a world-frame rectangle ``region``
(everything there is seen), expressed in the robot's own frame: ``pose`` (x, y, theta) is
the transform world -> robot frame. Boundaries cut by the region end in "corners" that are
not real corners (random type, as a corner detector could report either).
"""

from __future__ import annotations

from dataclasses import dataclass

import networkx as nx
import numpy as np

from cogmap_env.merging.geometry import Transform, apply, compose, invert, wrap
from cogmap_env.merging.inputs import MergeInput


@dataclass
class SyntheticWorld:
    """Room outline (M, 2) counter-clockwise, free inside, and boxes (K, 4) x0 y0 x1 y1 (m)."""

    room: np.ndarray
    boxes: np.ndarray

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        lo, hi = self.room.min(axis=0), self.room.max(axis=0)
        return (float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1]))

    def outlines(self) -> list[tuple[np.ndarray, bool]]:
        """(vertices, is_room) of every closed boundary, counter-clockwise."""
        out = [(np.asarray(self.room, dtype=float), True)]
        for x0, y0, x1, y1 in self.boxes:
            out.append((np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=float), False))
        return out


def random_world(
    rng: np.random.Generator,
    size: tuple[float, float] = (20.0, 20.0),
    n_boxes: int = 14,
    box_size: tuple[float, float] = (0.6, 3.0),
    gap: float = 1.0,
) -> SyntheticWorld:
    """A rectangular room of ``size`` (m) with up to ``n_boxes`` separated random boxes."""
    w, h = size
    boxes: list[tuple[float, float, float, float]] = []
    for _ in range(n_boxes * 30):
        if len(boxes) >= n_boxes:
            break
        bw, bh = rng.uniform(*box_size, size=2)
        x0 = rng.uniform(gap, w - gap - bw)
        y0 = rng.uniform(gap, h - gap - bh)
        cand = (x0, y0, x0 + bw, y0 + bh)
        if all(
            cand[0] > b[2] + gap
            or cand[2] < b[0] - gap
            or cand[1] > b[3] + gap
            or cand[3] < b[1] - gap
            for b in boxes
        ):
            boxes.append(cand)
    room = np.array([[0.0, 0.0], [w, 0.0], [w, h], [0.0, h]])
    return SyntheticWorld(room, np.array(boxes, dtype=float).reshape(-1, 4))


def _clip(p: np.ndarray, q: np.ndarray, region) -> tuple[float, float] | None:
    """Liang-Barsky: parameter interval of segment p->q inside the rectangle, or None."""
    t0, t1 = 0.0, 1.0
    d = q - p
    for pk, qk in (
        (-d[0], p[0] - region[0]),
        (d[0], region[2] - p[0]),
        (-d[1], p[1] - region[1]),
        (d[1], region[3] - p[1]),
    ):
        if abs(pk) < 1e-12:
            if qk < 0:
                return None
            continue
        r = qk / pk
        if pk < 0:
            t0 = max(t0, r)
        else:
            t1 = min(t1, r)
    return (t0, t1) if t1 - t0 > 1e-9 else None


def visible_chains(vertices: np.ndarray, region) -> list[tuple[list[np.ndarray], list[bool], bool]]:
    """Parts of a closed outline inside ``region``: (points, is_real_corner, closed)."""
    n = len(vertices)
    x0, y0, x1, y1 = region
    inside = [(x0 <= v[0] <= x1) and (y0 <= v[1] <= y1) for v in vertices]
    if all(inside):
        return [([v for v in vertices], [True] * n, True)]
    start = inside.index(False)
    chains, pts, real = [], [], []
    for k in range(n):
        i = (start + k) % n
        p, q = vertices[i], vertices[(i + 1) % n]
        piece = _clip(p, q, region)
        if piece is None:
            if pts:
                chains.append((pts, real, False))
                pts, real = [], []
            continue
        t0, t1 = piece
        if not pts or t0 > 1e-9:
            if pts:
                chains.append((pts, real, False))
            pts, real = [p + t0 * (q - p)], [t0 <= 1e-9]
        pts.append(p + t1 * (q - p))
        real.append(t1 >= 1.0 - 1e-9)
        if t1 < 1.0 - 1e-9:
            chains.append((pts, real, False))
            pts, real = [], []
    if pts:
        chains.append((pts, real, False))
    return [c for c in chains if len(c[0]) >= 2]


def _corner_kind(vertices: np.ndarray, i: int, is_room: bool) -> str:
    prev, cur, nxt = vertices[i - 1], vertices[i], vertices[(i + 1) % len(vertices)]
    a, b = cur - prev, nxt - cur
    left = a[0] * b[1] - a[1] * b[0] > 0
    return "concave" if left == is_room else "convex"


def _inside_polygon(points: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Even-odd point-in-polygon test for (K, 2) points."""
    x, y = points[:, 0], points[:, 1]
    inside = np.zeros(len(points), dtype=bool)
    for (xa, ya), (xb, yb) in zip(poly, np.roll(poly, -1, axis=0), strict=True):
        cross = (ya > y) != (yb > y)
        with np.errstate(divide="ignore", invalid="ignore"):
            xi = xa + (y - ya) * (xb - xa) / (yb - ya)
        inside ^= cross & (x < xi)
    return inside


def make_map(
    world: SyntheticWorld,
    region: tuple[float, float, float, float],
    pose: Transform = (0.0, 0.0, 0.0),
    rng: np.random.Generator | None = None,
    corner_noise: float = 0.0,
    point_noise: float = 0.0,
    theta_noise: float = 0.0,
    resolution: float = 0.1,
    with_free: bool = True,
) -> MergeInput:
    """The partial map of ``world`` seen in ``region``, in the frame given by ``pose``.

    Noise levels are standard deviations: corner positions and occupied points (m) and the
    map's dominant orientation ``theta`` (rad).
    """
    rng = rng or np.random.default_rng(0)
    graph = nx.Graph(
        theta=float(wrap(pose[2] % (np.pi / 2.0) + theta_noise * rng.standard_normal()))
    )
    if graph.graph["theta"] >= np.pi / 4:
        graph.graph["theta"] -= np.pi / 2
    samples = []
    node = 0
    chain_id = 0
    for vertices, is_room in world.outlines():
        kinds = [_corner_kind(vertices, i, is_room) for i in range(len(vertices))]
        for pts, real, closed in visible_chains(vertices, region):
            ids = []
            for p, is_real in zip(pts, real, strict=True):
                if is_real:
                    match = np.nonzero(np.all(np.isclose(vertices, p), axis=1))[0]
                    kind = kinds[int(match[0])]
                else:
                    kind = str(rng.choice(["convex", "concave"]))
                pos = apply(pose, p[None])[0] + corner_noise * rng.standard_normal(2)
                graph.add_node(
                    node, pos=(float(pos[0]), float(pos[1])), kind=kind, obstacle=chain_id
                )
                ids.append(node)
                node += 1
            pairs = list(zip(ids, ids[1:])) + ([(ids[-1], ids[0])] if closed else [])
            for u, v in pairs:
                pu, pv = np.array(graph.nodes[u]["pos"]), np.array(graph.nodes[v]["pos"])
                graph.add_edge(u, v, length=float(np.hypot(*(pv - pu))))
            seg = pts + ([pts[0]] if closed else [])
            for p, q in zip(seg, seg[1:]):
                k = max(int(np.ceil(np.hypot(*(q - p)) / (resolution / 3.0))), 1)
                t = np.linspace(0.0, 1.0, k + 1)[:, None]
                normal = np.array([q[1] - p[1], p[0] - q[0]]) / np.hypot(*(q - p))
                for side in (-1e-6, 1e-6):  # a wall on a cell border marks both cells
                    samples.append(p + t * (q - p) + side * normal)
            chain_id += 1
    res = resolution
    occ = np.zeros((0, 2))
    if samples:
        pts = apply(pose, np.vstack(samples))
        pts += point_noise * rng.standard_normal(pts.shape)
        occ = np.unique(np.floor(pts / res).astype(np.int64), axis=0)
    free = None
    if with_free:
        corners = apply(
            pose,
            np.array(
                [
                    [region[0], region[1]],
                    [region[2], region[1]],
                    [region[2], region[3]],
                    [region[0], region[3]],
                ]
            ),
        )
        lo = np.floor(corners.min(axis=0) / res).astype(int)
        hi = np.ceil(corners.max(axis=0) / res).astype(int)
        gx, gy = np.meshgrid(np.arange(lo[0], hi[0]), np.arange(lo[1], hi[1]))
        cells = np.column_stack([gx.ravel(), gy.ravel()])
        world_pts = apply(invert(pose), (cells + 0.5) * res)
        keep = (
            (world_pts[:, 0] >= region[0])
            & (world_pts[:, 0] <= region[2])
            & (world_pts[:, 1] >= region[1])
            & (world_pts[:, 1] <= region[3])
            & _inside_polygon(world_pts, world.room)
        )
        for x0, y0, x1, y1 in world.boxes:
            keep &= ~(
                (world_pts[:, 0] > x0)
                & (world_pts[:, 0] < x1)
                & (world_pts[:, 1] > y0)
                & (world_pts[:, 1] < y1)
            )
        cells = cells[keep]
        if len(occ):
            occ_set = {tuple(c) for c in occ}
            cells = np.array([c for c in map(tuple, cells) if c not in occ_set]).reshape(-1, 2)
        free = (cells + 0.5) * res
    return MergeInput(graph, (occ + 0.5) * res, free, res)


def true_transform(pose_a: Transform, pose_b: Transform) -> Transform:
    """The transform B -> A for maps made with world -> frame poses ``pose_a``, ``pose_b``."""
    return compose(pose_a, invert(pose_b))


def overlapping_regions(
    rng: np.random.Generator,
    bounds: tuple[float, float, float, float],
    size: tuple[float, float],
    overlap: float,
) -> tuple[tuple[float, float, float, float], tuple[float, float, float, float]]:
    """Two ``size`` rectangles inside ``bounds`` whose intersection is ``overlap`` of each."""
    w, h = size
    for _ in range(100):
        split = rng.uniform(0.0, 1.0)
        fx, fy = overlap**split, overlap ** (1.0 - split)  # fx * fy == overlap
        dx, dy = (1.0 - fx) * w, (1.0 - fy) * h
        if w + dx <= bounds[2] - bounds[0] and h + dy <= bounds[3] - bounds[1]:
            break
    else:
        raise ValueError(f"two {size} regions with overlap {overlap} do not fit in {bounds}")
    x0 = rng.uniform(bounds[0], bounds[2] - w - dx)
    y0 = rng.uniform(bounds[1], bounds[3] - h - dy)
    sx, sy = rng.choice([0, 1], size=2)
    a = (x0 + sx * dx, y0 + sy * dy, x0 + sx * dx + w, y0 + sy * dy + h)
    b = (x0 + (1 - sx) * dx, y0 + (1 - sy) * dy, x0 + (1 - sx) * dx + w, y0 + (1 - sy) * dy + h)
    return a, b


def random_pose(
    rng: np.random.Generator, shift: float = 10.0, right_angles: bool = False
) -> Transform:
    """A random world -> map transform: any rotation (or a right angle) and a shift (m)."""
    theta = rng.integers(4) * np.pi / 2.0 if right_angles else rng.uniform(-np.pi, np.pi)
    x, y = rng.uniform(-shift, shift, size=2)
    return (float(x), float(y), float(wrap(theta)))
