"""Bundled and generated worlds in the environment: robots never end up inside a wall."""

from __future__ import annotations

import numpy as np
import pytest

import cogmap_env
from cogmap_env.worlds.bundled import BUNDLED
from tests.conftest import footprint_world, random_actions


def drive_randomly(world: str, steps: int, n_robots: int = 2, seed: int = 0) -> None:
    """Full-speed random commands (held for 10 steps); check every robot's footprint."""
    env = cogmap_env.parallel_env(world=world, n_robots=n_robots, max_cycles=steps + 1)
    env.reset(seed=seed)
    truth = env.unwrapped.world if hasattr(env, "unwrapped") else env.world
    rng = np.random.default_rng(seed)
    actions = random_actions(env, rng, full_speed=True)
    for t in range(steps):
        if t % 10 == 0:
            actions = random_actions(env, rng, full_speed=True)
        env.step(actions)
        for pose in env.unwrapped.robot_poses():
            inner = footprint_world(pose, scale=0.8)  # allow contact-solver penetration
            assert not truth.solid_at(pose[0], pose[1]), f"{world} step {t}: centre in a wall"
            assert not truth.solid_at(inner[:, 0], inner[:, 1]).any(), f"{world} step {t}"
    env.close()


@pytest.mark.parametrize("name", ["nav2_warehouse", "generated:maze"])
def test_loads_into_env_and_robots_stay_out_of_walls(name):
    drive_randomly(name, steps=2000)


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(BUNDLED))
def test_every_bundled_map_survives_random_driving(name):
    drive_randomly(name, steps=2000, n_robots=4)
