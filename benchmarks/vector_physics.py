"""Pymunk layouts for the vector env (issue 20): M spaces stepped in one loop vs one space
holding the M worlds 100 m apart.

Times the Chipmunk part of a vector step (drive commands and 4 substeps) for M copies of
`paper_two_robots` with N = 2 robots, process CPU time, best of `--repeats`. The vector env
uses M spaces: one shared space is a little faster to step, but offsetting a world by
100 k m changes the rounding of every coordinate, so its episodes would no longer be the
single env's bit for bit (issue 20, item 3).
Run: `python benchmarks/vector_physics.py [--worlds 64] [--steps 200] [--repeats 3]`.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np
import pymunk
from pymunk._chipmunk_cffi import lib as _cp

import cogmap_env
from cogmap_env import robot
from cogmap_env.sim.physics import DRIVE_FORCE, DRIVE_TORQUE, ROBOT_TYPE, WALL_TYPE


def add_world(space: pymunk.Space, world, n: int, dx: float) -> list[tuple]:
    """Add the world's walls and n robots at its starts, shifted by dx (m), as `Physics`."""
    static = space.static_body
    for x0, y0, x1, y1 in np.vstack([world.wall_rectangles, world.rectangles]):
        box = [(x0 + dx, y0), (x1 + dx, y0), (x1 + dx, y1), (x0 + dx, y1)]
        shape = pymunk.Poly(static, box)
        shape.collision_type = WALL_TYPE
        space.add(shape)
    moment = pymunk.moment_for_poly(robot.MASS, robot.FOOTPRINT.tolist())
    out = []
    for x, y, theta in world.starts[:n]:
        body = pymunk.Body(robot.MASS, moment)
        shape = pymunk.Poly(body, robot.FOOTPRINT.tolist())
        shape.collision_type = ROBOT_TYPE
        control = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        pivot = pymunk.PivotJoint(control, body, (0.0, 0.0), (0.0, 0.0))
        pivot.max_bias, pivot.max_force = 0.0, DRIVE_FORCE
        gear = pymunk.GearJoint(control, body, 0.0, 1.0)
        gear.max_bias, gear.max_force = 0.0, DRIVE_TORQUE
        space.add(body, shape, control, pivot, gear)
        for b in (body, control):
            b.position, b.angle = (x + dx, y), theta
        out.append((body, control))
    return out


def new_space() -> pymunk.Space:
    space = pymunk.Space()
    space.iterations = 10
    space.collision_slop = 0.001
    return space


def rate(spaces: list[pymunk.Space], robots: list[tuple], steps: int) -> float:
    """CPU microseconds per vector step: commands, 4 substeps of every space, poses."""
    ptrs = [s._space for s in spaces]
    pairs = [(b._body, c._body) for b, c in robots]
    t0 = time.process_time()
    for k in range(steps):
        v = 0.3 if (k // 30) % 2 == 0 else -0.3
        for body, control in pairs:
            a = _cp.cpBodyGetAngle(body)
            _cp.cpBodySetVelocity(control, (v * math.cos(a), v * math.sin(a)))
            _cp.cpBodySetAngularVelocity(control, 0.5)
        for p in ptrs:
            for _ in range(4):
                _cp.cpSpaceStep(p, 0.025)
        for body, _ in pairs:
            _cp.cpBodyGetPosition(body)
    return (time.process_time() - t0) / steps * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--worlds", type=int, default=64)
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    world = cogmap_env.load_world("paper_two_robots")
    m = args.worlds
    many, many_robots = [], []
    for _ in range(m):
        space = new_space()
        many_robots += add_world(space, world, 2, 0.0)
        space.step(0.0)
        many.append(space)
    one = new_space()
    one_robots = [r for k in range(m) for r in add_world(one, world, 2, 100.0 * k)]
    one.step(0.0)
    a = min(rate(many, many_robots, args.steps) for _ in range(args.repeats))
    b = min(rate([one], one_robots, args.steps) for _ in range(args.repeats))
    print(f"M={m}, N=2: {m} spaces {a:,.0f} us/step; one space {b:,.0f} us/step; ratio {a / b:.2f}")


if __name__ == "__main__":
    main()
