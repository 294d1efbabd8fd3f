"""The batched env RLlib's single-agent env runners step (`--vector-envs`): world k is the
single env with action repeat, reset with seed s + k, under next-step autoreset."""

from __future__ import annotations

import numpy as np

from cogmap_env.harness.rllib_training import NextStepVectorEnv
from cogmap_env.info_keys import EPISODE_INFO
from cogmap_env.wrappers import WorldFamilyEnv

KW = dict(max_cycles=24, action_repeat=3)
WORLDS = ["paper_two_robots", "generated:rooms"]


def test_worlds_follow_the_single_env_through_next_step_autoreset():
    vec = NextStepVectorEnv(2, WORLDS, **KW)
    singles = [WorldFamilyEnv(WORLDS, n_robots=1, **KW) for _ in range(2)]
    obs, _ = vec.reset(seed=7)
    single_obs = [env.reset(seed=7 + k)[0]["robot_0"] for k, env in enumerate(singles)]
    for k in range(2):
        np.testing.assert_array_equal(obs[k], single_obs[k])
    rng = np.random.default_rng(0)
    ended = 0
    for _ in range(8 + 1):  # 24 steps / repeat 3 = 8 decisions, then the autoreset step
        actions = rng.uniform(-1, 1, (2, 2)).astype(np.float32)
        obs, rewards, term, trunc, infos = vec.step(actions)
        for k, env in enumerate(singles):
            if not env.agents:  # the single env ended on the previous decision
                first, _ = env.reset()
                np.testing.assert_array_equal(obs[k], first["robot_0"])
                assert rewards[k] == 0.0 and not term[k] and not trunc[k]
                continue
            o, r, te, tr, info = env.step({"robot_0": actions[k]})
            np.testing.assert_array_equal(obs[k], o["robot_0"])
            assert rewards[k] == r["robot_0"]
            assert (term[k], trunc[k]) == (te["robot_0"], tr["robot_0"])
            if te["robot_0"] or tr["robot_0"]:
                ended += 1
                assert infos[f"_{EPISODE_INFO}"][k]
                assert infos[EPISODE_INFO][k] == info["robot_0"][EPISODE_INFO]
    assert ended == 2
    vec.close()
