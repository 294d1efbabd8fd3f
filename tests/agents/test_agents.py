"""Every built-in agent drives a short episode on every built-in world without error or
collision spikes, in the parallel API and through the AEC API (issue 8)."""

from __future__ import annotations

import numpy as np
import pytest

import cogmap_env
from cogmap_env.agents import aec_action, make_policy, run_episode

WORLDS = [("paper_single", 1), ("paper_two_robots", 2)]
AGENTS = ["random", "wall", "frontier", "paper"]


@pytest.mark.parametrize(("world", "n"), WORLDS)
@pytest.mark.parametrize("name", AGENTS)
def test_short_episode_without_collision_spikes(name: str, world: str, n: int) -> None:
    env = cogmap_env.parallel_env(world=world, n_robots=n, max_cycles=300)
    result = run_episode(env, make_policy(name), seed=3)
    assert result.steps == 300
    per_robot = env.physics.wall_collisions
    assert per_robot.max() <= 2, per_robot
    assert env.distance.min() > 1.0, env.distance  # nobody froze


@pytest.mark.parametrize("name", AGENTS)
def test_aec_loop(name: str) -> None:
    env = cogmap_env.env(world="paper_two_robots", n_robots=2, max_cycles=40)
    env.reset(seed=1)
    policy = make_policy(name)
    policy.reset(1)
    moved = 0
    for agent in env.agent_iter():
        obs, _, term, trunc, _ = env.last()
        action = None if term or trunc else aec_action(policy, agent, obs)
        if action is not None:
            assert action.shape == (2,) and np.all(np.abs(action) <= 1.0)
            moved += 1
        env.step(action)
    assert moved >= 2 * 39
