"""World benchmarks (printed, not asserted): bundled-map load times, sizes, env steps/s;
with ``--resets N``, only what a reset that draws a new generated world costs, per family.

Run: .venv/bin/python benchmarks/worlds.py [--steps N] [--resets N]
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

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


def _cpu_ms(fn: Callable[[int], object], n: int) -> float:
    """Mean process CPU time (ms) of ``fn(i)`` for i < n (CPU time: the machine is shared)."""
    c0 = time.process_time()
    for i in range(n):
        fn(i)
    return 1000 * (time.process_time() - c0) / n


def reset_costs(n: int) -> None:
    """CPU ms per new world of each generated family (seeds 1000..1000+n, none cached): its
    layout, the World (starts found), the env's parts built on it (physics, sonar grid with
    the wall segments, rasters and mixed cells, mapper without them) and a whole `CogMapEnv`
    reset with ``resample_world`` (2 robots, random starts: the training recipe's reset)."""
    from cogmap_env.worlds import layouts

    print(
        f"{'family':<10} {'layout':>7} {'World':>7} {'physics':>8} {'sonar':>6} "
        f"{'rasters':>8} {'mapper':>7} {'env reset':>10}  (CPU ms per new world, {n} seeds)"
    )
    widths = (7, 7, 8, 6, 8, 7, 10)
    for family in layouts.FAMILIES:
        costs = _family_costs(family, n)
        print(f"{family:<10} " + " ".join(f"{c:>{k}.1f}" for c, k in zip(costs, widths)))


def _family_costs(family: str, n: int) -> list[float]:
    """`reset_costs`' figures (CPU ms) of one family."""
    from cogmap_env.env import MAP_RESOLUTION, CogMapEnv
    from cogmap_env.metric.mapper import MetricMapper
    from cogmap_env.sim.physics import Physics
    from cogmap_env.sim.sonar import SonarRing
    from cogmap_env.worlds import layouts
    from cogmap_env.worlds import world as world_module

    env = CogMapEnv(world=f"generated:{family}", n_robots=2, resample_world=True)
    env.reset(seed=0)  # imports and kernels warm
    make = layouts.FAMILIES[family]

    def fresh(i: int) -> world_module.World:
        world_module._generated.cache_clear()
        return world_module.World.generate(family, 1000 + i)

    worlds = [fresh(i) for i in range(n)]

    def rasters(i: int) -> None:
        w = worlds[i].with_starts(worlds[i].starts)  # no rasters cached yet
        w.raster(MAP_RESOLUTION)
        w.mixed_cells(MAP_RESOLUTION)

    def mapper(i: int) -> None:
        w = worlds[i]
        MetricMapper(2, w.raster(MAP_RESOLUTION), sonar=env.sonar_model, mixed=w.mixed_cells())

    timed_rasters = _cpu_ms(rasters, n)
    for w in worlds:  # the mapper's timing without them
        w.raster(MAP_RESOLUTION)
        w.mixed_cells(MAP_RESOLUTION)

    costs = [
        _cpu_ms(lambda i: make(1000 + i), n),
        _cpu_ms(fresh, n),
        _cpu_ms(lambda i: Physics(worlds[i], 2, env.substeps), n),
        _cpu_ms(lambda i: SonarRing(worlds[i].segments, env.sonar_model), n),
        timed_rasters,
        _cpu_ms(mapper, n),
        _cpu_ms(lambda i: env.reset(seed=1000 + i), n),
    ]
    env.close()
    return costs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--steps", type=int, default=500)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument(
        "--resets", type=int, default=0, help="only time N new worlds' resets per family"
    )
    args = parser.parse_args()
    if args.resets:
        reset_costs(args.resets)
        return
    load_times()
    env_speed(args.steps, args.repeats)


if __name__ == "__main__":
    main()
