"""Env throughput: env steps/s and robot steps/s with random actions drawn in advance.

Compares N = 1, 2, 8 robots on `paper_two_robots` and on a 40 x 40 m world with ~400 wall
segments, with and without the metric mapper (the known-pose merged map, coverage and
explored area that every env step updates), and, if installed (`pip install vmas`), VMAS's
`navigation` scenario (2 agents, lidar) on the CPU with 1 and 64 batched envs. Prints the
ratios to the targets (>= 8,000 env steps/s for N = 2 without the mapper, the physics and
sensors alone; >= 6,000 with it) and to VMAS. "Without the mapper" is a measurement device only: the
benchmark replaces `env.mapper.update` by a stub returning zero gains.

The vector env section prints `cogmap_env.CogMapVectorEnv`'s env steps/s (worlds
x vector steps per second) for M = 1, 8, 64 worlds of N = 2 robots and M = 16 of N = 8, on
`paper_two_robots` and a generated rooms world, next to the single env measured in the same
run, with the targets (>= 20,000 env steps/s at N = 2, M = 64; >= 5,000 at N = 8, M = 16),
VMAS navigation at 64 envs when installed, and the memory per world (MiB, resident set
growth per world of an M = 64 env); `--big-m 1024` also builds and steps M = 1024 worlds.
`--vector-only` skips the single-env table above it. `--kernels` adds, for N = 2, M = 64
and N = 8, M = 16 on `paper_two_robots`, the CPU time per world-step (us) of each part of a
vector step (physics, odometry, sonar, mapper, the rest: actions, draws, infos, rewards,
observations), median and range over `--repeats` runs (a measurement device: it wraps the
vector env's kernels in timers).

Best of `--repeats` runs per configuration; pin to one core on a shared machine
(`taskset -c 1 python benchmarks/throughput.py`); `--cpu-time` times with process CPU time,
which is steadier than wall time when other jobs share the core.
Run: `python benchmarks/throughput.py [--steps 5000] [--repeats 3] [--cpu-time]
[--vector-only] [--kernels] [--big-m 1024]`.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

import cogmap_env
from cogmap_env import vector_env
from cogmap_env.worlds.world import World

#: Targets (env steps/s, N = 2, paper_two_robots): without and with the metric mapper.
TARGET_NO_MAPPER = 8000.0
TARGET_MAPPER = 6000.0
#: Vector env targets: env steps/s at N = 2, M = 64 and at N = 8, M = 16.
TARGET_VECTOR_2_64 = 20_000.0
TARGET_VECTOR_8_16 = 5_000.0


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


def vector_rate(
    world, n: int, m: int, steps: int, repeats: int = 3, clock=time.perf_counter
) -> float:
    """Best env steps/s (worlds x vector steps per second) of a vector env of m worlds."""
    env = cogmap_env.CogMapVectorEnv(num_envs=m, world=world, n_robots=n, max_cycles=10**7)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (steps, m, n, 2)).astype(np.float32)
    for a in actions[:5]:  # warm up (numba compile, caches)
        env.step(a)
    best = 0.0
    for _ in range(repeats):
        t0 = clock()
        for a in actions:
            env.step(a)
        best = max(best, m * steps / (clock() - t0))
    env.close()
    return best


#: The vector step's parts timed by `--kernels`: label, owner, attribute.
KERNELS = (
    ("physics", vector_env.CogMapVectorEnv, "_step_physics"),
    ("odometry", vector_env, "integrate_batch"),
    ("sonar", vector_env, "read_batch"),
    ("mapper", vector_env, "step_beams_batch"),
)


def vector_kernels(
    world, n: int, m: int, steps: int, repeats: int = 3, clock=time.process_time
) -> dict[str, list[float]]:
    """CPU time (us) per world-step of each of `KERNELS` and of the rest of the vector step,
    one value per repeat (the vector env's functions wrapped in timers meanwhile)."""
    spent: dict[str, float] = {}
    saved = [(owner, attr, getattr(owner, attr)) for _, owner, attr in KERNELS]

    def timed(label: str, f):
        def call(*args, **kwargs):
            t0 = clock()
            out = f(*args, **kwargs)
            spent[label] = spent.get(label, 0.0) + clock() - t0
            return out

        return call

    for (label, owner, attr), (_, _, f) in zip(KERNELS, saved, strict=True):
        setattr(owner, attr, timed(label, f))
    try:
        env = cogmap_env.CogMapVectorEnv(num_envs=m, world=world, n_robots=n, max_cycles=10**7)
        env.reset(seed=0)
        actions = np.random.default_rng(0).uniform(-1, 1, (steps, m, n, 2)).astype(np.float32)
        for a in actions[:5]:
            env.step(a)
        out: dict[str, list[float]] = {label: [] for label, _, _ in KERNELS} | {"rest": []}
        for _ in range(repeats):
            spent.clear()
            t0 = clock()
            for a in actions:
                env.step(a)
            total = clock() - t0
            for label, _, _ in KERNELS:
                out[label].append(spent[label] / (steps * m) * 1e6)
            out["rest"].append((total - sum(spent.values())) / (steps * m) * 1e6)
        env.close()
    finally:
        for owner, attr, f in saved:
            setattr(owner, attr, f)
    return out


def kernels_section(args: argparse.Namespace, clock) -> None:
    """The `--kernels` table (module docstring)."""
    print("\nvector step parts, CPU us per world-step (paper_two_robots): median [min-max]")
    for n, m in ((2, 64), (8, 16)):
        parts = vector_kernels("paper_two_robots", n, m, max(args.steps // m, 20),
                               args.repeats, time.process_time)  # fmt: skip
        cells = [f"{k} {np.median(v):.1f} [{min(v):.1f}-{max(v):.1f}]" for k, v in parts.items()]
        total = sum(np.median(v) for v in parts.values())
        print(f"N={n} M={m}: " + ", ".join(cells) + f"; sum of medians {total:.1f}")


def _rss_mib() -> float:
    """Resident set size of this process (MiB)."""
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def memory_per_world(world, n: int, m: int = 64) -> float:
    """MiB of resident memory per world of an m-world vector env (after 20 steps), measured
    in a fresh process: in this one, memory freed by the earlier runs would be reused."""
    import multiprocessing

    with multiprocessing.get_context("spawn").Pool(1) as pool:
        return pool.apply(_memory_per_world, (world, n, m))


def _memory_per_world(world, n: int, m: int) -> float:
    np.zeros(1)  # numpy and the env's kernels are loaded before the first reading
    cogmap_env.CogMapVectorEnv(num_envs=1, world=world, n_robots=n).reset(seed=0)
    before = _rss_mib()
    env = cogmap_env.CogMapVectorEnv(num_envs=m, world=world, n_robots=n, max_cycles=10**7)
    env.reset(seed=0)
    for _ in range(20):
        env.step(np.zeros((m, n, 2)))
    used = _rss_mib() - before
    env.close()
    return used / m


def vector_section(args: argparse.Namespace, clock) -> None:
    """The vector env's table (module docstring)."""
    rooms = cogmap_env.load_world("generated:rooms", seed=0)
    print("\nvector env: env steps/s = worlds x vector steps/s; single env in the same run")
    print(f"{'world':<18}{'N':>3}{'M':>6}{'vector/s':>11}{'single/s':>11}{'vector/single':>15}")
    rates = {}
    for name, world in (("paper_two_robots", "paper_two_robots"), ("generated:rooms", rooms)):
        for n, ms in ((2, (1, 8, 64)), (8, (16,))):
            single = env_rate(world, n, args.steps, True, args.repeats, clock)
            for m in ms:
                v = vector_rate(world, n, m, max(args.steps // m, 20), args.repeats, clock)
                rates[name, n, m] = v
                print(f"{name:<18}{n:>3}{m:>6}{v:>11,.0f}{single:>11,.0f}{v / single:>15.2f}")
    for name in ("paper_two_robots", "generated:rooms"):
        a, b = rates[name, 2, 64], rates[name, 8, 16]
        print(
            f"{name}: N=2 M=64 {a:,.0f} = {a / TARGET_VECTOR_2_64:.2f}x the "
            f"{TARGET_VECTOR_2_64:,.0f} target; N=8 M=16 {b:,.0f} = "
            f"{b / TARGET_VECTOR_8_16:.2f}x the {TARGET_VECTOR_8_16:,.0f} target"
        )
    v = vmas_rate(64, 100)
    if v is None:
        print("VMAS not installed (pip install vmas): peer comparison skipped")
    else:
        print(
            f"VMAS navigation, 2 agents, 64 envs: {v:,.0f} env steps/s; cogmap vector N=2 "
            f"M=64 / VMAS = {rates['paper_two_robots', 2, 64] / v:.2f}x (paper_two_robots), "
            f"{rates['generated:rooms', 2, 64] / v:.2f}x (rooms)"
        )
    for name, world in (("paper_two_robots", "paper_two_robots"), ("generated:rooms", rooms)):
        print(f"memory per world ({name}, N=2, M=64): {memory_per_world(world, 2):.2f} MiB")
    if args.big_m:
        t0 = time.perf_counter()
        before = _rss_mib()
        env = cogmap_env.CogMapVectorEnv(num_envs=args.big_m, n_robots=2, max_cycles=10**7)
        env.reset(seed=0)
        built = time.perf_counter() - t0
        draws = np.random.default_rng(0).uniform(-1, 1, (11, args.big_m, 2, 2))
        env.step(draws[0])
        t0 = clock()
        for a in draws[1:]:
            env.step(a)
        rate = 10 * args.big_m / (clock() - t0)
        print(
            f"M={args.big_m}, N=2 paper_two_robots: built and reset in {built:.1f} s, "
            f"{_rss_mib() - before:,.0f} MiB, {rate:,.0f} env steps/s"
        )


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
    parser.add_argument("--vector-only", action="store_true", help="the vector env table only")
    parser.add_argument("--big-m", type=int, default=0, help="also step this many worlds")
    parser.add_argument(
        "--kernels", action="store_true", help="CPU time of each part of a vector step"
    )
    args = parser.parse_args()
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    clock = time.process_time if args.cpu_time else time.perf_counter
    if args.vector_only:
        vector_section(args, clock)
        if args.kernels:
            kernels_section(args, clock)
        return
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
    vector_section(args, clock)
    if args.kernels:
        kernels_section(args, clock)


if __name__ == "__main__":
    main()
