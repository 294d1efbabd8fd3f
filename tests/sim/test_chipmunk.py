"""The vector env's compiled Chipmunk calls (`cogmap_env.sim.chipmunk`, `batch.step_spaces`)
give `Physics.step` and `Physics.poses` bit for bit, collisions counted included."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cogmap_env import robot
from cogmap_env.sim import chipmunk
from cogmap_env.sim.batch import step_spaces
from cogmap_env.sim.physics import Physics
from cogmap_env.worlds.catalog import load_world

pytestmark = pytest.mark.skipif(not chipmunk.SUPPORTED, reason="C ABI not supported here")


def test_wrap_angle_is_math_remainder_bit_for_bit():
    rng = np.random.default_rng(0)
    half = [(k + 0.5) * math.tau for k in range(-20, 20)]
    values = [
        *rng.uniform(-10.0, 10.0, 5000),
        *rng.uniform(-1e4, 1e4, 5000),
        *rng.normal(0.0, 1e-3, 500),
        *half,
        *(np.nextafter(h, np.inf) for h in half),
        *(np.nextafter(h, -np.inf) for h in half),
        0.0,
        -0.0,
        math.pi,
        -math.pi,
        math.tau,
        -math.tau,
        5e-324,
        1e300,
    ]
    for v in values:
        got, want = chipmunk.wrap_angle(float(v)), math.remainder(float(v), math.tau)
        assert got == want and math.copysign(1.0, got) == math.copysign(1.0, want), v


def _world_pair(n: int) -> tuple[list[Physics], list[Physics]]:
    world = load_world("paper_two_robots")
    starts = np.array([[1.0, 1.0, -math.pi / 2], [2.0, 1.5, math.pi], [3.0, 3.0, 0.3]])[:n]
    pairs = []
    for _ in range(2):
        worlds = [Physics(world, n), Physics(world, n)]
        for ph in worlds:
            ph.reset(starts)
        pairs.append(worlds)
    return pairs[0], pairs[1]


def test_step_spaces_matches_physics_step_with_collisions_and_idle_worlds():
    n, m = 3, 2
    python, compiled = _world_pair(n)
    dt = robot.CONTROL_PERIOD
    functions = chipmunk.functions()
    spaces = np.array([chipmunk.address(ph._space_ptr) for ph in compiled], dtype=np.int64)
    substeps = np.array([ph.substeps for ph in compiled], dtype=np.int64)
    bodies = np.array(
        [chipmunk.address(b) for ph in compiled for b in ph._body_ptrs], dtype=np.int64
    )
    controls = np.array(
        [chipmunk.address(c) for ph in compiled for c in ph._control_ptrs], dtype=np.int64
    )
    rng = np.random.default_rng(3)
    poses = np.concatenate([ph.poses() for ph in compiled])
    for step in range(120):
        target = np.tile([0.5, 0.0], (m * n, 1))  # full speed: robot_0 hits the wall
        target[:, 1] = rng.uniform(-1.0, 1.0, m * n) if step % 30 > 20 else 0.0
        active = np.array([True, step % 4 != 1])
        for k, ph in enumerate(python):
            if active[k]:
                ph.step(target[k * n : (k + 1) * n])
                compiled[k]._command = [list(c) for c in ph._command]  # same ramped commands
        commands = np.array([c for ph in compiled for c in ph._command], dtype=np.float64)
        out = np.empty_like(poses)
        step_spaces(functions, spaces, substeps, bodies, controls, active, commands, dt,
                    poses, out)  # fmt: skip
        poses = out
        want = np.concatenate([ph.poses() for ph in python])
        assert poses.tobytes() == want.tobytes(), step
    for a, b in zip(python, compiled, strict=True):
        assert a.wall_collisions.tolist() == b.wall_collisions.tolist()
        assert a.robot_collisions.tolist() == b.robot_collisions.tolist()
    assert python[0].wall_collisions.sum() >= 1
