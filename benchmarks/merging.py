"""Map-merging benchmark (printed, not asserted): accuracy, false merges, speed, vs a baseline.

    .venv/bin/python benchmarks/merging.py [--pairs 100] [--no-baseline]

1. ``--pairs`` generated pairs of partial 10 x 10 m maps of random 20 x 20 m box worlds, overlap
   uniform in 10-90 %, any rotation, noise (corners 3 cm, cells 1 cm, orientation 0.5 deg):
   share accepted, share of accepted merges off by > 20 cm or > 3 deg (errors at B's centroid;
   target 0), success by overlap bin; the same for brute-force correlation, raw and verified.
2. Time per merge of two maps of about 50 corners (target < 50 ms).
3. Time to merge 8 robots in a 40 x 40 m world (target < 1 s).
4. ``--real`` real env pairs (``--no-real`` skips): two robots' sonar grids after an episode
   (world, policy, odometry, sonar below; mostly the default Pioneer sonar), both the env's
   grids (plain cone model) and grids rebuilt from the same readings for merging
   (``robot_map_model.MergingConeModel``), merged with the grid thresholds; correct when within
   20 cm / 3 deg of the truth from the start poses; then every pair of maps of different worlds
   (must all be refused).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import cogmap_env
from cogmap_env.agents import make_policy
from cogmap_env.merging import merge, merge_all, true_relative_transform
from cogmap_env.merging.correlation_baseline import correlation_merge
from cogmap_env.merging.geometry import transform_error
from cogmap_env.merging.synthetic import (
    make_map,
    overlapping_regions,
    random_pose,
    random_world,
    true_transform,
)
from cogmap_env.merging.verification import verify
from cogmap_env.robot_map_model import mapper_robot_maps

NOISE = {"corner_noise": 0.03, "point_noise": 0.01, "theta_noise": np.deg2rad(0.5)}
BINS = [(0.1, 0.3), (0.3, 0.5), (0.5, 0.7), (0.7, 0.9)]
POLICIES, ODOMS = ("wall", "frontier", "random"), ("none", "pioneer")


def _wrong(err: tuple[float, float]) -> bool:
    return err[0] > 0.2 or err[1] > np.deg2rad(3.0)


def accuracy(n_pairs: int, baseline: bool, seed: int = 0) -> None:
    rng = np.random.default_rng(seed)
    rows = []
    for _ in range(n_pairs):
        world = random_world(rng)
        overlap = rng.uniform(0.1, 0.9)
        ra, rb = overlapping_regions(rng, world.bounds, (10.0, 10.0), overlap)
        pa, pb = random_pose(rng), random_pose(rng)
        a, b = make_map(world, ra, pa, rng, **NOISE), make_map(world, rb, pb, rng, **NOISE)
        truth, centre = true_transform(pa, pb), b.occupied.mean(axis=0)
        t0 = time.perf_counter()
        res = merge(a, b)
        ours_t = time.perf_counter() - t0
        ours_err = transform_error(res.transform, truth, centre) if res.transform else (1e9, 1e9)
        row = {"overlap": overlap, "acc": res.accepted, "wrong": _wrong(ours_err), "t": ours_t}
        if baseline:
            t0 = time.perf_counter()
            bt, _ = correlation_merge(a, b)
            row["base_t"] = time.perf_counter() - t0
            row["base_wrong"] = _wrong(transform_error(bt, truth, centre))
            row["base_acc"] = verify(a, b, bt).accepted
        rows.append(row)

    def share(xs) -> str:
        xs = list(xs)
        return f"{np.mean(xs):6.1%}" if xs else "   n/a"

    acc = [r for r in rows if r["acc"]]
    print(f"== {n_pairs} pairs, overlap 10-90 %, noise {NOISE}")
    print(
        f"ours     : accepted {share(r['acc'] for r in rows)}, "
        f"false merges (accepted, > 20 cm or > 3 deg) {sum(r['wrong'] for r in acc)} "
        f"= {share(r['wrong'] for r in acc)} of accepted; "
        f"median {1e3 * np.median([r['t'] for r in rows]):.0f} ms/pair"
    )
    if baseline:
        bacc = [r for r in rows if r["base_acc"]]
        print(
            f"baseline : correct {share(not r['base_wrong'] for r in rows)} raw; "
            f"with our verification accepted {share(r['base_acc'] for r in rows)}, "
            f"false merges {sum(r['base_wrong'] for r in bacc)}; "
            f"median {1e3 * np.median([r['base_t'] for r in rows]):.0f} ms/pair"
        )
    print("overlap bin | pairs | ours success | ours false | baseline correct (raw) | verified")
    for lo, hi in BINS:
        sel = [r for r in rows if lo <= r["overlap"] < hi]
        line = (
            f"{lo:.0%}-{hi:.0%}     | {len(sel):5d} | "
            f"{share(r['acc'] and not r['wrong'] for r in sel)}       | "
            f"{sum(r['acc'] and r['wrong'] for r in sel):10d} |"
        )
        if baseline:
            line += (
                f" {share(not r['base_wrong'] for r in sel)}                 | "
                f"{share(r['base_acc'] and not r['base_wrong'] for r in sel)}"
            )
        print(line)


def _best_time(fn, repeats: int = 5) -> tuple[float, float]:
    """Best wall and CPU time (s) over repeats."""
    wall, cpu = [], []
    for _ in range(repeats):
        w0, c0 = time.perf_counter(), time.process_time()
        fn()
        wall.append(time.perf_counter() - w0)
        cpu.append(time.process_time() - c0)
    return min(wall), min(cpu)


def speed_two_maps(seed: int = 1) -> None:
    rng = np.random.default_rng(seed)
    walls, cpus, corners = [], [], []
    for _ in range(10):
        world = random_world(rng, n_boxes=18)
        ra, rb = overlapping_regions(rng, world.bounds, (14.0, 14.0), rng.uniform(0.4, 0.8))
        a = make_map(world, ra, random_pose(rng), rng, **NOISE)
        b = make_map(world, rb, random_pose(rng), rng, **NOISE)
        corners += [a.corner_graph.number_of_nodes(), b.corner_graph.number_of_nodes()]
        w, c = _best_time(lambda a=a, b=b: merge(a, b))
        walls.append(w)
        cpus.append(c)
    print(
        f"== two maps of {np.mean(corners):.0f} corners on average (10 pairs, best of 5): "
        f"median {1e3 * np.median(walls):.1f} ms wall, {1e3 * np.median(cpus):.1f} ms CPU, "
        f"worst {1e3 * max(walls):.1f} ms wall (target < 50 ms)"
    )


def speed_eight_robots(seed: int = 2) -> None:
    rng = np.random.default_rng(seed)
    world = random_world(rng, size=(40.0, 40.0), n_boxes=70)
    regions = [(x, y, x + 14.0, y + 22.0) for x in (0.0, 9.0, 17.0, 26.0) for y in (0.0, 18.0)]
    poses = [random_pose(rng) for _ in regions]
    maps = [make_map(world, r, p, rng, **NOISE) for r, p in zip(regions, poses, strict=True)]
    holder = {}
    w, c = _best_time(lambda: holder.setdefault("r", merge_all(maps)), repeats=3)
    res = holder["r"]
    errors = [
        transform_error(t, true_transform(poses[res.reference], p), m.occupied.mean(axis=0))
        for t, p, m in zip(res.transforms, poses, maps, strict=True)
        if t is not None
    ]
    bad = sum(_wrong(e) for e in errors)
    print(
        f"== 8 robots, 40 x 40 m, {sum(m.corner_graph.number_of_nodes() for m in maps)} corners: "
        f"{w:.2f} s wall, {c:.2f} s CPU (target < 1 s); groups {res.groups}, "
        f"{len(errors)} robots in the reference frame, {bad} off by > 20 cm / 3 deg"
    )


#: (world, world_seed, policy, max_cycles, odometry, sonar) of the real-env pairs.
REAL_EPISODES = [
    ("paper_two_robots", None, "wall", 2000, "none", "ideal"),
    ("paper_two_robots", None, "frontier", 2000, "none", "ideal"),
    *[("paper_two_robots", None, p, 2000, o, "pioneer") for p in POLICIES for o in ODOMS],
    *[("generated:obstacles", s, "wall", 2000, o, "pioneer") for s in range(3) for o in ODOMS],
    *[("generated:obstacles", s, "frontier", 2000, "pioneer", "pioneer") for s in range(3)],
    ("generated:rooms", 1, "frontier", 3000, "none", "pioneer"),
]


def _episode_maps(world, world_seed, policy, cycles, odometry, sonar):
    """The env's robot grids and the grids rebuilt for merging (MergingConeModel)."""
    env = cogmap_env.parallel_env(
        world=world, max_cycles=cycles, odometry=odometry, sonar=sonar, world_seed=world_seed
    )
    team = make_policy(policy)
    obs, infos = env.reset(seed=0)
    team.reset(0)
    while env.agents:
        obs, _, _, _, infos = env.step(team.act(obs, infos))
    u = env.unwrapped
    grids = {"env": u.robot_maps(), "merging": mapper_robot_maps(u.mapper)}
    return grids, u.start_poses.copy(), u.mapper.coverage


def _verdict(res, maps, starts) -> tuple[str, str]:
    truth = true_relative_transform(starts[0], starts[1])
    centre = maps[1].occupied_points().mean(axis=0)
    err = transform_error(res.transform, truth, centre) if res.transform else None
    verdict = "refused" if not res.accepted else ("WRONG" if _wrong(err) else "correct")
    return verdict, f"{err[0]:.2f} m {np.rad2deg(err[1]):.1f} deg" if err else "-"


def real_pairs() -> None:
    print(
        "== real env pairs (2 robots, seed 0): env grids (plain cone model) | grids for merging"
        " (robot_map_model.MergingConeModel): verdict, error of the best at B's centroid, time"
    )
    episodes = []
    for spec in REAL_EPISODES:
        grids, starts, cov = _episode_maps(*spec)
        line, verdicts = "", {}
        for kind, maps in grids.items():
            t0 = time.perf_counter()
            res = merge(maps[0], maps[1])
            dt = time.perf_counter() - t0
            verdicts[kind], shown = _verdict(res, maps, starts)
            line += f" | {verdicts[kind]:<7} ({shown}, {dt:.2f} s)"
        print(
            f"  {spec[0]:<19} {spec[1] if spec[1] is not None else '-'} {spec[2]:<8} odom "
            f"{spec[4]:<7} sonar {spec[5]:<7} cov {cov:.2f}{line} {res.reason[:40]}"
        )
        episodes.append(((spec[0], spec[1]), spec[5], grids, verdicts, dt))
    for kind in ("env", "merging"):
        for sonar in ("pioneer", "ideal"):
            sel = [e for e in episodes if e[1] == sonar]
            print(
                f"  {kind:<7} grids, sonar {sonar:<7}: "
                f"{sum(e[3][kind] == 'correct' for e in sel)}/{len(sel)} correct, "
                f"{sum(e[3][kind] == 'WRONG' for e in sel)} wrong"
            )
        false, total, times = 0, 0, []
        for i, a in enumerate(episodes):
            for b in episodes[i + 1 :]:
                if a[0] != b[0]:
                    total += 1
                    t0 = time.perf_counter()
                    false += merge(a[2][kind][0], b[2][kind][1]).accepted
                    times.append(time.perf_counter() - t0)
        print(
            f"  {kind:<7} grids, different worlds: {false}/{total} pairs wrongly accepted, "
            f"median {np.median(times):.2f} s/merge"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pairs", type=int, default=100)
    parser.add_argument("--no-baseline", action="store_true")
    parser.add_argument("--no-real", action="store_true")
    args = parser.parse_args()
    accuracy(args.pairs, not args.no_baseline)
    speed_two_maps()
    speed_eight_robots()
    if not args.no_real:
        real_pairs()


if __name__ == "__main__":
    main()
