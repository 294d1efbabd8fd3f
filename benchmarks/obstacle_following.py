"""The paper agent's core manoeuvre, isolated: approach a lone box, follow it, close the loop.

Five 8 x 8 m rooms, each with one box (0.6-2 m sides) and a start 1.2 m from the west wall
facing it at 0 to 29 deg, 4 seeds each, one robot, at most 1,500 steps. Per episode: whether
a loop around the box closed, the steps it took, the median distance (m) of the robot's
centre from the box while it followed it (the set-point is 0.55 m from the centreline to the
wall), the mean error (m) of the loop's corners to the box's true corners (robot frame
aligned with the true start pose) and wall collisions (contacts begun).

Run: .venv/bin/python benchmarks/obstacle_following.py [--seeds 4] [--workers 2]
"""

from __future__ import annotations

import argparse
import math
from multiprocessing import Pool

import numpy as np

import cogmap_env
from cogmap_env.agents.paper import PaperAgent
from cogmap_env.merging.geometry import apply
from cogmap_env.worlds.world import World

#: (x0, y0, width, height, start heading rad) of each room's box.
BOXES = [
    (3.5, 3.5, 1.5, 1.0, 0.0),
    (3.0, 3.0, 2.0, 1.5, 0.3),
    (3.5, 3.0, 1.0, 2.0, -0.2),
    (3.2, 3.6, 1.2, 1.2, 0.1),
    (3.0, 2.5, 2.5, 0.6, 0.5),
]
MAX_STEPS = 1500


def _box_distance(p: np.ndarray, box: tuple[float, float, float, float]) -> np.ndarray:
    x0, y0, x1, y1 = box
    dx = np.maximum(np.maximum(x0 - p[:, 0], p[:, 0] - x1), 0.0)
    dy = np.maximum(np.maximum(y0 - p[:, 1], p[:, 1] - y1), 0.0)
    return np.hypot(dx, dy)


def episode(args: tuple[int, int]) -> tuple[bool, int, float, float, int]:
    """(closed, steps, follow distance m, corner error m, collisions) of one episode."""
    k, seed = args
    bx, by, sx, sy, heading = BOXES[k]
    box = (bx, by, bx + sx, by + sy)
    start = [1.2, by + sy / 2 + 0.2, heading]
    world = World.from_dict({"bounds": [0, 0, 8, 8], "rectangles": [list(box)], "starts": [start]})
    env = cogmap_env.parallel_env(world=world, n_robots=1, max_cycles=MAX_STEPS)
    agent = PaperAgent()
    obs, infos = env.reset(seed=seed)
    agent.reset(seed)
    steps, following = 0, []
    while env.agents:
        obs, _, _, _, infos = env.step(agent.act(obs, infos))
        robot = agent._controllers["robot_0"]
        steps += 1
        if robot.loops and robot.loops[-1].around_obstacle:
            break
        following = following + [env.robot_poses()[0][:2]] if robot.state == "follow" else []
    closed = bool(robot.loops and robot.loops[-1].around_obstacle)
    dist = err = math.nan
    if closed:
        dist = float(np.median(_box_distance(np.array(following), box))) if following else dist
        corners = robot.loops[-1].corners
        if corners is not None and len(corners):
            w = apply(env.start_poses[0], corners)
            x0, y0, x1, y1 = box
            truth = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])
            err = float(np.hypot(*(w[:, None] - truth[None]).transpose(2, 0, 1)).min(axis=1).mean())
    return closed, steps, dist, err, int(env.physics.wall_collisions[0])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seeds", type=int, default=4)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    cases = [(k, s) for k in range(len(BOXES)) for s in range(args.seeds)]
    with Pool(args.workers) as pool:
        rows = pool.map(episode, cases)
    print(f"{'box':>3}{'seed':>5}{'closed':>7}{'steps':>6}{'dist m':>8}{'corner m':>9}{'wall':>5}")
    for (k, s), (ok, steps, dist, err, coll) in zip(cases, rows):
        print(f"{k:>3}{s:>5}{ok!s:>7}{steps:>6}{dist:8.2f}{err:9.3f}{coll:>5}")
    a = np.array([r[:4] for r in rows], dtype=float)
    ok = a[:, 0] > 0
    print(
        f"closed {ok.mean():.2f} of {len(rows)} within {MAX_STEPS} steps; steps to close "
        f"{a[ok, 1].mean():.0f}; follow distance {np.nanmedian(a[:, 2]):.2f} m; corner error "
        f"{np.nanmean(a[:, 3]):.3f} m; wall collisions {sum(r[4] for r in rows)}"
    )


if __name__ == "__main__":
    main()
