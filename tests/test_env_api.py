"""The env passes PettingZoo's, Gymnasium's and SB3's own checkers and registries."""

from __future__ import annotations

from pickle import dumps, loads  # in-memory round trip, as vector envs do

import gymnasium
import numpy as np
import pettingzoo
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from pettingzoo.test import api_test, max_cycles_test, parallel_api_test, parallel_seed_test

import cogmap_env
from cogmap_env import cogmap_v0


def test_parallel_api():
    parallel_api_test(cogmap_env.parallel_env(max_cycles=60), num_cycles=100)


def test_parallel_seed():
    parallel_seed_test(lambda: cogmap_env.parallel_env(max_cycles=50), num_cycles=20)


def test_aec_api():
    api_test(cogmap_env.env(max_cycles=50), num_cycles=60)


def test_max_cycles():
    max_cycles_test(cogmap_v0)


def test_pettingzoo_registry():
    env = pettingzoo.make("parallel", "cogmap_env/cogmap-v0", max_cycles=5)
    env.reset(seed=0)
    assert env.agents == ["robot_0", "robot_1"]
    aec = pettingzoo.make("aec", "cogmap_env/cogmap-v0", max_cycles=5)
    aec.reset(seed=0)
    assert aec.agent_selection == "robot_0"


@pytest.mark.parametrize("env_id", ["cogmap_env/CogMap-v0", "cogmap_env/CogMapTeam-v0"])
def test_gymnasium_check_env(env_id):
    env = gymnasium.make(env_id, max_cycles=50)
    gym_check_env(env.unwrapped)
    env.close()


def test_module_prefixed_id_in_fresh_process():
    import subprocess
    import sys

    code = (
        "import gymnasium; e = gymnasium.make('cogmap_env:CogMap-v0', max_cycles=5); "
        "o, _ = e.reset(seed=0); print(o.shape)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "(21,)"


def test_sb3_check_env():
    sb3_env_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    sb3_env_checker.check_env(gymnasium.make("cogmap_env/CogMap-v0", max_cycles=50).unwrapped)


def test_make_vec():
    vec = gymnasium.make_vec("cogmap_env/CogMap-v0", num_envs=2, vectorization_mode="sync")
    obs, _ = vec.reset(seed=3)
    assert obs.shape == (2, 21)
    obs, rew, term, trunc, _ = vec.step(np.zeros((2, 2), dtype=np.float32))
    assert obs.shape == (2, 21) and rew.shape == (2,)
    vec.close()
    team = gymnasium.make_vec("cogmap_env/CogMapTeam-v0", num_envs=2, vectorization_mode="sync")
    obs, _ = team.reset(seed=3)
    assert obs.shape == (2, 2, 21)
    team.close()


def test_pickle_round_trip_continues_identically():
    env = cogmap_env.parallel_env(max_cycles=20)
    clone = loads(dumps(env))
    a, _ = env.reset(seed=5)
    b, _ = clone.reset(seed=5)
    for agent in env.agents:
        np.testing.assert_array_equal(a[agent], b[agent])
    act = {ag: np.array([0.5, 0.2], dtype=np.float32) for ag in env.agents}
    a = env.step(act)[0]
    b = clone.step(act)[0]
    for agent in env.agents:
        np.testing.assert_array_equal(a[agent], b[agent])


def test_observation_layout_and_truncation():
    env = cogmap_env.parallel_env(max_cycles=3, n_robots=3, world="paper_two_robots")
    obs, infos = env.reset(seed=0)
    assert env.agents == ["robot_0", "robot_1", "robot_2"]
    for agent, o in obs.items():
        assert o.shape == (21,) and o.dtype == np.float32
        assert np.all((o[:16] >= 0.1) & (o[:16] <= 5.0))
        np.testing.assert_array_equal(o[16:], 0.0)  # odometry starts at the origin
        assert env.observation_space(agent).contains(o)
    for step in range(3):
        _, _, term, trunc, _ = env.step({a: np.zeros(2) for a in env.agents})
        assert not any(term.values())
        assert all(trunc.values()) == (step == 2)
    assert env.agents == []
    poses = env.unwrapped.robot_poses()
    assert poses.shape == (3, 3)
