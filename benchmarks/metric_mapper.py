"""Metric mapper cost per env step (all robots), and the cone update per robot.

Poses follow a kinematic random drive through free space; sonar readings are precomputed,
so only `MetricMapper.update` is timed (best of several repeats, one core).
Run: .venv/bin/python benchmarks/metric_mapper.py [--world NAME] [--steps 2000]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from cogmap_env.metric.mapper import MetricMapper
from cogmap_env.sim.sonar import SONAR_PRESETS, SonarRing
from cogmap_env.worlds.catalog import load_world


def drive(world, n: int, steps: int, rng: np.random.Generator) -> np.ndarray:
    """(steps, n, 3) poses: 5 cm steps, turning away when the next step leaves free space."""
    poses = world.sample_poses(n, rng, separation=0.8)
    out = np.empty((steps, n, 3))
    for t in range(steps):
        for i in range(n):
            x, y, th = poses[i]
            th += rng.normal(0, 0.1)
            nx, ny = x + 0.05 * np.cos(th), y + 0.05 * np.sin(th)
            if world.clearance(nx, ny) > 0.3:
                x, y = nx, ny
            else:
                th += np.pi / 2
            poses[i] = x, y, np.remainder(th + np.pi, 2 * np.pi) - np.pi
        out[t] = poses
    return out


def bench(world, n: int, steps: int, sonar: str, drift: bool) -> tuple[float, float, float]:
    rng = np.random.default_rng(0)
    true = drive(world, n, steps, rng)
    ring = SonarRing(world.segments, SONAR_PRESETS[sonar])
    ranges = np.stack([ring.read(p, rng) for p in true])
    starts = true[0]
    odom = np.empty_like(true)
    for i in range(n):  # exact odometry in each start frame, optionally with a heading bias
        c, s = np.cos(-starts[i, 2]), np.sin(-starts[i, 2])
        d = true[:, i, :2] - starts[i, :2]
        odom[:, i, 0] = c * d[:, 0] - s * d[:, 1]
        odom[:, i, 1] = s * d[:, 0] + c * d[:, 1]
        odom[:, i, 2] = true[:, i, 2] - starts[i, 2] + (0.01 if drift else 0.0)
    mapper = MetricMapper(n, world.raster(0.1))
    best = np.inf
    for _ in range(3):
        mapper.reset(starts)
        t0 = time.perf_counter()
        for t in range(steps):
            mapper.update(odom[t], ranges[t], true[t])
        best = min(best, (time.perf_counter() - t0) / steps)
    t0 = time.perf_counter()
    mapper.robot_maps()
    replay = time.perf_counter() - t0
    return best * 1e6, mapper.coverage, replay * 1e3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--world", default="paper_two_robots")
    parser.add_argument("--steps", type=int, default=2000)
    args = parser.parse_args()
    world = load_world(args.world)
    for sonar in ("ideal", "pioneer"):
        for n in (2, 8):
            for drift in (False, True):
                us, cov, replay = bench(world, n, args.steps, sonar, drift)
                odo = "drift" if drift else "exact"
                print(
                    f"{world.name} sonar={sonar:8s} N={n} odometry={odo:5s}"
                    f": update {us:7.1f} us/step ({us / n:5.1f} per robot), coverage {cov:.2f}, "
                    f"robot_maps() replay of {args.steps} steps {replay:6.1f} ms"
                )


if __name__ == "__main__":
    main()
