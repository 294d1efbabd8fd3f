"""Paper agent benchmark (printed, not asserted) against RandomWalk and WallFollower.

Per episode (same world, seed and start poses for every agent): coverage at the end
(info "coverage"), share of the world's obstacles the paper agent closed a loop around,
mean error (m) of the final maps' convex corners to the nearest true corner (robot frame
aligned with the true start pose), wall collisions (contacts begun), and the agent's own
compute per robot-step (ms; real time is 100 ms per step).

Run: .venv/bin/python benchmarks/paper_agent.py [--steps 3000] [--world-seeds 3]
"""

from __future__ import annotations

import argparse
import math

import numpy as np

import cogmap_env
from cogmap_env.agents import make_policy, run_episode
from cogmap_env.merging.geometry import apply


def _corner_error(env, policy) -> float:
    rects = env.world.rectangles
    if not len(rects) or not hasattr(policy, "maps"):
        return math.nan
    truth = np.array(
        [c for x0, y0, x1, y1 in rects for c in ((x0, y0), (x1, y0), (x1, y1), (x0, y1))]
    )
    errs = []
    for i, cmap in enumerate(policy.maps().values()):
        if not hasattr(cmap, "corner_map"):
            return math.nan
        pts = np.array([c.pos for c in cmap.corner_map().corners if c.kind == "convex"])
        if not len(pts):
            continue
        w = apply(env.start_poses[i], pts)
        d = np.hypot(w[:, None, 0] - truth[None, :, 0], w[:, None, 1] - truth[None, :, 1])
        errs.extend(d.min(axis=1).tolist())
    return float(np.median(errs)) if errs else math.nan


def _closed_share(env, policy) -> float:
    robots = getattr(policy, "_controllers", {})
    if not robots or not hasattr(next(iter(robots.values())), "loops"):
        return math.nan
    n = max(1, len(env.world.rectangles))
    loops = sum(sum(loop.around_obstacle for loop in r.loops) for r in robots.values())
    return min(1.0, loops / n)


def _mean(values: np.ndarray) -> float:
    """Mean of the finite values (nan when there are none)."""
    ok = np.isfinite(values)
    return float(values[ok].mean()) if ok.any() else math.nan


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--world-seeds", type=int, default=3, help="generated worlds per kind")
    ap.add_argument("--agents", default="paper,random,wall")
    args = ap.parse_args()
    cases = [("paper_single", None, 1), ("paper_two_robots", None, 2)]
    for kind in ("generated:obstacles", "generated:rooms"):
        for ws in range(args.world_seeds):
            for n in (1, 2):
                cases.append((kind, ws, n))
    head = f"{'world':<22}{'ws':>3}{'n':>2} {'agent':<7}{'cover':>6}{'closed':>7}"
    print(head + f"{'corner m':>9}{'wall':>5}{'dist m':>8}{'ms/rs':>7}")
    totals: dict[str, list] = {}
    for world, ws, n in cases:
        for name in args.agents.split(","):
            env = cogmap_env.parallel_env(
                world=world, world_seed=ws, n_robots=n, max_cycles=args.steps
            )
            policy = make_policy(name)
            r = run_episode(env, policy, seed=0)
            m = r.metrics
            ms = 1000.0 * r.agent_seconds / max(1, r.steps * n)
            row = (
                m["coverage"],
                _closed_share(env, policy),
                _corner_error(env, policy),
                m["wall_collisions"],
                m["distance"],
                ms,
            )
            totals.setdefault(name, []).append(row)
            print(
                f"{world:<22}{'' if ws is None else ws:>3}{n:>2} {name:<7}{row[0]:6.3f}"
                f"{row[1]:7.2f}{row[2]:9.3f}{row[3]:5d}{row[4]:8.1f}{row[5]:7.3f}",
                flush=True,
            )
    print("mean over episodes")
    for name, rows in totals.items():
        a = np.array(rows, dtype=float)
        print(
            f"  {name:<7} cover {_mean(a[:, 0]):.3f}  closed {_mean(a[:, 1]):.2f}  "
            f"corner {_mean(a[:, 2]):.3f} m  wall collisions {a[:, 3].sum():.0f} "
            f"(episodes with any: {(a[:, 3] > 0).sum()}/{len(a)})  "
            f"ms/robot-step {a[:, 5].mean():.3f}"
        )


if __name__ == "__main__":
    main()
