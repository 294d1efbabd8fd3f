"""Pymunk physics of Pioneer robots in a world: static walls, diff-drive bodies, collisions.

Control is direct velocity control: every substep each robot body gets the commanded
forward speed along its heading and the commanded turn rate; the contact solver then removes
whatever would push it into a wall or another robot. Commands follow the Pioneer's
acceleration limits (DESIGN.md section 2) once per 100 ms control period.
"""

from __future__ import annotations

import math

import numpy as np
import pymunk
import pymunk.autogeometry

from cogmap_env import robot
from cogmap_env.world import World

WALL_TYPE = 1
ROBOT_TYPE = 2
#: Default physics substeps per 100 ms control step (25 ms: 12.5 mm at full speed).
DEFAULT_SUBSTEPS = 4


def _ramp(current: np.ndarray, target: np.ndarray, up: float, down: float) -> np.ndarray:
    """Move `current` toward `target` by at most `up` when speeding up, `down` otherwise."""
    delta = target - current
    speeding_up = (np.abs(target) > np.abs(current)) & (target * current >= 0)
    step = np.where(speeding_up, up, down)
    return current + np.clip(delta, -step, step)


class Physics:
    """A Pymunk space holding a world's walls and N Pioneer robots.

    Poses are (x, y, theta) of each robot's rotation centre in the world frame (m, rad).
    """

    def __init__(self, world: World, n_robots: int, substeps: int = DEFAULT_SUBSTEPS) -> None:
        if substeps < 1:
            raise ValueError(f"substeps must be >= 1, got {substeps}")
        self.world = world
        self.n_robots = n_robots
        self.substeps = substeps
        self.space = pymunk.Space()
        self.space.iterations = 10
        self.space.collision_slop = 0.001
        self._add_walls()
        moment = pymunk.moment_for_poly(robot.MASS, robot.FOOTPRINT.tolist())
        self.bodies: list[pymunk.Body] = []
        self._robot_of_shape: dict[pymunk.Shape, int] = {}
        for i in range(n_robots):
            body = pymunk.Body(robot.MASS, moment)
            shape = pymunk.Poly(body, robot.FOOTPRINT.tolist())
            shape.collision_type = ROBOT_TYPE
            shape.friction = 0.0
            self.space.add(body, shape)
            self.bodies.append(body)
            self._robot_of_shape[shape] = i
        self.collisions = np.zeros(n_robots, dtype=np.int64)
        self.space.on_collision(ROBOT_TYPE, WALL_TYPE, begin=self._on_begin)
        self.space.on_collision(ROBOT_TYPE, ROBOT_TYPE, begin=self._on_begin)
        self.command = np.zeros((n_robots, 2))

    def _add_walls(self) -> None:
        static = self.space.static_body
        shapes: list[pymunk.Shape] = []
        for x0, y0, x1, y1 in np.vstack([self.world.wall_rectangles, self.world.rectangles]):
            box = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
            shapes.append(pymunk.Poly(static, box))
        for poly in self.world.polygons:
            pts = [tuple(p) for p in poly] + [tuple(poly[0])]
            for part in pymunk.autogeometry.convex_decomposition(pts, 0.001):
                shapes.append(pymunk.Poly(static, list(part)))
        for s in shapes:
            s.collision_type = WALL_TYPE
            s.friction = 0.0
        self.space.add(*shapes)

    def _on_begin(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: object) -> None:
        for shape in arbiter.shapes:
            index = self._robot_of_shape.get(shape)
            if index is not None:
                self.collisions[index] += 1

    def reset(self, poses: np.ndarray) -> None:
        """Place the robots at world poses (N, 3), at rest, with zeroed collision counts."""
        for body, (x, y, theta) in zip(self.bodies, poses, strict=True):
            body.position = (float(x), float(y))
            body.angle = float(theta)
            body.velocity = (0.0, 0.0)
            body.angular_velocity = 0.0
            self.space.reindex_shapes_for_body(body)
        self.command[:] = 0.0
        self.collisions[:] = 0

    def step(self, target: np.ndarray, dt: float = robot.CONTROL_PERIOD) -> None:
        """Advance one control period with target (v m/s, omega rad/s) per robot, (N, 2)."""
        cmd = self.command
        cmd[:, 0] = _ramp(cmd[:, 0], target[:, 0], robot.ACCELERATION * dt, robot.DECELERATION * dt)
        a_rot = robot.TURN_ACCELERATION * dt
        cmd[:, 1] = _ramp(cmd[:, 1], target[:, 1], a_rot, a_rot)
        h = dt / self.substeps
        commands = cmd.tolist()
        for _ in range(self.substeps):
            for body, (v, w) in zip(self.bodies, commands, strict=True):
                a = body.angle
                body.velocity = (v * math.cos(a), v * math.sin(a))
                body.angular_velocity = w
            self.space.step(h)

    def poses(self) -> np.ndarray:
        """True world poses (N, 3): x, y (m), theta (rad, wrapped to [-pi, pi])."""
        out = np.empty((self.n_robots, 3))
        for i, body in enumerate(self.bodies):
            x, y = body.position
            out[i] = x, y, math.remainder(body.angle, math.tau)
        return out
