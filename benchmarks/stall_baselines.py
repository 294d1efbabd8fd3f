"""Do the baselines stall? Coverage, collisions, distance and the longest stall per episode.

Worlds: the issue-17 worlds (`worlds/stall_worlds.py`: open hall, pillar hall, two rooms, ring
corridor, cluttered room), generated worlds of each family and, with ``--bundled``, the
bundled maps. Per policy and world family: mean net coverage at the end, wall collisions,
distance (m), the env's ``stalled`` (the longest stretch of steps without a new coverage
maximum), the share of episodes with a stall over 1,000 steps and of those that end below
0.9 of the best coverage any listed policy reached on that world and seed (``unfin``: an
unfinished stall; the others stall at what the map of that world gives), ``map_coverage`` (the
free-labelled share, nothing subtracted); for the paper agent the worst heading error of any
robot's estimate after step 500 (deg).

Run: .venv/bin/python benchmarks/stall_baselines.py [--steps 3000] [--seeds 0 1]
     [--policies paper,frontier,wall,random] [--world-seeds 2] [--bundled] [--workers 1]
     [--sonar pioneer]
"""

from __future__ import annotations

import argparse
import math
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import cogmap_env
from cogmap_env.agents import make_policy, needs_start_poses, obs_mode_of
from cogmap_env.worlds.stall_worlds import WORLDS

FAMILIES = ("rooms", "obstacles", "maze")


def episode(job: tuple) -> dict:
    policy_name, world, family, seed, steps, robots, sonar = job
    if world in WORLDS:
        spec, ws = WORLDS[world](), None
    elif world.startswith("generated:"):
        spec, ws = world.split("#")[0], int(world.split("#")[1])
    else:
        spec, ws = world, None
    policy = make_policy(policy_name)
    env = cogmap_env.parallel_env(
        world=spec,
        world_seed=ws,
        n_robots=robots,
        max_cycles=steps,
        obs_mode=obs_mode_of(policy),
        share_start_poses=needs_start_poses(policy),
        sonar=sonar,
    )
    obs, infos = env.reset(seed=seed)
    policy.reset(seed)
    head_err, info = 0.0, {}
    starts = np.array(env.unwrapped.start_poses)
    t = 0
    while env.agents:
        actions = policy.act(obs, infos)
        obs, _, _, _, infos = env.step(actions)
        t += 1
        info = next(iter(infos.values()))
        if policy_name == "paper" and t > 500 and t % 10 == 0:
            truth = env.unwrapped.robot_poses()
            for i, a in enumerate(env.unwrapped.possible_agents):
                est = policy._controllers[a].pose[2]
                true = truth[i][2] - starts[i][2]
                head_err = max(head_err, abs(math.degrees(math.remainder(est - true, math.tau))))
    ep = info.get("cogmap_episode", info)
    return {
        "policy": policy_name,
        "world": world,
        "family": family,
        "seed": seed,
        "coverage": float(ep["coverage"]),
        "map_coverage": float(ep["map_coverage"]),
        "collisions": float(ep.get("wall_collisions", ep["collisions"])),
        "distance": float(ep["distance"]),
        "stall": int(ep["stalled"]),
        "heading": head_err,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    ap.add_argument("--policies", default="paper,frontier,wall,random")
    ap.add_argument("--world-seeds", type=int, default=2, help="generated worlds per family")
    ap.add_argument("--worlds", default=",".join(WORLDS), help="issue-17 worlds ('' for none)")
    ap.add_argument("--bundled", action="store_true", help="add the six bundled maps")
    ap.add_argument("--robots", type=int, default=2)
    ap.add_argument("--sonar", default="pioneer", help='sonar preset ("ideal": no map ceiling)')
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--verbose", action="store_true", help="one line per episode")
    args = ap.parse_args()
    worlds = [(w, w) for w in args.worlds.split(",") if w]
    worlds += [(f"generated:{f}#{s}", f) for f in FAMILIES for s in range(args.world_seeds)]
    if args.bundled:
        from cogmap_env.worlds.bundled import BUNDLED

        worlds += [(name, "bundled") for name in sorted(BUNDLED)]
    jobs = [
        (p, w, fam, seed, args.steps, args.robots, args.sonar)
        for p in args.policies.split(",")
        for w, fam in worlds
        for seed in args.seeds
    ]
    if args.workers > 1:
        with ProcessPoolExecutor(args.workers) as pool:
            rows = list(pool.map(episode, jobs))
    else:
        rows = [episode(j) for j in jobs]
    best: dict[tuple[str, int], float] = {}
    for r in rows:
        key = (r["world"], r["seed"])
        best[key] = max(best.get(key, 0.0), r["coverage"])
    for r in rows:  # a stall that ends short of what another agent mapped there
        r["unfinished"] = r["stall"] > 1000 and r["coverage"] < 0.9 * best[(r["world"], r["seed"])]
    if args.verbose:
        for r in rows:
            print(
                f"{r['policy']:<9}{r['world']:<24}{r['seed']:>3}{r['coverage']:>7.3f}"
                f"{r['map_coverage']:>7.3f}"
                f"{r['collisions']:>5.0f}{r['distance']:>7.1f}{r['stall']:>6}{r['heading']:>6.1f}"
            )
    print(
        f"{'policy':<9}{'family':<16}{'n':>3}{'cov':>7}{'mapcov':>7}{'coll':>6}{'dist':>7}"
        f"{'stall':>7}"
        f"{'>1000':>7}{'unfin':>7}{'head':>6}"
    )
    families = list(dict.fromkeys(f for _, f in worlds))
    for p in args.policies.split(","):
        for fam in [*families, "all"]:
            sel = [r for r in rows if r["policy"] == p and fam in (r["family"], "all")]
            if not sel:
                continue
            print(
                f"{p:<9}{fam:<16}{len(sel):>3}"
                f"{np.mean([r['coverage'] for r in sel]):>7.3f}"
                f"{np.mean([r['map_coverage'] for r in sel]):>7.3f}"
                f"{np.mean([r['collisions'] for r in sel]):>6.2f}"
                f"{np.mean([r['distance'] for r in sel]):>7.1f}"
                f"{np.mean([r['stall'] for r in sel]):>7.0f}"
                f"{np.mean([r['stall'] > 1000 for r in sel]):>7.2f}"
                f"{np.mean([r['unfinished'] for r in sel]):>7.2f}"
                f"{max(r['heading'] for r in sel):>6.1f}"
            )


if __name__ == "__main__":
    main()
