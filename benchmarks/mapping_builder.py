"""Cost of one CognitiveMap.update per robot step, and partitions vs a fixed grid.

A robot drives 1.5 loops 0.6 m around a 2 x 2 m box inside a 6 x 6 m room with ideal sonar
(ray-box casting here, in the benchmark: the map sees only ranges and odometry). Prints the
average update cost (ms) including the periodic line/corner/partition rebuilds, and the
partition count and bytes against a fixed 0.1 m grid of the same area, both for the map
the robot built and for the room partitioned with its known boxes.

    .venv/bin/python benchmarks/mapping_builder.py
"""

from __future__ import annotations

import time

import numpy as np

from cogmap_env.mapping import CognitiveMap
from cogmap_env.mapping.partitions import Partitions
from cogmap_env.robot import SONAR_CONE, SONAR_MAX_RANGE, SONAR_MIN_RANGE, SONAR_POSES

ROOM = (0.0, 0.0, 6.0, 6.0)
BOXES = np.array(
    [[-0.2, -0.2, 6.2, 0.0], [-0.2, 6.0, 6.2, 6.2], [-0.2, 0.0, 0.0, 6.0], [6.0, 0.0, 6.2, 6.0],
     [1.5, 1.5, 3.5, 3.5], [4.5, 4.2, 5.3, 5.0]]
)  # fmt: skip
#: Bytes per partition: four float64 corners and a kind byte.
PARTITION_BYTES = 4 * 8 + 1


def sonar(pose: np.ndarray, rays: int = 5) -> np.ndarray:
    """Ideal readings (16,) at world ``pose``: nearest echo over each cone."""
    x, y, th = pose
    c, s = np.cos(th), np.sin(th)
    sx, sy, sh = SONAR_POSES.T
    o = np.repeat(np.column_stack([x + c * sx - s * sy, y + s * sx + c * sy]), rays, axis=0)
    ang = ((th + sh)[:, None] + np.linspace(-SONAR_CONE / 2, SONAR_CONE / 2, rays)).ravel()
    d = np.column_stack([np.cos(ang), np.sin(ang)])
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = np.nan_to_num((BOXES[None, :, :2] - o[:, None]) / d[:, None], nan=-np.inf)
        t2 = np.nan_to_num((BOXES[None, :, 2:] - o[:, None]) / d[:, None], nan=np.inf)
    tmin, tmax = np.minimum(t1, t2).max(axis=2), np.maximum(t1, t2).min(axis=2)
    r = np.where(tmax >= np.maximum(tmin, 0), np.maximum(tmin, 0), np.inf).min(axis=1)
    return np.clip(r.reshape(16, rays).min(axis=1), SONAR_MIN_RANGE, SONAR_MAX_RANGE)


def trajectory(clear: float = 0.6, laps: float = 1.5) -> np.ndarray:
    """World poses of 0.05 m steps around box 4, turning 10 deg per step at its corners."""
    x0, y0, x1, y1 = BOXES[4]
    pts = np.array([[x0 - clear, y0 - clear], [x1 + clear, y0 - clear],
                    [x1 + clear, y1 + clear], [x0 - clear, y1 + clear]])  # fmt: skip
    poses, th, i = [], 0.0, 0
    n_total = int(laps * 4 * (x1 - x0 + 2 * clear) / 0.05)
    while len(poses) < n_total:
        a, b = pts[i % 4], pts[(i + 1) % 4]
        target = np.arctan2(*(b - a)[::-1])
        while abs(np.angle(np.exp(1j * (target - th)))) > 1e-9:
            th += np.clip(np.angle(np.exp(1j * (target - th))), -np.deg2rad(10), np.deg2rad(10))
            poses.append((*a, th))
        n = int(round(np.linalg.norm(b - a) / 0.05))
        poses.extend((*(a + (b - a) * k / n), th) for k in range(1, n + 1))
        i += 1
    return np.array(poses[:n_total])


def main() -> None:
    poses = trajectory()
    scans = np.array([sonar(p) for p in poses])
    c, s = np.cos(poses[0, 2]), np.sin(poses[0, 2])
    d = poses[:, :2] - poses[0, :2]
    odom = np.column_stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1], poses[:, 2]])
    warm = CognitiveMap()
    for r, o in zip(scans[:60], odom[:60]):  # compile the kernels
        warm.update(r, o)
    wall, cpu = np.inf, np.inf
    for _ in range(5):
        cmap = CognitiveMap()
        t, tc = time.perf_counter(), time.process_time()
        for r, o in zip(scans, odom):
            cmap.update(r, o)
        wall = min(wall, (time.perf_counter() - t) / len(odom))
        cpu = min(cpu, (time.process_time() - tc) / len(odom))
    print(
        f"CognitiveMap.update: {wall * 1e3:.3f} ms wall, {cpu * 1e3:.3f} ms CPU per robot step "
        f"(best of 5, {len(odom)} steps, rebuild every {cmap.fit_every} steps included)"
    )
    g = cmap.corner_graph()
    print(f"corners found: {g.number_of_nodes()} ({sorted(k for _, k in g.nodes(data='kind'))})")

    def report(name: str, parts: Partitions) -> None:
        x0, y0, x1, y1 = parts.bounds
        cells = int(round((x1 - x0) / 0.1)) * int(round((y1 - y0) / 0.1))
        n = len(parts.parts)
        print(
            f"{name}: {n} partitions, {n * PARTITION_BYTES} B vs 0.1 m grid of the same area "
            f"({(x1 - x0):.1f} x {(y1 - y0):.1f} m): {cells} cells, {cells} B (uint8), "
            f"{4 * cells} B (float32 log-odds)"
        )

    report("built map", cmap.partitions)
    known = Partitions(ROOM)
    for b in BOXES[4:]:
        known.add_obstacle(tuple(b))
    report("known room", known)


if __name__ == "__main__":
    main()
