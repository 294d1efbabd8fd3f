"""Env options: map observations, rendering, rewards, coverage goal, world resampling."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from pettingzoo.test import parallel_api_test

import cogmap_env

from .conftest import random_actions


def test_dict_observation_passes_parallel_api_test():
    env = cogmap_env.parallel_env(obs_mode="dict", max_cycles=40)
    parallel_api_test(env, num_cycles=50)
    env.reset(seed=0)
    for _ in range(5):  # a few scans while standing still
        obs, *_ = env.step({a: np.zeros(2) for a in env.agents})
    o = obs["robot_0"]
    assert o["map"].shape == (1, 64, 64) and o["map"].dtype == np.uint8
    assert o["vector"].shape == (21,)
    # robot_0 stands in a corner: its map knows free space (255) and walls (0) nearby
    assert (o["map"] == 255).sum() > 20 and (o["map"] == 0).sum() > 10
    before = o["map"].copy()
    for _ in range(20):
        obs, *_ = env.step({a: np.array([1.0, 0.2]) for a in env.agents})
    assert (obs["robot_0"]["map"] != before).sum() > 50  # the crop follows the robot


def test_dict_observation_sb3_check_env():
    checker = pytest.importorskip("stable_baselines3.common.env_checker")
    env = gymnasium.make("cogmap_env/CogMap-v0", obs_mode="dict", max_cycles=30)
    checker.check_env(env.unwrapped)


def test_rgb_array_frames_have_shape_and_change():
    env = cogmap_env.parallel_env(render_mode="rgb_array", max_cycles=50)
    env.reset(seed=0)
    first = env.render()
    assert first.shape == (600, 800, 3) and first.dtype == np.uint8
    for _ in range(10):
        env.step({a: np.array([1.0, 0.3]) for a in env.agents})
    assert (env.render() != first).any()
    env.close()


def test_human_render_headless():
    env = cogmap_env.parallel_env(render_mode="human", max_cycles=5)
    env.reset(seed=0)
    assert env.render() is None
    env.close()


def test_episode_info_and_reward_is_coverage_gain():
    env = cogmap_env.parallel_env(max_cycles=30, reward={"collision": 0.0, "time": 0.0})
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    total, area0 = 0.0, None
    while env.agents:
        _, rew, _, trunc, infos = env.step(random_actions(env, rng))
        total += rew["robot_0"]
        area0 = area0 if area0 is not None else infos["robot_0"]["coverage_area"] - total
    episode = infos["robot_0"]["cogmap_episode"]
    for key in (
        "coverage",
        "explored",
        "accuracy",
        "acceptance_index",
        "collisions",
        "distance",
        "steps_to_50",
        "steps_to_90",
        "steps",
    ):
        assert key in episode
    assert episode["steps"] == 30
    # shared team reward: the sum of rewards equals the gain in correctly known free area
    assert total == pytest.approx(episode["coverage_area"] - area0, abs=1e-6)


def test_individual_rewards_sum_to_team_gain():
    kw = {"max_cycles": 40, "world": "paper_two_robots"}
    shared = cogmap_env.parallel_env(reward={"time": 0.0, "collision": 0.0}, **kw)
    own = cogmap_env.parallel_env(reward={"time": 0.0, "collision": 0.0, "shared": False}, **kw)
    shared.reset(seed=1)
    own.reset(seed=1)
    rng = np.random.default_rng(1)
    for _ in range(40):
        acts = random_actions(shared, rng)
        rs = shared.step(acts)[1]
        ro = own.step(acts)[1]
        assert rs["robot_0"] == pytest.approx(rs["robot_1"])
        assert sum(ro.values()) == pytest.approx(rs["robot_0"], abs=1e-9)


def test_coverage_goal_terminates():
    env = cogmap_env.parallel_env(world="paper_single", n_robots=1, coverage_goal=0.02)
    env.reset(seed=0)
    steps = 0
    while env.agents and steps < 20:  # a robot turning in place sweeps its beams
        _, _, term, trunc, infos = env.step({"robot_0": np.array([0.0, 1.0])})
        steps += 1
    assert steps > 1  # one scan alone labels nothing free
    assert term["robot_0"] and not trunc["robot_0"]
    assert infos["robot_0"]["coverage"] >= 0.02 and "cogmap_episode" in infos["robot_0"]
    assert env.agents == []


def test_resample_world_draws_a_new_world_each_reset():
    env = cogmap_env.parallel_env(world="generated:obstacles", resample_world=True, n_robots=1)
    env.reset(seed=0)
    a = env.world.rectangles.copy()
    env.reset(seed=1)
    b = env.world.rectangles.copy()
    env.reset(seed=0)
    assert a.shape != b.shape or not np.allclose(a, b)
    np.testing.assert_array_equal(env.world.rectangles, a)
    with pytest.raises(ValueError, match="resample_world"):
        cogmap_env.parallel_env(world="paper_single", resample_world=True)


def test_share_start_poses_gives_team_frame_poses():
    env = cogmap_env.parallel_env(world="paper_two_robots", share_start_poses=True)
    _, infos = env.reset(seed=0)
    assert infos["robot_0"]["start_pose"] == pytest.approx((0.0, 0.0, 0.0))
    # robot_1 starts at (11, 7, pi), robot_0 at (1, 1, 0): the offset in robot_0's frame
    x, y, th = infos["robot_1"]["start_pose"]
    assert (x, y) == pytest.approx((10.0, 6.0)) and abs(abs(th) - np.pi) < 1e-6
    plain = cogmap_env.parallel_env(world="paper_two_robots")
    assert "start_pose" not in plain.reset(seed=0)[1]["robot_0"]
