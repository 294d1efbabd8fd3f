"""Sonar and odometry against independent computations."""

from __future__ import annotations

import math

import numpy as np
import pymunk
import pytest

import cogmap_env
from cogmap_env import robot
from tests.conftest import random_actions


def pymunk_ranges(env) -> np.ndarray:
    """Ideal readings from Pymunk's own segment queries along each beam axis."""
    space = env.physics.space
    out = np.empty((env.n_robots, robot.N_SONARS))
    for r, (x, y, th) in enumerate(env.robot_poses()):
        own = env.physics.bodies[r].shapes
        for k, (sx, sy, sh) in enumerate(robot.SONAR_POSES):
            ox = x + math.cos(th) * sx - math.sin(th) * sy
            oy = y + math.sin(th) * sx + math.cos(th) * sy
            end = (ox + 5.0 * math.cos(th + sh), oy + 5.0 * math.sin(th + sh))
            hits = [
                h
                for h in space.segment_query((ox, oy), end, 0.0, pymunk.ShapeFilter())
                if h.shape not in own
            ]
            d = min((h.alpha * 5.0 for h in hits), default=5.0)
            out[r, k] = min(max(d, 0.1), 5.0)
    return out


@pytest.mark.parametrize("world", ["paper_single", "paper_two_robots"])
def test_ideal_sonar_equals_pymunk_queries(world):
    env = cogmap_env.parallel_env(world=world, n_robots=3, sonar="ideal", odometry="none")
    env.reset(seed=1, options=None)
    rng = np.random.default_rng(2)
    for step in range(120):
        obs, *_ = env.step(random_actions(env, rng))
        if step % 10:
            continue
        reference = pymunk_ranges(env)
        readings = np.stack([obs[a][:16] for a in env.possible_agents])
        np.testing.assert_allclose(readings, reference, atol=0.01)


def test_other_robots_block_sonar():
    env = cogmap_env.parallel_env(world="paper_single", n_robots=2, sonar="ideal", odometry="none")
    obs, _ = env.reset(options={"start_poses": [(1.0, 4.5, 0.0), (2.0, 4.5, math.pi)]})
    # robot_0's front sonars see robot_1 (front face at x = 1.82), not the wall 7 m away
    front = obs["robot_0"][3:5]
    assert np.all(front < 0.8)
    np.testing.assert_allclose(front, pymunk_ranges(env)[0, 3:5], atol=0.01)


def test_specular_and_noise_model_change_readings():
    ideal = cogmap_env.parallel_env(world="paper_single", n_robots=1, sonar="ideal")
    noisy = cogmap_env.parallel_env(world="paper_single", n_robots=1, sonar="harsh")
    pose = {"start_poses": [(1.0, 1.0, 0.6)]}
    a = ideal.reset(seed=0, options=pose)[0]["robot_0"][:16]
    b = noisy.reset(seed=0, options=pose)[0]["robot_0"][:16]
    assert not np.allclose(a, b)
    assert np.all((b >= 0.1) & (b <= 5.0))


def test_odometry_none_equals_true_motion():
    env = cogmap_env.parallel_env(world="paper_two_robots", odometry="none")
    env.reset(seed=4)
    start = env.robot_poses()
    rng = np.random.default_rng(4)
    for _ in range(300):
        obs, *_ = env.step(random_actions(env, rng))
    true = env.robot_poses()
    for i, agent in enumerate(env.possible_agents):
        x0, y0, th0 = start[i]
        dx, dy = true[i, :2] - (x0, y0)
        expected = (
            math.cos(th0) * dx + math.sin(th0) * dy,
            -math.sin(th0) * dx + math.cos(th0) * dy,
            math.remainder(true[i, 2] - th0, math.tau),
        )
        np.testing.assert_allclose(obs[agent][16:19], expected, atol=1e-4)


def test_pioneer_odometry_drifts_a_few_percent():
    env = cogmap_env.parallel_env(world="paper_single", n_robots=1, odometry="pioneer")
    env.reset(seed=0, options={"start_poses": [(1.0, 0.6, 0.0)]})
    for _ in range(70):  # about 3 m straight along the free bottom strip
        obs, *_ = env.step({"robot_0": np.array([1.0, 0.0])})
    true = env.robot_poses()[0]
    travelled = true[0] - 1.0
    error = math.hypot(obs["robot_0"][16] - travelled, obs["robot_0"][17])
    assert 0.0 < error < 0.1 * travelled


def test_no_echo_reads_exactly_max_range_even_with_noise():
    env = cogmap_env.parallel_env(world="paper_single", n_robots=1, sonar="harsh")
    readings = []
    obs, _ = env.reset(seed=0, options={"start_poses": [(4.0, 3.0, 0.3)]})
    for _ in range(50):
        obs, *_ = env.step({"robot_0": np.array([0.0, 1.0])})
        readings.append(obs["robot_0"][:16])
    r = np.concatenate(readings)
    assert (r == np.float32(5.0)).any()
    # noise never pushes an echo past max range nor a missing echo just below it
    assert not ((r > 4.9) & (r < 5.0)).any()


def test_sideways_slides_add_no_bearing_noise_to_odometry():
    """A robot pressed against a wall slides sideways a little each step; the wheels see
    no bearing in that, so the heading estimate must not pick up rotation noise from it (it
    used to, about 4 deg per step: +/-90 deg bearings)."""
    from cogmap_env.sim.odometry import ODOMETRY_PRESETS, Odometry

    rng = np.random.default_rng(0)
    odo = Odometry(1, ODOMETRY_PRESETS["pioneer"])
    pose = np.array([[1.0, 1.0, 0.3]])
    odo.reset(pose, rng)
    for _ in range(100):  # 2 cm sideways per step, no rotation
        pose = pose + np.array([[-0.02 * math.sin(0.3), 0.02 * math.cos(0.3), 0.0]])
        odo.update(pose, rng, 0.1)
    assert abs(odo.estimate[0, 2]) < math.radians(1.0)
    # the slide itself is still integrated (the estimate follows the body)
    assert np.hypot(*odo.estimate[0, :2]) == pytest.approx(2.0, abs=0.1)


def test_twin_transducers_share_ray_directions():
    from cogmap_env.sim.sonar import axis_directions

    axes, twins = axis_directions(robot.SONAR_POSES)
    # the ARIA ring's two side pairs point the same way (+-90 deg): sonars 15 and 8
    assert twins.tolist() == [-1] * 8 + [7] + [-1] * 6 + [0]
    np.testing.assert_allclose(axes[:, 0], np.cos(robot.SONAR_POSES[:, 2]))


def test_segment_grids_share_equal_worlds_grids():
    from cogmap_env.sim.batch import SegmentGrids
    from cogmap_env.sim.raycast import SegmentGrid

    paper = SegmentGrid.build(cogmap_env.load_world("paper_two_robots").segments)
    rooms = SegmentGrid.build(cogmap_env.load_world("generated:rooms", seed=0).segments)
    grids = SegmentGrids([paper, rooms, paper, rooms, paper])
    assert len(grids.segments) == len(paper.segments) + len(rooms.segments)
    for k, g in enumerate([paper, rooms, paper, rooms, paper]):
        s0, c0, i0, s1, c1, i1 = grids.offsets[k]
        np.testing.assert_array_equal(grids.segments[s0:s1], g.segments)
        np.testing.assert_array_equal(grids.lengths[s0:s1], g.lengths)
        np.testing.assert_array_equal(grids.cell_start[c0:c1], g.cell_start)
        np.testing.assert_array_equal(grids.cell_items[i0:i1], g.cell_items)
