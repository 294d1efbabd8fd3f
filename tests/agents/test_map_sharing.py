"""Map sharing between the paper agent's robots (issue 6: off by default, an option)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import cogmap_env
from cogmap_env.agents.map_sharing import MapSharing, Shared
from cogmap_env.agents.paper import PaperAgent, PaperConfig


def _to_world(start: np.ndarray, pts: np.ndarray) -> np.ndarray:
    x, y, th = start
    c, s = math.cos(th), math.sin(th)
    return np.column_stack([x + c * pts[:, 0] - s * pts[:, 1], y + s * pts[:, 0] + c * pts[:, 1]])


def _run(mode: str, steps: int, share_start_poses: bool):
    env = cogmap_env.parallel_env(
        world="paper_two_robots", n_robots=2, max_cycles=steps, share_start_poses=share_start_poses
    )
    agent = PaperAgent(PaperConfig(share_maps=mode))
    obs, infos = env.reset(seed=0)
    agent.reset(0)
    while env.agents:
        obs, _, _, _, infos = env.step(agent.act(obs, infos))
    return env, agent


def test_off_by_default_and_bad_settings_are_named() -> None:
    assert PaperConfig().share_maps == "off"
    with pytest.raises(ValueError, match="share_maps must be one of"):
        PaperAgent(PaperConfig(share_maps="always"))
    with pytest.raises(ValueError, match="share_every"):
        MapSharing("merge", every=0)
    with pytest.raises(ValueError, match="share_start_poses=True"):
        _run("start_poses", 3, share_start_poses=False)


def test_start_poses_share_the_teammates_trail_in_the_own_frame() -> None:
    env, agent = _run("start_poses", 400, share_start_poses=True)
    robots = agent._controllers
    starts = env.unwrapped.start_poses
    assert agent.sharing.links and len(agent.sharing.exchanges) >= 2
    for me, other in ((0, 1), (1, 0)):
        shared = robots[f"robot_{me}"].shared
        assert len(shared.trail) and shared.cells
        # the teammate's trail, mapped into my frame, lies where the teammate really was:
        # same world points as the teammate's own trail (the last exchange is at most 200
        # steps old, so it is a prefix of the teammate's trail now)
        own = _to_world(starts[other], robots[f"robot_{other}"].cmap.trail)
        seen = _to_world(starts[me], shared.trail)
        np.testing.assert_allclose(seen, own[: len(seen)], atol=1e-9)


def test_a_teammates_trail_makes_an_obstacle_known() -> None:
    agent = PaperAgent()
    agent.reset(0)
    robot = agent.controller("robot_0")
    pose = np.array([1.0, 1.0, 0.0])
    sonar = np.full(16, 5.0)
    sonar[3:5] = 0.5  # a wall ahead
    assert not robot._known_obstacle(sonar, pose)
    robot.shared = Shared(trail=np.array([[1.2, 1.1], [3.0, 3.0]]))
    assert robot._known_obstacle(sonar, pose)
    robot.shared = Shared(trail=np.array([[2.0, 2.0]]))  # 1.4 m away: not on it
    assert not robot._known_obstacle(sonar, pose)
