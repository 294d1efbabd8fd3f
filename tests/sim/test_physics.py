"""Robots never end inside walls or each other; collisions are counted per robot."""

from __future__ import annotations

import numpy as np
import pytest

import cogmap_env
from tests.conftest import footprint_world, random_actions


def assert_clear(env):
    for pose in env.robot_poses():
        corners = footprint_world(pose, scale=0.95)
        assert not env.world.solid_at(corners[:, 0], corners[:, 1]).any(), pose
        assert not env.world.solid_at(pose[0], pose[1])
    for body in env.physics.bodies:
        for shape in body.shapes:
            for hit in env.physics.space.shape_query(shape):
                for point in hit.contact_point_set.points:
                    assert point.distance > -0.01  # at most 1 cm of overlap


@pytest.mark.parametrize("world,n", [("paper_single", 1), ("paper_two_robots", 4)])
def test_random_full_speed_steps_stay_clear(world, n):
    env = cogmap_env.parallel_env(world=world, n_robots=n, max_cycles=100_000)
    env.reset(seed=7, options=None)
    rng = np.random.default_rng(7)
    for step in range(3000):
        env.step(
            random_actions(env, rng, full_speed=True)
            if step % 50 > 10
            else {a: np.array([1.0, 0.0]) for a in env.agents}
        )
        if step % 25 == 0:
            assert_clear(env)
    assert_clear(env)


def test_collisions_counted_per_robot():
    env = cogmap_env.parallel_env(world="paper_single", n_robots=2)
    env.reset(options={"start_poses": [(1.0, 1.0, -np.pi / 2), (1.0, 4.5, 0.0)]})
    infos = {}
    for _ in range(30):  # robot_0 drives into the bottom wall, robot_1 waits
        _, _, _, _, infos = env.step(
            {"robot_0": np.array([1.0, 0.0]), "robot_1": np.array([0.0, 0.0])}
        )
    assert infos["robot_0"]["collisions"] >= 1
    assert infos["robot_1"]["collisions"] == 0
    assert env.robot_poses()[0, 1] > 0.17  # stopped by the wall (front at 0.18 m)


def test_acceleration_limit():
    env = cogmap_env.parallel_env(world="paper_single", n_robots=1, odometry="none")
    env.reset(options={"start_poses": [(1.0, 0.6, 0.0)]})
    obs, *_ = env.step({"robot_0": np.array([1.0, 0.0])})
    assert obs["robot_0"][19] == pytest.approx(0.03, abs=0.01)  # 0.3 m/s^2 * 0.1 s
    for _ in range(30):
        obs, *_ = env.step({"robot_0": np.array([1.0, 0.0])})
    assert obs["robot_0"][19] == pytest.approx(0.5, abs=0.01)
