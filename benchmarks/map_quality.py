"""Map quality of the env's known-pose merged map: is the map the world?

For each sonar preset, policy and world (built-in worlds, `--world-seeds` generated worlds of
each family, the bundled real maps), one episode of `--steps` steps with 2 robots from the
world's fixed or sampled start poses; at its end, against the ground truth:

- obstacle-face recall: share of SOLID cells next to reachable free space that some robot's
  sonar had in line of sight (faces of seen free cells) with an occupied label within 1 cell;
- false-free share: SOLID cells labelled free / SOLID cells labelled at all (SOLID cells
  that also hold free space, `World.mixed_cells`, count only when labelled occupied);
- coverage (the env's headline metric), the raw share of reachable free cells labelled
  free (which a map cleared through walls inflates) and accuracy (labelled cells that match
  the truth; false occupied cells on open floor lower it);
- false-occupied share: floor cells labelled occupied more than a cell from any SOLID cell,
  over the floor cells labelled at all (`metric.scores.false_occupied_share`).

Targets (the map-quality issue): recall >= 0.8 and false-free <= 0.05 with "pioneer",
recall >= 0.95 and false-free <= 0.01 with "ideal"; "harsh" is reported.
Run: .venv/bin/python benchmarks/map_quality.py [--world-seeds 10] [--steps 3000] [--jobs 2]
"""

from __future__ import annotations

import argparse
import time
from concurrent.futures import ProcessPoolExecutor
from statistics import mean

import numpy as np

import cogmap_env
from cogmap_env.agents import make_policy, run_episode
from cogmap_env.metric import scores as metrics
from cogmap_env.metric.beam_model import BeamModel
from cogmap_env.sim.sonar import sonar_model
from cogmap_env.worlds.bundled import BUNDLED

TARGETS = {"pioneer": (0.8, 0.05), "ideal": (0.95, 0.01)}


def worlds(world_seeds: int, bundled: bool) -> list[tuple[str, int | None]]:
    """(world, world_seed) pairs: built-in, generated families, bundled maps."""
    out: list[tuple[str, int | None]] = [("paper_single", None), ("paper_two_robots", None)]
    for family in ("rooms", "obstacles", "maze"):
        out += [(f"generated:{family}", s) for s in range(world_seeds)]
    if bundled:
        out += [(name, None) for name in sorted(BUNDLED)]
    return out


def family_of(world: str) -> str:
    """The row group of a world: built-in, a generated family, or bundled."""
    if world.startswith("generated:"):
        return world.split(":")[1]
    return "builtin" if world.startswith("paper") else "bundled"


def episode(job: tuple[str, int | None, str, str, int, int, dict, str]) -> dict:
    """One episode's map-quality figures."""
    world, world_seed, sonar, policy, steps, seed, overrides, odometry = job
    model = BeamModel.for_sonar(sonar_model(sonar), **overrides) if overrides else None
    env = cogmap_env.parallel_env(
        world=world,
        world_seed=world_seed,
        n_robots=2,
        max_cycles=steps,
        sonar=sonar,
        random_starts=True,
        sensor_model=model,
        odometry=odometry,
    )
    t0 = time.perf_counter()
    result = run_episode(env, make_policy(policy), seed=seed)
    raw = env.unwrapped
    labels = raw.merged_map().labels()
    truth = raw.truth
    return {
        "world": world if world_seed is None else f"{world}#{world_seed}",
        "family": family_of(world),
        "sonar": sonar,
        "policy": policy,
        "recall": metrics.obstacle_recall(labels, truth, seen=raw.mapper.explored_bits),
        "false_free": metrics.false_free_share(labels, truth, raw.mapper.mixed),
        "coverage": float(result.metrics["coverage"]),
        "accuracy": float(result.metrics["accuracy"]),
        "false_occupied": metrics.false_occupied_share(labels, truth),
        "free_labelled": metrics.coverage(labels, truth),
        "seconds": time.perf_counter() - t0,
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--world-seeds", type=int, default=10, help="generated worlds per family")
    p.add_argument("--steps", type=int, default=3000)
    p.add_argument("--sonars", default="pioneer,ideal,harsh")
    p.add_argument("--policies", default="paper,random")
    p.add_argument("--no-bundled", action="store_true", help="skip the bundled real maps")
    p.add_argument("--jobs", type=int, default=1, help="worker processes")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--odometry", default="pioneer", help="odometry preset (none isolates the sonar)"
    )
    p.add_argument(
        "--model",
        action="append",
        default=[],
        metavar="FIELD=VALUE",
        help="a BeamModel override, e.g. --model confirmed=2.0 (repeatable)",
    )
    args = p.parse_args()
    overrides = {k: float(v) for k, v in (item.split("=", 1) for item in args.model)}
    jobs = [
        (w, s, sonar, policy, args.steps, args.seed, overrides, args.odometry)
        for sonar in args.sonars.split(",")
        for policy in args.policies.split(",")
        for w, s in worlds(args.world_seeds, not args.no_bundled)
    ]
    t0 = time.perf_counter()
    if args.jobs > 1:
        with ProcessPoolExecutor(args.jobs) as pool:
            rows = list(pool.map(episode, jobs))
    else:
        rows = [episode(j) for j in jobs]
    print(
        f"{len(rows)} episodes of {args.steps} steps, 2 robots, {time.perf_counter() - t0:.0f} s"
        + f", odometry {args.odometry}"
        + (f", BeamModel overrides {overrides}" if overrides else "")
    )
    print(
        "| sonar | policy | family | episodes | recall | false-free | coverage | free labels"
        " | accuracy | false occupied |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    keys = sorted({(r["sonar"], r["policy"]) for r in rows}, key=lambda k: jobs_order(k, jobs))
    for sonar, policy in keys:
        group = [r for r in rows if r["sonar"] == sonar and r["policy"] == policy]
        for fam in [*sorted({r["family"] for r in group}), "all"]:
            sel = group if fam == "all" else [r for r in group if r["family"] == fam]
            print(
                f"| {sonar} | {policy} | {fam} | {len(sel)} | {mean(r['recall'] for r in sel):.3f}"
                f" | {mean(r['false_free'] for r in sel):.3f}"
                f" | {mean(r['coverage'] for r in sel):.3f}"
                f" | {mean(r['free_labelled'] for r in sel):.3f}"
                f" | {mean(r['accuracy'] for r in sel):.3f}"
                f" | {mean(r['false_occupied'] for r in sel):.3f} |"
            )
    for sonar, (recall, false_free) in TARGETS.items():
        sel = [r for r in rows if r["sonar"] == sonar]
        if sel:
            rc = float(np.mean([r["recall"] for r in sel]))
            ff = float(np.mean([r["false_free"] for r in sel]))
            print(
                f"{sonar}: recall {rc:.3f} (target >= {recall}: {rc / recall:.2f}x), "
                f"false-free {ff:.3f} (target <= {false_free})"
            )


def jobs_order(key: tuple[str, str], jobs: list) -> int:
    """Position of a (sonar, policy) pair in the job list, for stable table order."""
    return next(i for i, j in enumerate(jobs) if (j[2], j[3]) == key)


if __name__ == "__main__":
    main()
