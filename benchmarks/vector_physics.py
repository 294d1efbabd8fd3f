"""Pymunk layouts for the vector env (issue 20): M spaces stepped in one loop vs one space
holding the M worlds 100 m apart, and the M spaces driven by the vector env's compiled loop.

Times the Chipmunk part of a vector step (drive commands, 4 substeps, poses read back) for
M copies of `paper_two_robots` with N = 2 robots, process CPU time, best of `--repeats`.
The vector env uses M spaces: one shared space is a little faster to step through cffi,
but offsetting a world by 100 k m changes the rounding of every coordinate, so its episodes
would no longer be the single env's bit for bit (issue 20, item 3). The vector env makes
the same Chipmunk calls from one compiled kernel (`cogmap_env.sim.batch.step_spaces`),
without the Python-level call per body and function that the cffi loop pays.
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
from cogmap_env.sim import chipmunk
from cogmap_env.sim.batch import step_spaces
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


def rate_compiled(spaces: list[pymunk.Space], robots: list[tuple], steps: int) -> float:
    """`rate` through `step_spaces`: the same commands, substeps and pose reads."""
    functions = chipmunk.functions()
    ptrs = np.array([chipmunk.address(s._space) for s in spaces], dtype=np.int64)
    bodies = np.array([chipmunk.address(b._body) for b, _ in robots], dtype=np.int64)
    controls = np.array([chipmunk.address(c._body) for _, c in robots], dtype=np.int64)
    substeps = np.full(len(spaces), 4, dtype=np.int64)
    active = np.ones(len(spaces), dtype=bool)
    commands = np.zeros((len(robots), 2))
    commands[:, 1] = 0.5
    poses = np.zeros((len(robots), 3))
    out = np.zeros_like(poses)
    t0 = time.process_time()
    for k in range(steps):
        commands[:, 0] = 0.3 if (k // 30) % 2 == 0 else -0.3
        step_spaces(functions, ptrs, substeps, bodies, controls, active, commands, 0.1, poses,
                    out)  # fmt: skip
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
    if chipmunk.SUPPORTED:
        c = min(rate_compiled(many, many_robots, args.steps) for _ in range(args.repeats))
        print(
            f"{m} spaces through the compiled loop (the vector env): {c:,.0f} us/step, "
            f"{c / m:.1f} us per world; {a / c:.2f}x faster than the cffi loop"
        )


if __name__ == "__main__":
    main()
