"""World benchmarks (printed, not asserted): bundled-map load times, sizes, env steps/s.

Run: .venv/bin/python benchmarks/worlds.py [--steps N]
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def load_times() -> None:
    """Cold (parse) and cached load time, rectangles and segments of every bundled map."""
    from cogmap_env.worlds.bundled import BUNDLED, MAPS_DIR
    from cogmap_env.worlds.catalog import load_world
    from cogmap_env.worlds.map_server import read_map_server

    read_map_server(MAPS_DIR / BUNDLED["aws_small_house"][0])  # JIT and imports warm
    print(f"{'map':<22} {'cold s':>7} {'cached s':>9} {'raster s':>9} {'rects':>6} {'segments':>8}")
    for name, (path, _) in BUNDLED.items():
        t0 = time.perf_counter()
        world = read_map_server(MAPS_DIR / path, name=name)
        t1 = time.perf_counter()
        world.raster(0.1)
        t2 = time.perf_counter()
        load_world(name)
        t3 = time.perf_counter()
        load_world(name)
        t4 = time.perf_counter()
        print(
            f"{name:<22} {t1 - t0:>7.3f} {t4 - t3:>9.6f} {t2 - t1:>9.3f} "
            f"{len(world.rectangles):>6} {len(world.segments):>8}"
        )


def env_speed(steps: int, repeats: int = 3) -> None:
    """Env steps/s (2 robots, random full-speed actions drawn in advance, best of `repeats`)
    on each bundled map and the baseline, and the ratio to the baseline (paper_two_robots)."""
    import cogmap_env
    from cogmap_env.worlds.bundled import BUNDLED

    print(
        f"\n{'world':<22} {'build s':>8} {'steps/s':>8} {'vs paper':>8}  (2 robots, {steps} steps)"
    )
    rng = np.random.default_rng(0)
    draws = rng.choice([-1.0, 1.0], size=(steps, 2, 2)).astype(np.float32)
    actions = [{f"robot_{j}": draws[k, j] for j in range(2)} for k in range(steps)]
    base = None
    for name in ["paper_two_robots", "generated:rooms", *BUNDLED]:
        t0 = time.perf_counter()
        env = cogmap_env.parallel_env(world=name, n_robots=2, max_cycles=10**7)
        env.reset(seed=0)
        t1 = time.perf_counter()
        best = 0.0
        for _ in range(repeats):
            t2 = time.perf_counter()
            for a in actions:
                env.step(a)
            best = max(best, steps / (time.perf_counter() - t2))
        env.close()
        base = base or best
        print(f"{name:<22} {t1 - t0:>8.3f} {best:>8.0f} {base / best:>7.2f}x")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--steps", type=int, default=500)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    load_times()
    env_speed(args.steps, args.repeats)


if __name__ == "__main__":
    main()
