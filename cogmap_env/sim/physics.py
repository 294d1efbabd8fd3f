"""Pymunk physics of Pioneer robots in a world: static walls, diff-drive bodies, collisions.

Control follows Pymunk's top-down tank example: each robot is dragged by a kinematic control
body through a PivotJoint and a GearJoint with bounded force, so the commanded velocity is
solved together with the contacts (setting body velocities directly would integrate into the
walls before the contact solver runs: measured 9 cm of penetration at full speed). Every
substep the control body gets the commanded forward speed along the robot's heading and the
commanded turn rate. Commands follow the Pioneer's acceleration limits (DESIGN.md section 2)
once per 100 ms control period.
"""

from __future__ import annotations

import math

import numpy as np
import pymunk
import pymunk.autogeometry
from pymunk._chipmunk_cffi import lib as _cp

from cogmap_env import robot
from cogmap_env.worlds.world import World

WALL_TYPE = 1
ROBOT_TYPE = 2
#: Default physics substeps per 100 ms control step (25 ms: 12.5 mm at full speed).
DEFAULT_SUBSTEPS = 4
#: Force and torque bounds of the drive joints (N, N m): far above what the acceleration
#: limits need (23 kg * 0.6 m/s^2), low enough that robots cannot crush each other.
DRIVE_FORCE = 500.0
DRIVE_TORQUE = 50.0


def _ramp(current: float, target: float, up: float, down: float) -> float:
    """Move `current` toward `target` by at most `up` when speeding up, `down` otherwise."""
    step = up if abs(target) > abs(current) and target * current >= 0.0 else down
    return current + min(max(target - current, -step), step)


# The per-step loop talks to Chipmunk through Pymunk's cffi `lib` on the bodies' `_body`
# pointers: the Body property wrappers and Space.step's Python bookkeeping (deferred
# add/remove, post-step callbacks: unused here, the collision callbacks only count) cost
# about half of a 2-robot step. Pinned to pymunk 7.4's internals; tests/sim/test_physics.py
# covers the behaviour.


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
        self._controls: list[pymunk.Body] = []
        self._robot_of_shape: dict[pymunk.Shape, int] = {}
        for i in range(n_robots):
            body = pymunk.Body(robot.MASS, moment)
            shape = pymunk.Poly(body, robot.FOOTPRINT.tolist())
            shape.collision_type = ROBOT_TYPE
            shape.friction = 0.0
            control = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
            pivot = pymunk.PivotJoint(control, body, (0.0, 0.0), (0.0, 0.0))
            pivot.max_bias = 0.0
            pivot.max_force = DRIVE_FORCE
            gear = pymunk.GearJoint(control, body, 0.0, 1.0)
            gear.max_bias = 0.0
            gear.max_force = DRIVE_TORQUE
            self.space.add(body, shape, control, pivot, gear)
            self.bodies.append(body)
            self._controls.append(control)
            self._robot_of_shape[shape] = i
        self.wall_collisions = np.zeros(n_robots, dtype=np.int64)
        self.robot_collisions = np.zeros(n_robots, dtype=np.int64)
        self.space.on_collision(ROBOT_TYPE, WALL_TYPE, begin=self._on_wall)
        self.space.on_collision(ROBOT_TYPE, ROBOT_TYPE, begin=self._on_robot)
        self.space.step(0.0)  # runs Pymunk's one-off body checks before the raw steps below
        self._space_ptr = self.space._space
        self._body_ptrs = [b._body for b in self.bodies]
        self._control_ptrs = [c._body for c in self._controls]
        self._command = [[0.0, 0.0] for _ in range(n_robots)]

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

    def _count(self, arbiter: pymunk.Arbiter, counts: np.ndarray) -> None:
        for shape in arbiter.shapes:
            index = self._robot_of_shape.get(shape)
            if index is not None:
                counts[index] += 1

    def _on_wall(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: object) -> None:
        self._count(arbiter, self.wall_collisions)

    def _on_robot(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: object) -> None:
        self._count(arbiter, self.robot_collisions)

    @property
    def command(self) -> np.ndarray:
        """Current commands (N, 2): forward speed (m/s) and turn rate (rad/s) after the
        acceleration limits (a copy)."""
        return np.array(self._command, dtype=np.float64).reshape(self.n_robots, 2)

    @property
    def collisions(self) -> np.ndarray:
        """Contacts begun per robot (N,), with walls and with other robots."""
        return self.wall_collisions + self.robot_collisions

    def reset(self, poses: np.ndarray) -> None:
        """Place the robots at world poses (N, 3), at rest, with zeroed collision counts."""
        for body, control, (x, y, theta) in zip(self.bodies, self._controls, poses, strict=True):
            for b in (body, control):
                b.position = (float(x), float(y))
                b.angle = float(theta)
                b.velocity = (0.0, 0.0)
                b.angular_velocity = 0.0
            self.space.reindex_shapes_for_body(body)
        self._command = [[0.0, 0.0] for _ in range(self.n_robots)]
        self.wall_collisions[:] = 0
        self.robot_collisions[:] = 0

    def step(self, target: np.ndarray | list, dt: float = robot.CONTROL_PERIOD) -> None:
        """Advance one control period with target (v m/s, omega rad/s) per robot, (N, 2)
        (an array or a list of pairs).

        The control bodies move along the chord of each robot's arc (heading at mid-period),
        which is exact for a constant command.
        """
        up, down, turn = (
            robot.ACCELERATION * dt,
            robot.DECELERATION * dt,
            robot.TURN_ACCELERATION * dt,
        )
        targets = target.tolist() if isinstance(target, np.ndarray) else target
        if len(targets) != self.n_robots:
            raise ValueError(f"expected {self.n_robots} targets, got {len(targets)}")
        commands = self._command
        cos, sin, half_dt = math.cos, math.sin, 0.5 * dt
        for i, (tv, tw) in enumerate(targets):
            v, w = commands[i]
            v = _ramp(v, tv, up, down)
            w = _ramp(w, tw, turn, turn)
            commands[i] = [v, w]
            a = _cp.cpBodyGetAngle(self._body_ptrs[i]) + half_dt * w
            control = self._control_ptrs[i]
            _cp.cpBodySetVelocity(control, (v * cos(a), v * sin(a)))
            _cp.cpBodySetAngularVelocity(control, w)
        h = dt / self.substeps
        space = self._space_ptr
        for _ in range(self.substeps):
            _cp.cpSpaceStep(space, h)

    def poses(self) -> np.ndarray:
        """True world poses (N, 3): x, y (m), theta (rad, wrapped to [-pi, pi])."""
        out = []
        tau, remainder = math.tau, math.remainder
        for body in self._body_ptrs:
            p = _cp.cpBodyGetPosition(body)
            out.append((p.x, p.y, remainder(_cp.cpBodyGetAngle(body), tau)))
        return np.array(out, dtype=np.float64)
