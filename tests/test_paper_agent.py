"""The paper agent (issue 6) with the default sensors (sonar and odometry "pioneer")."""

from __future__ import annotations

import math

import numpy as np
import pytest

import cogmap_env
from cogmap_env.agents.paper import PaperAgent


def _run(world: str, n: int, seed: int, steps: int = 3000):
    env = cogmap_env.parallel_env(world=world, n_robots=n, max_cycles=steps)
    agent = PaperAgent()
    obs, infos = env.reset(seed=seed)
    agent.reset(seed)
    actions = []
    while env.agents:
        act = agent.act(obs, infos)
        actions.append(np.stack([act[a] for a in sorted(act)]))
        env.seen_poses = env.robot_poses()  # the true poses of the observations just used
        obs, _, _, _, infos = env.step(act)
    return env, agent, np.array(actions)


def _to_world(start: np.ndarray, pts: np.ndarray) -> np.ndarray:
    x, y, th = start
    c, s = math.cos(th), math.sin(th)
    return np.column_stack([x + c * pts[:, 0] - s * pts[:, 1], y + s * pts[:, 0] + c * pts[:, 1]])


def _true_corners(env) -> np.ndarray:
    return np.array(
        [
            c
            for x0, y0, x1, y1 in env.world.rectangles
            for c in ((x0, y0), (x1, y0), (x1, y1), (x0, y1))
        ]
    )


def test_deterministic_for_a_seed() -> None:
    _, _, a = _run("paper_two_robots", 2, seed=5, steps=400)
    _, _, b = _run("paper_two_robots", 2, seed=5, steps=400)
    assert np.array_equal(a, b)


def test_full_episode_single_no_wall_collisions_and_heading_held() -> None:
    env, agent, _ = _run("paper_single", 1, seed=0)
    assert env.physics.wall_collisions.tolist() == [0]
    assert env.distance[0] > 30.0  # it never froze
    assert env.mapper.coverage > 0.9
    # the heading filter keeps the estimate close to the truth (world = start o estimate)
    robot = agent._controllers["robot_0"]
    true = env.seen_poses[0]
    err = math.remainder(env.start_poses[0][2] + robot.pose[2] - true[2], math.tau)
    assert abs(err) < math.radians(6.0)


@pytest.fixture(scope="module")
def two_robots():
    return _run("paper_two_robots", 2, seed=0)


@pytest.mark.slow
def test_two_robots_full_episode_no_wall_collisions(two_robots) -> None:
    env, _, _ = two_robots
    assert env.physics.wall_collisions.tolist() == [0, 0]
    assert env.distance.min() > 30.0


@pytest.mark.slow
@pytest.mark.xfail(
    reason="seed 0: the nearest corner of the other robot's map is 0.55 m away or more "
    "(need 3 within 30 cm): each map holds its robot's drift (0.1-0.6 m on paper_single "
    "seeds 0-3) and the two robots map mostly different obstacles"
)
def test_two_robots_corner_maps_overlap(two_robots) -> None:
    env, agent, _ = two_robots
    corners = []
    for i, cmap in enumerate(agent.maps().values()):
        pts = np.array([c.pos for c in cmap.corner_map().corners]).reshape(-1, 2)
        corners.append(_to_world(env.start_poses[i], pts))
    d = np.hypot(*(corners[0][:, None, :] - corners[1][None, :, :]).transpose(2, 0, 1))
    assert int((d.min(axis=1) < 0.3).sum()) >= 3


def test_closes_a_loop_around_an_obstacle_with_its_corners() -> None:
    env, agent, _ = _run("paper_single", 1, seed=0)
    robot = agent._controllers["robot_0"]
    truth = _true_corners(env)
    good = 0
    for loop in robot.loops:
        if not loop.around_obstacle or loop.corners is None or len(loop.corners) < 4:
            continue
        w = _to_world(env.start_poses[0], loop.corners)
        d = np.hypot(w[:, None, 0] - truth[None, :, 0], w[:, None, 1] - truth[None, :, 1])
        good += int((d.min(axis=1) < 0.2).sum() >= 4)
    assert good >= 1
