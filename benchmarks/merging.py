"""Map-merging benchmark (printed, not asserted): accuracy, false merges, speed, vs a baseline.

    .venv/bin/python benchmarks/merging.py [--pairs 100] [--no-baseline] [--no-real]
        [--cross-pairs 200] [--cache DIR] [--grids] [--beam-grids] [--calibration]

1. ``--pairs`` generated pairs of partial 10 x 10 m maps of random 20 x 20 m box worlds, overlap
   uniform in 10-90 %, any rotation, noise (corners 3 cm, cells 1 cm, orientation 0.5 deg):
   share accepted, share of accepted merges off by > 20 cm or > 3 deg (errors at B's centroid;
   target 0), success by overlap bin; the same for brute-force correlation, raw and verified.
2. Time per merge of two maps of about 50 corners (target < 50 ms).
3. Time to merge 8 robots in a 40 x 40 m world (target < 1 s).
4. Env episodes (``--no-real`` skips; run once and cached in ``--cache``, see
   benchmarks/merging_episodes.py): the paper agent's cognitive maps of 2-3 robots with random
   starts in built-in, generated (rooms, obstacles, maze), bundled and hard worlds (2-fold and
   4-fold symmetric rooms, rooms sharing their outer walls), every robot pair at half and full
   episode length: right (within 0.5 m and 5 deg of the maps' true relative placement), WRONG,
   refused (and why), per family; ``--cross-pairs`` pairs of maps of different worlds (must all
   be refused); time per merge (CPU: the machine is shared). ``--grids`` does the same for the
   env's grids rebuilt for merging (``robot_map_model.MergingConeModel``), ``--beam-grids``
   for the metric mapper's own per-robot grids (``MetricMapper.robot_maps()``, BeamModel;
   episodes cached before they were recorded have none). ``--calibration``: the same over the
   episodes the thresholds were calibrated on (``merging_episodes.calibration_specs``: other
   seeds and worlds; give them their own ``--cache``).
5. The 8 robots' cognitive maps of one env episode through ``merge_all`` (target < 1 s).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from cogmap_env.merging import merge, merge_all, true_relative_transform
from cogmap_env.merging.correlation_baseline import correlation_merge
from cogmap_env.merging.geometry import transform_error
from cogmap_env.merging.inputs import grid_input_from_points
from cogmap_env.merging.synthetic import (
    make_map,
    overlapping_regions,
    random_pose,
    random_world,
    true_transform,
)
from cogmap_env.merging.verification import VerifyOptions, trail_clash, verify

sys.path.insert(0, str(Path(__file__).resolve().parent))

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


def _family(world: str) -> str:
    if world.startswith(("hard:", "generated:")):
        return ":".join(world.split(":")[:2])
    return world


def _symmetric(world: str) -> bool:
    """Worlds whose layout (nearly) repeats under a rotation: their twins are expected."""
    near = ("paper_two_robots", "ros_turtlebot3_world", "hard:outer:0")  # outer:0: 2-fold
    return world.startswith("hard:sym") or world in near


def _kin(world_a: str, world_b: str) -> bool:
    """Different worlds of one family: the same outer walls (hard:outer, generated worlds of
    one generator) or the same symmetry (hard:sym2, hard:sym4)."""
    return world_a.split(":")[:2] == world_b.split(":")[:2] and world_a != world_b


def _merge_timed(a, b):
    w0, c0 = time.perf_counter(), time.process_time()
    res = merge(a, b)
    return res, time.perf_counter() - w0, time.process_time() - c0


def episode_pairs(
    cache, cross_pairs: int, kinds: tuple[str, ...], calibration: bool = False
) -> None:
    """Pairs of maps of env episodes (benchmarks/merging_episodes.py): same-world pairs judged
    against the maps' true placement, and cross-world pairs (must all be refused)."""
    import merging_episodes as me

    cache.mkdir(parents=True, exist_ok=True)
    specs = me.calibration_specs() if calibration else me.episode_specs()
    paths = sorted(me.run_episode(spec, cache) for spec in specs)
    eps = [x for p in paths for x in me.load_episode(p)]
    eps = [e for e in eps if len(e["cmaps"]) <= 3]
    walls, placed = {}, {}
    for k, e in enumerate(eps):
        key = tuple(e["spec"])
        if key not in walls:
            walls[key] = me.wall_points(e["world"], e["spec"][1])
        placed[k] = {
            "cognitive": [
                me.map_in_world(m.occupied, e["starts"][i], walls[key])
                for i, m in enumerate(e["cmaps"])
            ],
            "grid": [
                me.map_in_world(g[0], e["starts"][i], walls[key]) for i, g in enumerate(e["grids"])
            ],
            "beam": [
                me.map_in_world(g[0], e["starts"][i], walls[key])
                for i, g in enumerate(e.get("beam_grids", []))
            ],
        }
    n_eps = len({tuple(e["spec"]) for e in eps})
    print(
        f"== env episodes: {n_eps} (paper agent, 2-3 robots, random starts), maps at half and "
        "full length; right = within 0.5 m and 5 deg of the maps' true relative placement "
        "(each map's start pose refined by ICP on the true walls: its frame sits a few degrees "
        "off the start pose), also judged against the start poses"
    )
    last = [
        k
        for k, e in enumerate(eps)
        if e["step"] == max(x["step"] for x in eps if x["spec"] == e["spec"])
    ]
    rng = np.random.default_rng(0)
    for e in eps:  # generated worlds differ by their seed; the others by name
        e["world"] = (
            f"{e['world']}:{e['spec'][1]}" if e["world"].startswith("generated") else e["world"]
        )
    cross = [(a, b) for a in last for b in last if a < b and eps[a]["world"] != eps[b]["world"]]
    # every pair of worlds of one family (same outer walls, same symmetry, same generator),
    # then random pairs of other worlds
    kin = [c for c in cross if _kin(eps[c[0]]["world"], eps[c[1]]["world"])]
    rest = [c for c in cross if c not in kin]
    more = max(0, cross_pairs - len(kin))
    cross = kin + [rest[i] for i in rng.choice(len(rest), min(more, len(rest)), replace=False)]
    for kind in kinds:
        inputs = {}

        def get(k: int, i: int, kind=kind, inputs=inputs):
            if (k, i) not in inputs:
                e = eps[k]
                if kind == "cognitive":
                    inputs[(k, i)] = e["cmaps"][i]
                else:
                    grids = e["grids"] if kind == "grid" else e["beam_grids"]
                    inputs[(k, i)] = grid_input_from_points(*grids[i])
            return inputs[(k, i)]

        if kind == "beam" and not all(e.get("beam_grids") for e in eps):
            print("  (no BeamModel grids in this cache: rerun merging_episodes.py)")
            continue
        rows, times, truth_trail = [], [], []
        for k, e in enumerate(eps):
            n = len(e["cmaps"])
            for i in range(n):
                for j in range(i + 1, n):
                    a, b = get(k, i), get(k, j)
                    pk = placed[k][kind]
                    truth = true_relative_transform(np.array(pk[i]), np.array(pk[j]))
                    start = true_relative_transform(e["starts"][i], e["starts"][j])
                    ov = verify(a, b, truth, VerifyOptions(min_overlap_cells=0)).overlap
                    if ov >= 0.3:
                        truth_trail.append(trail_clash(a, b, truth))
                    res, wall, cpu = _merge_timed(a, b)
                    times.append((wall, cpu))
                    centre = b.occupied.mean(axis=0)
                    err = transform_error(res.transform, truth, centre) if res.transform else None
                    err_s = transform_error(res.transform, start, centre) if res.transform else None
                    ok = err is not None and err[0] <= 0.5 and err[1] <= np.deg2rad(5.0)
                    ok_s = err_s is not None and err_s[0] <= 0.5 and err_s[1] <= np.deg2rad(5.0)
                    rows.append((e["world"], ov, res.accepted, ok, ok_s, res.reason))
        acc = [r for r in rows if r[2]]
        ov30 = [r for r in rows if r[1] >= 0.3]
        ov30_ns = [r for r in ov30 if not _symmetric(r[0])]
        ambiguous = sum(r[5].startswith("ambiguous") for r in rows)
        found = sum(r[3] and not r[2] for r in rows)
        label = {
            "cognitive": "cognitive maps (paper agent)",
            "grid": "env grids (MergingConeModel)",
            "beam": "metric mapper grids (BeamModel)",
        }[kind]
        print(
            f"  {label}: {len(rows)} pairs: {sum(r[3] for r in acc)} right, "
            f"{sum(not r[3] for r in acc)} WRONG, {len(rows) - len(acc)} refused ({ambiguous} as "
            f"ambiguous, {found} whose best transform was right); accepted wrong by the start "
            f"poses: {sum(not r[4] for r in acc)}"
        )
        share = np.mean([r[2] and r[3] for r in ov30]) if ov30 else 0.0
        share_ns = np.mean([r[2] and r[3] for r in ov30_ns]) if ov30_ns else 0.0
        print(
            f"    overlap >= 30 %: {len(ov30)} pairs, "
            f"{sum(r[2] and r[3] for r in ov30)} merged right ({share:.0%}); without the "
            f"(near-)symmetric worlds: {sum(r[2] and r[3] for r in ov30_ns)} of {len(ov30_ns)} "
            f"({share_ns:.0%})"
        )
        if kind == "cognitive" and truth_trail:
            print(
                "    walls on the other robot's path (within 0.15 m) at the true placement, "
                f"pairs overlapping >= 30 %: median {np.median(truth_trail):.0f}, 90th "
                f"percentile {np.percentile(truth_trail, 90):.0f}, most {max(truth_trail)}"
            )
        fams = sorted({_family(r[0]) for r in rows})
        print(f"    {'family':<22} pairs  ov>=30%  merged right  wrong  ambiguous")
        for f in fams:
            sel = [r for r in rows if _family(r[0]) == f]
            o = [r for r in sel if r[1] >= 0.3]
            print(
                f"    {f:<22} {len(sel):5d} {len(o):8d} {sum(r[2] and r[3] for r in o):13d} "
                f"{sum(r[2] and not r[3] for r in sel):6d} "
                f"{sum(r[5].startswith('ambiguous') for r in sel):10d}"
            )
        false = 0
        for a, b in cross:
            res, wall, cpu = _merge_timed(get(a, 0), get(b, 1 % len(eps[b]["cmaps"])))
            times.append((wall, cpu))
            false += res.accepted
        n_outer = sum(_kin(eps[a]["world"], eps[b]["world"]) for a, b in cross)
        n_sym = sum(_symmetric(eps[a]["world"]) or _symmetric(eps[b]["world"]) for a, b in cross)
        print(
            f"    different worlds: {false} of {len(cross)} pairs accepted ({n_outer} pairs of "
            f"one family: same outer walls, symmetry or generator; {n_sym} with a symmetric "
            "world)"
        )
        wall_t, cpu_t = np.array(times).T
        med_cpu, med_wall = 1e3 * np.median(cpu_t), 1e3 * np.median(wall_t)
        print(
            f"    one merge: median {med_cpu:.0f} ms CPU ({med_wall:.0f} ms wall, shared "
            f"machine), 90th percentile {1e3 * np.percentile(cpu_t, 90):.0f} ms CPU "
            "(target <= 50 ms)"
        )


def eight_robot_episode(cache) -> None:
    """merge_all of the 8 robots' cognitive maps of one env episode (target < 1 s)."""
    import merging_episodes as me

    spec = me.EIGHT_ROBOTS
    path = me.run_episode(spec, cache)
    e = me.load_episode(path)[-1]
    holder = {}
    w, c = _best_time(lambda: holder.setdefault("r", merge_all(e["cmaps"])), repeats=3)
    res = holder["r"]
    walls = me.wall_points(e["world"], e["spec"][1])
    placed = [me.map_in_world(m.occupied, e["starts"][i], walls) for i, m in enumerate(e["cmaps"])]
    bad = 0
    for i, t in enumerate(res.transforms):
        if t is None or i == res.reference:
            continue
        truth = true_relative_transform(np.array(placed[res.reference]), np.array(placed[i]))
        d, a = transform_error(t, truth, e["cmaps"][i].occupied.mean(axis=0))
        bad += d > 0.5 or a > np.deg2rad(5.0)
    print(
        f"== 8 robots' cognitive maps ({spec[0]}:{spec[1]}, {spec[3]} steps): merge_all "
        f"{c:.2f} s CPU, {w:.2f} s wall (target <= 1 s); groups {res.groups}, "
        f"{bad} robots placed wrongly"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pairs", type=int, default=100)
    parser.add_argument("--no-baseline", action="store_true")
    parser.add_argument("--no-real", action="store_true", help="skip the env episodes")
    parser.add_argument("--cross-pairs", type=int, default=200)
    parser.add_argument("--cache", type=Path, default=Path("/tmp/cogmap_merging_cache"))
    parser.add_argument("--grids", action="store_true", help="also the env grids")
    parser.add_argument("--beam-grids", action="store_true", help="also the mapper's grids")
    parser.add_argument(
        "--calibration",
        action="store_true",
        help="the episodes of the worlds the thresholds were calibrated on instead (cached "
        "apart: give them their own --cache)",
    )
    parser.add_argument(
        "--policy",
        default="paper",
        help="the mapping team, e.g. paper?sensor_model=network (give it its own --cache)",
    )
    args = parser.parse_args()
    import merging_episodes as me

    me.set_policy(args.policy)
    if args.pairs:
        accuracy(args.pairs, not args.no_baseline)
    speed_two_maps()
    speed_eight_robots()
    if not args.no_real:
        kinds = ("cognitive",) + ("grid",) * args.grids + ("beam",) * args.beam_grids
        episode_pairs(args.cache, args.cross_pairs, kinds, args.calibration)
        if not args.calibration:
            eight_robot_episode(args.cache)


if __name__ == "__main__":
    main()
