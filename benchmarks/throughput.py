"""Env throughput: env steps/s and robot steps/s with random actions drawn in advance.

Compares N = 1, 2, 8 robots on `paper_two_robots` and on a 40 x 40 m world with ~400 wall
segments, with and without the metric mapper (the known-pose merged map, coverage and
explored area that every env step updates), and, if installed (`pip install vmas`), VMAS's
`navigation` scenario (2 agents, lidar) on the CPU with 1 and 64 batched envs. Prints the
ratios to the targets (>= 8,000 env steps/s for N = 2 without the mapper, the physics and
sensors alone; >= 6,000 with it) and to VMAS. "Without the mapper" is a measurement device only: the
benchmark replaces `env.mapper.update` by a stub returning zero gains.

Best of `--repeats` runs per configuration; pin to one core on a shared machine
(`taskset -c 1 python benchmarks/throughput.py`); `--cpu-time` times with process CPU time,
which is steadier than wall time when other jobs share the core.
Run: `python benchmarks/throughput.py [--steps 5000] [--repeats 3] [--cpu-time]`.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

import cogmap_env
from cogmap_env.worlds.world import World

#: Targets (env steps/s, N = 2, paper_two_robots): without and with the metric mapper.
TARGET_NO_MAPPER = 8000.0
TARGET_MAPPER = 6000.0


def big_world(seed: int = 0) -> World:
    """A 40 x 40 m arena with 99 boxes: 400 wall segments."""
    rng = np.random.default_rng(seed)
    rects = []
    while len(rects) < 99:
        x, y = rng.uniform(2, 37, 2)
        w, h = rng.uniform(0.3, 1.5, 2)
        r = [x, y, x + w, y + h]
        if all(
            r[0] > q[2] + 1 or r[2] < q[0] - 1 or r[1] > q[3] + 1 or r[3] < q[1] - 1 for q in rects
        ):
            rects.append(r)
    starts = [[1.0 + 1.0 * i, 1.0, 0.0] for i in range(8)]
    return World.from_dict(
        {"name": "big40", "bounds": [0, 0, 40, 40], "rectangles": rects, "starts": starts}
    )


def env_rate(
    world, n: int, steps: int, mapper: bool = True, repeats: int = 3, clock=time.perf_counter
) -> float:
    """Best env steps/s over `repeats` runs of `steps` pre-drawn random actions."""
    env = cogmap_env.parallel_env(world=world, n_robots=n, max_cycles=10**7)
    env.reset(seed=0)
    if not mapper:
        zero_gains = np.zeros(n)
        env.mapper.update = lambda *args: zero_gains
    rng = np.random.default_rng(0)
    draws = rng.uniform(-1, 1, (steps, n, 2)).astype(np.float32)
    actions = [{f"robot_{j}": draws[k, j] for j in range(n)} for k in range(steps)]
    for k in range(50):  # warm up (numba compile, caches)
        env.step(actions[k])
    best = 0.0
    for _ in range(repeats):
        t0 = clock()
        for a in actions:
            env.step(a)
        best = max(best, steps / (clock() - t0))
    return best


def vmas_rate(num_envs: int, steps: int) -> float | None:
    try:
        import torch
        import vmas
    except ImportError:
        return None
    torch.set_num_threads(1)
    env = vmas.make_env("navigation", num_envs=num_envs, device="cpu", n_agents=2, seed=0)
    env.reset()
    acts = [[env.get_random_action(a) for a in env.agents] for _ in range(20)]
    for k in range(10):
        env.step(acts[k % 20])
    t0 = time.perf_counter()
    for k in range(steps):
        env.step(acts[k % 20])
    return steps * num_envs / (time.perf_counter() - t0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--steps", type=int, default=5000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--cpu-time", action="store_true", help="time with process CPU time")
    args = parser.parse_args()
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    clock = time.process_time if args.cpu_time else time.perf_counter
    big = big_world()
    print(f"big world: {big.size[0]:.0f} x {big.size[1]:.0f} m, {len(big.segments)} segments")
    print(
        f"{'world':<18}{'N':>3}{'env steps/s':>14}{'robot steps/s':>15}{'us/step':>10}"
        f"{'no mapper/s':>13}{'us/step':>10}"
    )
    rates = {}
    for name, world in (("paper_two_robots", "paper_two_robots"), ("big40 (400 segs)", big)):
        for n in (1, 2, 8):
            r = env_rate(world, n, args.steps, True, args.repeats, clock)
            q = env_rate(world, n, args.steps, False, args.repeats, clock)
            rates[name, n], rates[name, n, "bare"] = r, q
            print(
                f"{name:<18}{n:>3}{r:>14,.0f}{r * n:>15,.0f}{1e6 / r:>10.1f}"
                f"{q:>13,.0f}{1e6 / q:>10.1f}"
            )
    base, bare = rates["paper_two_robots", 2], rates["paper_two_robots", 2, "bare"]
    print(
        f"\nN=2 without mapper: {bare:,.0f} env steps/s = {bare / TARGET_NO_MAPPER:.2f}x "
        f"the {TARGET_NO_MAPPER:,.0f} target (physics and sensors)"
    )
    print(
        f"N=2 with mapper:    {base:,.0f} env steps/s = {base / TARGET_MAPPER:.2f}x "
        f"the {TARGET_MAPPER:,.0f} target (with the metric pipeline)"
    )
    print(f"mapper cost (N=2): {1e6 / base - 1e6 / bare:.1f} us/step")
    print(f"wall-count ratio (big40 / paper, N=2): {rates['big40 (400 segs)', 2] / base:.2f}")
    print(
        f"N scaling (robot steps/s N=8 / N=1): "
        f"{rates['paper_two_robots', 8] * 8 / rates['paper_two_robots', 1]:.2f}"
    )
    for num_envs in (1, 64):
        v = vmas_rate(num_envs, 300 if num_envs == 1 else 100)
        if v is None:
            print("VMAS not installed (pip install vmas): peer comparison skipped")
            break
        print(
            f"VMAS navigation, 2 agents, {num_envs:>2} env(s): {v:,.0f} env steps/s; "
            f"cogmap N=2 / VMAS = {base / v:.2f}x (with mapper), {bare / v:.2f}x (without)"
        )


if __name__ == "__main__":
    main()
