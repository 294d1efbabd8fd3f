"""Frontier exploration agent on the real env: coverage, safety, coordination, determinism."""

from __future__ import annotations

import math

import numpy as np
import pytest

import cogmap_env
from cogmap_env.agents.frontier import Frontier, _from_frame, _to_frame
from cogmap_env.agents.grid_planning import distance_field, frontier_clusters, traversal_cost
from cogmap_env.metric.occupancy import FREE_LABEL, OccupancyGrid
from cogmap_env.worlds.world import FREE

BOX = {
    "name": "box",
    "bounds": [0, 0, 6, 5],
    "rectangles": [[2.5, 2, 3.5, 3]],
    "starts": [[1, 1, 0]],
}


def run(env, policy, steps, seed=0, options=None):
    """Run `steps` steps; return the last infos."""
    obs, infos = env.reset(seed=seed, options=options)
    policy.reset(seed)
    for _ in range(steps):
        obs, _, _, _, infos = env.step(policy.act(obs, infos))
    return infos


def relative_starts(env) -> dict[str, tuple[float, float, float]]:
    """Each robot's start pose in robot_0's start frame (what share_start_poses provides)."""
    starts = env.unwrapped.start_poses
    out = {}
    for i, agent in enumerate(env.possible_agents):
        x, y = _to_frame(starts[0], starts[i][None, :2])[0]
        out[agent] = (float(x), float(y), math.remainder(starts[i][2] - starts[0][2], math.tau))
    return out


def own_map_explored(env, policy, agent="robot_0") -> float:
    """Share of the truth-free cells that the agent's own grid (placed by the true start
    pose) labels free."""
    truth = env.unwrapped.world.raster(0.1)
    start = env.unwrapped.start_poses[env.possible_agents.index(agent)]
    placed = policy.maps()[agent].resampled(start, OccupancyGrid.like(truth))
    return float(np.mean(placed.labels()[truth.labels == FREE] == FREE_LABEL))


def test_explores_a_small_box():
    env = cogmap_env.parallel_env(world=cogmap_env.World.from_dict(BOX), n_robots=1, max_cycles=400)
    policy = Frontier()
    infos = run(env, policy, 300)
    explored = infos["robot_0"].get("explored", own_map_explored(env, policy))
    assert explored > 0.8
    assert infos["robot_0"]["collisions"] <= 2
    assert set(policy.maps()) == {"robot_0"}


@pytest.mark.parametrize(("world", "n"), [("paper_single", 1), ("paper_two_robots", 2)])
def test_no_collision_spikes(world, n):
    env = cogmap_env.parallel_env(world=world, n_robots=n, max_cycles=400)
    policy = Frontier(coordinate=True)
    obs, infos = env.reset(seed=1)
    policy.reset(1)
    policy.set_transforms(relative_starts(env))
    moved = 0.0
    for _ in range(300):
        obs, _, _, _, infos = env.step(policy.act(obs, infos))
    moved = float(np.min(env.unwrapped.distance))
    assert moved > 2.0  # it explores, not just sits still
    assert all(info["collisions"] <= 3 for info in infos.values())


def test_coordinated_robots_pick_different_goals():
    world = cogmap_env.World.from_dict({"name": "open", "bounds": [0, 0, 8, 6], "starts": []})
    options = {"start_poses": [[1.0, 2.6, 0.0], [1.0, 3.4, 0.0]]}
    env = cogmap_env.parallel_env(
        world=world, n_robots=2, max_cycles=50, odometry="none", share_start_poses=True
    )
    goals = {}
    for coordinate in (False, True):
        obs, infos = env.reset(seed=0, options=options)
        assert np.allclose(infos["robot_1"]["start_pose"], relative_starts(env)["robot_1"])
        policy = Frontier(coordinate=coordinate)
        policy.reset(0)
        for _ in range(21):  # a few periodic replans
            obs, _, _, _, infos = env.step(policy.act(obs, infos))
        goals[coordinate] = {
            a: _from_frame(np.array(p), policy.targets()[a][None])[0]
            for a, p in relative_starts(env).items()
        }
        assert (policy.fused_map() is not None) == coordinate
    apart = {c: float(np.hypot(*(g["robot_0"] - g["robot_1"]))) for c, g in goals.items()}
    assert apart[True] > 1.5
    assert apart[True] > apart[False]  # alone, both head for the same frontier here


def test_deterministic_for_a_seed():
    env = cogmap_env.parallel_env(world="paper_single", n_robots=1, max_cycles=200)
    trace = []
    for _ in range(2):
        policy = Frontier()
        obs, infos = env.reset(seed=3)
        policy.reset(3)
        actions = []
        for _ in range(120):
            act = policy.act(obs, infos)
            actions.append(act["robot_0"].copy())
            obs, _, _, _, infos = env.step(act)
        trace.append((np.array(actions), policy.maps()["robot_0"].logodds.copy()))
    np.testing.assert_array_equal(trace[0][0], trace[1][0])
    np.testing.assert_array_equal(trace[0][1], trace[1][1])


def test_planner_respects_walls_and_finds_frontiers():
    labels = np.full((20, 30), -1, dtype=np.int8)
    labels[2:18, 2:28] = 0
    labels[:, 14] = 1  # a wall splits the free region
    labels[9:11, 14] = 0  # with a door too narrow for the robot
    cost, lethal = traversal_cost(labels, 0.1, 0.31, 0.7)
    dist, _ = distance_field(cost, lethal, (5, 10))
    assert np.isfinite(dist[10, 5]) and dist[10, 5] == 0
    assert np.isinf(dist[10, 22])  # the far side is out of reach
    cells, cluster = frontier_clusters(labels, 5)
    assert len(cells) > 0 and cluster.max() >= 1
    assert np.all(labels[cells[:, 1], cells[:, 0]] == 0)
