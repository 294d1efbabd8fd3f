"""Partitions that hold the obstacles (printed, not asserted): paper agent, default sensors.

Per robot of each episode (built-in worlds, generated obstacles / rooms worlds): the world
obstacles whose loop the robot closed (their centre inside a closed obstacle loop's boundary,
placed in the world by the robot's true start pose), the share of each one's area that lies in
the map's obstacle partitions (target >= 80 %; the map placed in the world by its start pose
refined by ICP of its edge points on the true walls), whether a robot that closed a loop ends with a
single partition (target: none), and the partitions' storage against a 0.1 m grid of the
same area (4 float64 + a kind byte per partition, 1 byte per grid cell).

    .venv/bin/python benchmarks/partitions.py [--steps 3000] [--world-seeds 3] [--workers 1]
"""

from __future__ import annotations

import argparse
import multiprocessing

import numpy as np

import cogmap_env
from cogmap_env.agents import make_policy
from cogmap_env.mapping.corners import points_in_polygon
from cogmap_env.mapping.partitions import OBSTACLE
from cogmap_env.merging.geometry import apply, invert
from cogmap_env.merging.icp import IcpTarget, icp

PARTITION_BYTES = 4 * 8 + 1


def _obstacles(world) -> list[np.ndarray]:
    """World obstacles as polygons (rectangles as four corners)."""
    out = [
        np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]]) for x0, y0, x1, y1 in world.rectangles
    ]
    return out + [np.asarray(p, dtype=float) for p in world.polygons]


def wall_points(world, step: float = 0.05) -> np.ndarray:
    """Points every ``step`` m along the world's solid boundaries."""
    out = []
    for x0, y0, x1, y1 in world.segments:
        t = np.linspace(0.0, 1.0, max(2, int(np.ceil(np.hypot(x1 - x0, y1 - y0) / step)) + 1))
        out.append(np.column_stack([x0 + t * (x1 - x0), y0 + t * (y1 - y0)]))
    return np.vstack(out)


def map_in_world(occupied: np.ndarray, start_pose, walls: np.ndarray):
    """The map's placement in the world: the start pose refined by ICP of its edge points on
    the true walls (odometry drift turns a map's frame a few degrees off its start pose)."""
    start = tuple(float(v) for v in start_pose)
    if len(occupied) < 10:
        return start
    pts = occupied[:: max(1, len(occupied) // 1500)]
    return icp(IcpTarget(walls), pts, start, 0.8, 0.15).transform


def _samples(poly: np.ndarray, step: float = 0.05) -> np.ndarray:
    lo, hi = poly.min(axis=0), poly.max(axis=0)
    gx, gy = np.meshgrid(
        np.arange(lo[0] + step / 2, hi[0], step), np.arange(lo[1] + step / 2, hi[1], step)
    )
    pts = np.column_stack([gx.ravel(), gy.ravel()])
    return pts[points_in_polygon(poly, pts)] if len(pts) else pts


def episode(spec: tuple) -> list[dict]:
    world, seed, n, steps = spec
    env = cogmap_env.parallel_env(world=world, world_seed=seed, n_robots=n, max_cycles=steps)
    team = make_policy("paper")
    obs, infos = env.reset(seed=0)
    team.reset(0)
    while env.agents:
        obs, _, _, _, infos = env.step(team.act(obs, infos))
    u = env.unwrapped
    obstacles = _obstacles(u.world)
    walls = wall_points(u.world)
    rows = []
    for i, (agent, robot) in enumerate(team._controllers.items()):
        cmap = robot.cmap
        cmap.corner_map()
        place = map_in_world(cmap.edges.points(cmap.min_hits)[0], u.start_poses[i], walls)
        ids, rects, kinds = cmap.partitions.rects()
        occ = rects[[k == OBSTACLE for k in kinds]]
        to_odom = invert(place)
        c, s = np.cos(cmap.theta), np.sin(cmap.theta)
        shares, loops = [], [lp for lp in robot.loops if lp.around_obstacle]
        for poly in obstacles:
            centre = poly.mean(axis=0)[None]
            if not any(points_in_polygon(apply(place, lp.boundary), centre)[0] for lp in loops):
                continue
            pts = apply(to_odom, _samples(poly))
            q = np.column_stack([c * pts[:, 0] + s * pts[:, 1], -s * pts[:, 0] + c * pts[:, 1]])
            inside = np.zeros(len(q), bool)
            for x0, y0, x1, y1 in occ:
                inside |= (q[:, 0] >= x0) & (q[:, 0] < x1) & (q[:, 1] >= y0) & (q[:, 1] < y1)
            shares.append(float(inside.mean()) if len(q) else 1.0)
        x0, y0, x1, y1 = cmap.partitions.bounds
        rows.append({
            "world": f"{world}:{seed}", "robot": agent, "loops": len(loops), "shares": shares,
            "parts": len(ids), "single": len(ids) == 1,
            "bytes": len(ids) * PARTITION_BYTES,
            "grid_bytes": int(round((x1 - x0) * (y1 - y0) / 0.01)),
            "coverage": float(u.mapper.coverage),
        })  # fmt: skip
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--world-seeds", type=int, default=3)
    ap.add_argument("--workers", type=int, default=1)
    args = ap.parse_args()
    specs = [("paper_single", None, 1, args.steps), ("paper_two_robots", None, 2, args.steps),
             ("ros_turtlebot3_world", None, 2, args.steps)]  # fmt: skip
    for fam in ("obstacles", "rooms"):
        specs += [(f"generated:{fam}", s, 2 + s % 2, args.steps) for s in range(args.world_seeds)]
    if args.workers > 1:
        with multiprocessing.Pool(args.workers) as pool:
            results = pool.map(episode, specs)
    else:
        results = [episode(s) for s in specs]
    head = f"{'world':<24}{'robot':<9}{'loops':>6}{'held':>6}{'min share':>10}"
    print(head + f"{'parts':>6}{'bytes':>7}{'grid':>8}")
    rows = [r for rs in results for r in rs]
    for r in rows:
        held = sum(x >= 0.8 for x in r["shares"])
        low = f"{min(r['shares']):.2f}" if r["shares"] else "-"
        print(f"{r['world']:<24}{r['robot']:<9}{r['loops']:>6}{held:>3}/{len(r['shares']):<2}{low:>10}"
              f"{r['parts']:>6}{r['bytes']:>7}{r['grid_bytes']:>8}")  # fmt: skip
    shares = [x for r in rows for x in r["shares"]]
    followed = [r for r in rows if r["loops"]]
    median = np.median(shares) if shares else 0.0
    print(
        f"obstacles whose loop was closed: {len(shares)}, held (>= 80 % of their area in "
        f"obstacle partitions): {sum(x >= 0.8 for x in shares)}, median share {median:.2f}; "
        f"robots that closed a loop ending with one partition: "
        f"{sum(r['single'] for r in followed)} of {len(followed)}; "
        f"all robots with one partition: {sum(r['single'] for r in rows)} of {len(rows)}"
    )
    b, g = sum(r["bytes"] for r in rows), sum(r["grid_bytes"] for r in rows)
    print(f"storage: partitions {b} bytes vs 0.1 m grids {g} bytes ({b / g:.1%}); "
          f"median {int(np.median([r['parts'] for r in rows]))} partitions per map")  # fmt: skip


if __name__ == "__main__":
    main()
