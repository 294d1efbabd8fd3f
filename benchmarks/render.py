"""Render speed: frames per second of `Renderer.frame` at 800 x 600 (rgb_array).

Run: .venv/bin/python benchmarks/render.py [--out frame.png]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from PIL import Image

from cogmap_env.metric.mapper import MetricMapper
from cogmap_env.rendering import Renderer
from cogmap_env.sim.sonar import SONAR_PRESETS, SonarRing
from cogmap_env.worlds.catalog import load_world


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--world", default="paper_two_robots")
    parser.add_argument("--frames", type=int, default=200)
    parser.add_argument("--out", default=None, help="save the last frame as PNG")
    args = parser.parse_args()
    world = load_world(args.world)
    rng = np.random.default_rng(0)
    poses = world.starts if len(world.starts) >= 2 else world.sample_poses(2, rng)
    poses = np.asarray(poses[:2], dtype=np.float64)
    ring = SonarRing(world.segments, SONAR_PRESETS["pioneer"])
    mapper = MetricMapper(len(poses), world.raster(0.1))
    mapper.reset(poses)
    ranges = ring.read(poses, rng)
    for _ in range(20):
        mapper.update(np.zeros_like(poses), ranges, poses)
    trails = [np.cumsum(rng.normal(0, 0.05, (300, 2)), 0) + p[:2] for p in poses]
    renderer = Renderer(world, size=(800, 600))
    frame = renderer.frame(poses, ranges, trails, mapper.merged_map(), poses)
    t0 = time.perf_counter()
    for _ in range(args.frames):
        frame = renderer.frame(poses, ranges, trails, mapper.merged_map(), poses)
    dt = (time.perf_counter() - t0) / args.frames
    print(
        f"render 800x600, {len(poses)} robots, world {world.name}: "
        f"{dt * 1e3:.2f} ms/frame = {1 / dt:.0f} fps"
    )
    if args.out:
        Image.fromarray(frame).save(args.out)


if __name__ == "__main__":
    main()
