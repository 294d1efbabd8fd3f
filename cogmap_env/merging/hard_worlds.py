"""Worlds that make map merging hard: symmetric rooms and rooms sharing their outer walls.

A merge must refuse rather than guess where the world itself cannot tell two transforms
apart (a room with 2-fold or 4-fold rotational symmetry: the 180 / 90 deg twins explain the
maps equally well), and must never join maps of two different worlds that only share their
outer walls. These worlds are for tests and ``benchmarks/merging.py``; start poses are
sampled (``random_starts``).
"""

from __future__ import annotations

import networkx as nx
import numpy as np

from cogmap_env.merging.inputs import MergeInput
from cogmap_env.worlds.world import World


def _rotated(rect: tuple, centre: tuple[float, float], quarter_turns: int) -> list[float]:
    """``rect`` (x0, y0, x1, y1) turned by ``quarter_turns`` x 90 deg about ``centre``."""
    cx, cy = centre
    pts = np.array([[rect[0], rect[1]], [rect[2], rect[3]]]) - (cx, cy)
    for _ in range(quarter_turns % 4):
        pts = np.column_stack([-pts[:, 1], pts[:, 0]])
    pts += (cx, cy)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    return [float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])]


def symmetric_room(fold: int = 2, seed: int = 0) -> World:
    """A room whose obstacles repeat under a rotation by 360 / ``fold`` deg (fold 2 or 4).

    fold 2: 12 x 8 m, three boxes and their 180 deg images; fold 4: 10 x 10 m, two boxes and
    their 90, 180 and 270 deg images. ``seed`` jitters the boxes (same symmetry).
    """
    if fold not in (2, 4):
        raise ValueError(f"fold must be 2 or 4, got {fold}")
    rng = np.random.default_rng(seed)
    w, h = (12.0, 8.0) if fold == 2 else (10.0, 10.0)
    centre = (w / 2, h / 2)
    base = (
        [(1.8, 1.2, 3.2, 2.2), (4.0, 4.8, 5.0, 6.3), (9.3, 3.4, 10.1, 4.4)]
        if fold == 2
        else [(1.5, 1.5, 3.0, 2.5), (3.8, 0.0, 4.2, 1.6)]
    )
    rects = []
    for r in base:
        dx, dy = np.round(rng.uniform(-0.4, 0.4, 2), 1)
        r = (r[0] + dx, r[1] + dy if r[1] > 0 else 0.0, r[2] + dx, r[3] + dy)
        for k in range(0, 4, 4 // fold):
            rects.append(_rotated(r, centre, k))
    return World.from_dict(
        {"name": f"symmetric{fold}:{seed}", "bounds": [0.0, 0.0, w, h], "rectangles": rects}
    )


#: Interiors of the 12 x 8 m rooms that share their outer walls (``same_outer_walls``).
_INTERIORS = [
    [(2.0, 2.0, 3.5, 3.0), (5.5, 3.0, 6.5, 5.0), (8.5, 5.0, 10.0, 6.0)],
    [(2.5, 5.0, 4.0, 6.5), (8.0, 1.5, 9.5, 2.5), (6.0, 0.0, 6.2, 1.8)],
    [(1.5, 3.5, 2.5, 4.5), (4.5, 1.0, 7.5, 2.0), (9.0, 4.0, 10.5, 7.0)],
    [(3.0, 3.0, 4.0, 5.0), (7.0, 5.5, 9.0, 6.5), (10.0, 1.0, 12.0, 1.3)],
]


def same_outer_walls(variant: int = 0) -> World:
    """One of four 12 x 8 m rooms with identical outer walls and different boxes inside.

    Variant 0 holds boxes of ``paper_two_robots`` that repeat under a half turn (that room
    without its partition wall): 2-fold symmetric too."""
    rects = [list(r) for r in _INTERIORS[variant % len(_INTERIORS)]]
    return World.from_dict(
        {"name": f"outer12x8:{variant}", "bounds": [0.0, 0.0, 12.0, 8.0], "rectangles": rects}
    )


def random_interior(seed: int, n_boxes: int = 3) -> World:
    """A 12 x 8 m room with the outer walls of :func:`same_outer_walls` and ``n_boxes``
    random boxes (0.4-1.6 m sides, at least 1 m from each other and 0.8 m from the walls, so
    that the robots can pass): more worlds that share their outer walls, for calibration."""
    rng = np.random.default_rng(seed)
    rects: list[list[float]] = []
    while len(rects) < n_boxes:
        w, h = rng.uniform(0.4, 1.6, 2)
        x, y = rng.uniform(0.8, 12.0 - 0.8 - w), rng.uniform(0.8, 8.0 - 0.8 - h)
        r = [round(float(x), 1), round(float(y), 1), round(float(x + w), 1), round(float(y + h), 1)]
        if all(r[0] > q[2] + 1.0 or q[0] > r[2] + 1.0 or r[1] > q[3] + 1.0 or q[1] > r[3] + 1.0
               for q in rects):  # fmt: skip
            rects.append(r)
    return World.from_dict(
        {"name": f"outer12x8:random{seed}", "bounds": [0.0, 0.0, 12.0, 8.0], "rectangles": rects}
    )


def truth_map(
    world: World,
    region: tuple[float, float, float, float],
    pose: tuple[float, float, float] = (0.0, 0.0, 0.0),
    resolution: float = 0.1,
) -> MergeInput:
    """A perfect map of ``world`` inside ``region`` (x0, y0, x1, y1), in the frame of a robot
    that started at world ``pose``: wall cells (solid cells next to free ones) as occupied,
    free cells as free, no corners (the merge searches the images), the walls' dominant
    orientation as the graph's ``theta``."""
    from scipy.ndimage import binary_dilation

    from cogmap_env.merging.geometry import apply, dominant_orientation, invert
    from cogmap_env.worlds.world import SOLID

    truth = world.raster(resolution)
    solid = np.pad(truth.labels == SOLID, 1, constant_values=True)  # the enclosing walls
    wall = solid & binary_dilation(~solid, np.ones((3, 3), bool))
    iy, ix = np.indices(solid.shape)
    cx = truth.origin[0] + (ix - 0.5) * resolution
    cy = truth.origin[1] + (iy - 0.5) * resolution
    x0, y0, x1, y1 = region
    pad = resolution
    inside = (cx >= x0 - pad) & (cx < x1 + pad) & (cy >= y0 - pad) & (cy < y1 + pad)
    to_robot = invert(tuple(float(v) for v in pose))

    def pts(mask: np.ndarray) -> np.ndarray:
        return apply(to_robot, np.column_stack([cx[mask & inside], cy[mask & inside]]))

    occupied = pts(wall)
    theta = dominant_orientation(occupied)
    graph = nx.Graph() if theta is None else nx.Graph(theta=theta)
    return MergeInput(graph, occupied, pts(~solid), resolution)
