"""SafetyShield: the PettingZoo API holds, full-speed driving no longer hits walls, and bad
actions still get the env's errors."""

from __future__ import annotations

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test

import cogmap_env
from cogmap_env.wrappers import ActionRepeat, SafetyShield


def _drive_straight(env, steps: int) -> int:
    obs, _ = env.reset(seed=0)
    for _ in range(steps):
        if not env.agents:
            break
        obs, _, _, _, infos = env.step({a: np.array([1.0, 0.0], np.float32) for a in env.agents})
    return sum(info["wall_collisions"] for info in infos.values())


def test_parallel_api_holds_behind_the_shield():
    parallel_api_test(SafetyShield(cogmap_env.parallel_env(max_cycles=60)), num_cycles=60)


def test_shield_stops_full_speed_wall_hits():
    kwargs = {"world": "paper_single", "n_robots": 1, "max_cycles": 400}
    assert _drive_straight(cogmap_env.parallel_env(**kwargs), 400) > 0
    assert _drive_straight(SafetyShield(cogmap_env.parallel_env(**kwargs)), 400) == 0


def test_bad_actions_get_the_envs_errors():
    env = SafetyShield(cogmap_env.parallel_env(n_robots=2))
    env.reset(seed=0)
    good = np.zeros(2, np.float32)
    with pytest.raises(ValueError, match="unknown agent"):
        env.step({"robot_0": good, "robot_1": good, "robot_9": good})
    with pytest.raises(ValueError, match=r"shape \(2,\)"):
        env.step({"robot_0": np.zeros(3), "robot_1": good})
    with pytest.raises(ValueError, match="NaN"):
        env.step({"robot_0": np.array([np.nan, 0.0]), "robot_1": good})
    with pytest.raises(ValueError, match="no action for robot_1"):
        env.step({"robot_0": good})


def test_action_repeat_sums_rewards_of_the_repeated_steps():
    parallel_api_test(ActionRepeat(cogmap_env.parallel_env(max_cycles=40), 3), num_cycles=20)
    plain = cogmap_env.parallel_env(world="paper_two_robots", n_robots=2, max_cycles=10)
    held = ActionRepeat(
        cogmap_env.parallel_env(world="paper_two_robots", n_robots=2, max_cycles=10), 4
    )
    plain.reset(seed=3)
    held.reset(seed=3)
    rng = np.random.default_rng(0)
    for _ in range(3):  # 4 + 4 + 2 env steps: the episode ends inside the last repeat
        actions = {a: rng.uniform(-1, 1, 2).astype(np.float32) for a in held.agents}
        want = dict.fromkeys(actions, 0.0)
        for _ in range(4):
            obs, rewards, *_, infos = plain.step(actions)
            for a in rewards:
                want[a] += rewards[a]
            if not plain.agents:
                break
        got_obs, got, *_, got_infos = held.step(actions)
        assert got == pytest.approx(want, rel=0, abs=1e-12)
        for a in obs:
            np.testing.assert_array_equal(got_obs[a], obs[a])
    assert not held.agents and got_infos["robot_0"]["step"] == 10
    with pytest.raises(ValueError, match="action repeat"):
        ActionRepeat(cogmap_env.parallel_env(), 0)
