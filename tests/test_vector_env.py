"""The batched vector env (issue 20): world k is exactly a single env reset with seed s + k,
through autoresets, for every sonar and odometry preset; Gymnasium's and SB3's faces."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest

import cogmap_env  # noqa: F401 - registers the ids
from cogmap_env import CogMapEnv, CogMapVectorEnv
from cogmap_env.gym_env import CogMapGymEnv, CogMapTeamGymEnv
from cogmap_env.info_keys import EPISODE_INFO


def _stack(obs: dict, agents: list[str]) -> np.ndarray:
    return np.stack([obs[a] for a in agents])


def _run_against_singles(m: int, n: int, steps: int, seed: int, **kwargs) -> int:
    """Step a vector env of m worlds and m single envs with the same random actions; assert
    every observation, reward, flag and info is equal. Returns the episodes ended."""
    vec = CogMapVectorEnv(num_envs=m, n_robots=n, **kwargs)
    singles = [CogMapEnv(n_robots=n, **kwargs) for _ in range(m)]
    agents = vec.possible_agents
    obs, infos = vec.reset(seed=seed)
    for k, single in enumerate(singles):
        o, i = single.reset(seed=seed + k)
        np.testing.assert_array_equal(obs[k], _stack(o, agents))
        assert vec.agent_infos(infos, k) == i
    rng = np.random.default_rng(seed)
    ended = 0
    for t in range(steps):
        actions = rng.uniform(-1.2, 1.2, (m, n, 2)).astype(np.float32)
        obs, rewards, term, trunc, infos = vec.step(actions)
        assert obs.shape == (m, n, 21) and obs.dtype == np.float32
        assert rewards.shape == (m, n)
        for k, single in enumerate(singles):
            o, r, te, tr, i = single.step({a: actions[k, j] for j, a in enumerate(agents)})
            done = te[agents[0]] or tr[agents[0]]
            assert (bool(term[k]), bool(trunc[k])) == (te[agents[0]], tr[agents[0]]), (t, k)
            assert rewards[k].tolist() == [r[a] for a in agents], (t, k)
            if done:
                ended += 1
                assert infos["_final_obs"][k]
                np.testing.assert_array_equal(infos["final_obs"][k], _stack(o, agents))
                assert infos["final_info"][k] == i
                assert EPISODE_INFO in infos["final_info"][k][agents[0]]
                o, i = single.reset()  # same-step autoreset: the next episode's start
            else:
                assert "final_obs" not in infos or not infos["_final_obs"][k]
            np.testing.assert_array_equal(obs[k], _stack(o, agents), err_msg=f"{t} {k}")
            assert vec.agent_infos(infos, k) == i, (t, k)
    vec.close()
    return ended


@pytest.mark.parametrize("n", [1, 2, 4])
@pytest.mark.parametrize("odometry", ["none", "pioneer", "harsh"])
@pytest.mark.parametrize("sonar", ["ideal", "pioneer", "harsh"])
def test_worlds_are_single_envs_for_every_preset(sonar, odometry, n):
    ended = _run_against_singles(
        2, n, 26, seed=7, sonar=sonar, odometry=odometry, max_cycles=12, random_starts=True
    )
    assert ended == 4  # two episodes per world, autoreset in between


@pytest.mark.parametrize("n", [8, 9])
def test_crowded_teams_match_single_envs(n):
    # robots in each other's sonar cones, contacts between them; the team distance is
    # NumPy's pairwise sum from 8 robots on
    ended = _run_against_singles(2, n, 30, seed=5, max_cycles=20, random_starts=True)
    assert ended == 2


def test_resampled_families_goal_and_options_match_single_envs():
    ended = _run_against_singles(
        3,
        2,
        40,
        seed=3,
        world="generated:rooms",
        resample_world=True,
        max_cycles=30,
        coverage_goal=0.02,
        reward={"shared": False, "collision": 2.0},
        share_start_poses=True,
    )
    assert ended >= 3


def test_different_world_specs_per_world():
    vec = CogMapVectorEnv(num_envs=3, world=["paper_two_robots", "generated:maze"], n_robots=2)
    obs, _ = vec.reset(seed=0)
    assert vec.envs[0].world is not vec.envs[1].world
    assert vec.envs[2].world.name == vec.envs[0].world.name
    single = CogMapEnv(world="generated:maze", n_robots=2)
    o, _ = single.reset(seed=1)
    np.testing.assert_array_equal(obs[1], _stack(o, single.possible_agents))


def test_bad_actions_name_the_problem():
    vec = CogMapVectorEnv(num_envs=2, n_robots=2)
    with pytest.raises(RuntimeError, match="reset"):
        vec.step(np.zeros((2, 2, 2)))
    vec.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(2, 2, 2\)"):
        vec.step(np.zeros((2, 3)))
    bad = np.zeros((2, 2, 2))
    bad[1, 0, 1] = np.nan
    with pytest.raises(ValueError, match="NaN or infinite.*world 1, robot_0"):
        vec.step(bad)
    with pytest.raises(ValueError, match="real numbers"):
        vec.step(np.full((2, 2, 2), "a"))
    with pytest.raises(ValueError, match="num_envs"):
        CogMapVectorEnv(num_envs=0)
    with pytest.raises(ValueError, match="obs_mode"):
        CogMapVectorEnv(num_envs=1, obs_mode="dict")


def test_make_vec_single_robot_id():
    env = gymnasium.make_vec(
        "cogmap_env/CogMap-v0", num_envs=3, vectorization_mode="vector_entry_point", max_cycles=4
    )
    assert env.observation_space.shape == (3, 21) and env.action_space.shape == (3, 2)
    assert env.metadata["autoreset_mode"] == gymnasium.vector.AutoresetMode.SAME_STEP
    obs, infos = env.reset(seed=11)
    assert obs.shape == (3, 21) and infos["coverage"].shape == (3,)
    singles = [CogMapGymEnv(max_cycles=4) for _ in range(3)]
    for k, single in enumerate(singles):
        np.testing.assert_array_equal(obs[k], single.reset(seed=11 + k)[0])
    action = np.tile(np.array([0.8, 0.3], np.float32), (3, 1))
    for _ in range(4):
        obs, rewards, term, trunc, infos = env.step(action)
        results = [s.step(action[k]) for k, s in enumerate(singles)]
        assert rewards.tolist() == [r[1] for r in results]
    assert trunc.all() and not term.any()
    for k in range(3):
        np.testing.assert_array_equal(infos["final_obs"][k], results[k][0])
        assert infos["final_info"][k] == results[k][4]
        np.testing.assert_array_equal(obs[k], singles[k].reset()[0])
    with pytest.raises(ValueError, match=r"shape \(3, 2\)"):
        env.step(np.zeros((3, 1, 2)))
    env.close()


def test_make_vec_team_id():
    env = gymnasium.make_vec(
        "cogmap_env/CogMapTeam-v0",
        num_envs=2,
        vectorization_mode="vector_entry_point",
        n_robots=3,
        max_cycles=5,
    )
    assert env.observation_space.shape == (2, 3, 21) and env.action_space.shape == (2, 3, 2)
    obs, infos = env.reset(seed=4)
    singles = [CogMapTeamGymEnv(n_robots=3, max_cycles=5) for _ in range(2)]
    for k, single in enumerate(singles):
        np.testing.assert_array_equal(obs[k], single.reset(seed=4 + k)[0])
    rng = np.random.default_rng(0)
    for _ in range(5):
        action = rng.uniform(-1, 1, (2, 3, 2)).astype(np.float32)
        obs, rewards, term, trunc, infos = env.step(action)
        results = [s.step(action[k]) for k, s in enumerate(singles)]
        assert rewards.tolist() == [r[1] for r in results]
        if not trunc.any():  # (at the end the infos are the next episode's first)
            assert infos["robots"]["robot_2"]["distance"].tolist() == [
                r[4]["robots"]["robot_2"]["distance"] for r in results
            ]
    assert trunc.all()
    assert infos["final_info"][1] == results[1][4]
    env.close()


@pytest.mark.parametrize("repeat", [1, 3])
def test_sb3_batched_vec_env_gives_the_supersuit_episodes(repeat):
    pytest.importorskip("stable_baselines3")
    pytest.importorskip("supersuit")
    from cogmap_env.harness.sb3_batched import BatchedSB3VecEnv
    from cogmap_env.harness.sb3_vec_env import make_sb3_vec_env

    # with repeat 3 an episode of 7 steps ends inside the third decision's repeat
    kwargs = {"n_robots": 2, "max_cycles": 6 if repeat == 1 else 7, "random_starts": True}
    worlds = ["generated:rooms", "paper_two_robots"]
    batched = make_sb3_vec_env(3, worlds, action_repeat=repeat, **kwargs)
    assert isinstance(batched, BatchedSB3VecEnv)
    stack = make_sb3_vec_env(3, worlds, batched=False, action_repeat=repeat, **kwargs)
    try:
        assert batched.num_envs == stack.num_envs == 6
        batched.seed(2)
        stack.seed(2)
        np.testing.assert_array_equal(batched.reset(), stack.reset())
        rng = np.random.default_rng(1)
        for t in range(13):
            actions = rng.uniform(-1, 1, (6, 2)).astype(np.float32)
            a, b = batched.step(actions), stack.step(actions)
            np.testing.assert_array_equal(a[0], b[0])
            np.testing.assert_array_equal(a[1], b[1])
            np.testing.assert_array_equal(a[2], b[2])
            for ia, ib in zip(a[3], b[3], strict=True):
                if "terminal_observation" in ib:
                    np.testing.assert_array_equal(
                        ia["terminal_observation"], ib["terminal_observation"]
                    )
                    assert ia["TimeLimit.truncated"] is ib["TimeLimit.truncated"] is True
                    assert ia[EPISODE_INFO] == ib[EPISODE_INFO]
                else:
                    assert "terminal_observation" not in ia
            assert a[2].any() == (t in ((5, 11) if repeat == 1 else (2, 5, 8, 11)))
    finally:
        batched.close()
        stack.close()


def test_idle_worlds_are_left_as_they_are():
    vec = CogMapVectorEnv(num_envs=3, n_robots=2, max_cycles=50, sonar="harsh")
    single = CogMapEnv(n_robots=2, max_cycles=50, sonar="harsh")
    vec.reset(seed=0)
    single.reset(seed=1)
    rng = np.random.default_rng(0)
    for t in range(12):
        actions = rng.uniform(-1, 1, (3, 2, 2))
        active = np.array([True, t % 3 == 0, True])
        obs, rewards, _, _, infos = vec.step(actions, active)
        if active[1]:
            o, r, _, _, i = single.step(
                {a: actions[1, j] for j, a in enumerate(["robot_0", "robot_1"])}
            )
        else:
            assert rewards[1].tolist() == [0.0, 0.0]
        np.testing.assert_array_equal(obs[1], _stack(o, ["robot_0", "robot_1"]))
        assert vec.agent_infos(infos, 1) == i
    with pytest.raises(ValueError, match="active"):
        vec.step(np.zeros((3, 2, 2)), np.ones(2, dtype=bool))


def test_long_episodes_cross_draw_blocks_and_history_growth():
    # DRAW_BLOCK steps of noise per refill, mapper histories grow past 1024 steps
    ended = _run_against_singles(2, 2, 1040, seed=1, max_cycles=1030)
    assert ended == 2


def test_the_cffi_physics_loop_gives_the_compiled_loops_steps():
    # `_step_physics_python` serves platforms without `chipmunk.SUPPORTED`
    envs = [CogMapVectorEnv(num_envs=3, n_robots=3, max_cycles=40) for _ in range(2)]
    envs[1]._chipmunk = None
    outs = [env.reset(seed=4) for env in envs]
    rng = np.random.default_rng(4)
    for t in range(60):
        actions = rng.uniform(-1.2, 1.2, (3, 3, 2))
        active = np.array([True, t % 3 != 1, True])
        outs = [env.step(actions, active) for env in envs]
        np.testing.assert_array_equal(outs[0][0], outs[1][0])
        assert outs[0][1].tolist() == outs[1][1].tolist()
        assert outs[0][4]["wall_collisions"].tolist() == outs[1][4]["wall_collisions"].tolist()
    np.testing.assert_array_equal(envs[0]._poses, envs[1]._poses)


@pytest.mark.parametrize("shared", [False, True])
def test_step_tail_equals_the_numpy_bookkeeping(shared):
    """`metric.batch.step_tail` (the vector step's bookkeeping in one compiled call) gives
    the coverage history, stall counts, new collisions, rewards and flags of the NumPy
    form it replaced, idle worlds included; `_round` rounds as `RewardConfig.rewards`."""
    from cogmap_env.env import STALL_EPSILON
    from cogmap_env.metric.batch import step_rewards, step_tail
    from cogmap_env.metric.rewards import REWARD_DECIMALS

    rng = np.random.default_rng(5)
    m, n, h, max_cycles, goal = 9, 3, 12, 8, 0.6
    weights = np.array([1.5, 0.7, 0.01])
    for _ in range(50):
        active = rng.random(m) < 0.7
        steps = rng.integers(2, 11, m)
        coverage = rng.choice([0.1, 0.3, 0.6, 0.9], m) + rng.choice([0.0, STALL_EPSILON], m)
        top = rng.choice([0.1, 0.3, 0.6], m)
        run, longest = rng.integers(0, 5, m), rng.integers(0, 9, m)
        walls, robots = rng.integers(0, 4, m * n), rng.integers(0, 4, m * n)
        seen = rng.integers(0, 3, m * n)
        gains = rng.integers(-3, 20, m * n)
        hist = rng.random((m, h))
        # the NumPy form (CogMapVectorEnv.step before step_tail)
        want_hist, live = hist.copy(), np.flatnonzero(active)
        cycles = steps - 1
        want_hist[live, cycles[live] - 1] = coverage[live]
        c = coverage[live]
        gain = c > top[live] + STALL_EPSILON
        want_top, want_run, want_longest = top.copy(), run.copy(), longest.copy()
        want_top[live] = np.where(gain, c, top[live])
        want_run[live] = np.where(gain, 0, run[live] + 1)
        want_longest[live] = np.maximum(longest[live], want_run[live])
        new = walls + robots - seen
        want_raw = np.zeros(m if shared else m * n)
        step_rewards(gains, 0.01, new, n, *weights, shared, want_raw)
        want_trunc = cycles >= max_cycles
        want_term = coverage >= goal
        want_trunc &= ~want_term
        want_term &= active
        want_trunc &= active
        # the compiled form
        raw = np.zeros_like(want_raw)
        term, trunc = np.empty(m, bool), np.empty(m, bool)
        step_tail(active, hist, top, run, longest, STALL_EPSILON, walls, robots, seen, gains,
                  0.01, n, weights, shared, raw, max_cycles, goal, term, trunc, coverage,
                  steps)  # fmt: skip
        np.testing.assert_array_equal(hist, want_hist)
        np.testing.assert_array_equal(top, want_top)
        np.testing.assert_array_equal(run, want_run)
        np.testing.assert_array_equal(longest, want_longest)
        np.testing.assert_array_equal(seen, walls + robots)
        np.testing.assert_array_equal(raw[active.repeat(1 if shared else n)],
                                      want_raw[active.repeat(1 if shared else n)])  # fmt: skip
        np.testing.assert_array_equal(term, want_term)
        np.testing.assert_array_equal(trunc, want_trunc)
    env = CogMapVectorEnv(num_envs=1, n_robots=1)
    values = (rng.integers(-5, 50, 200) * 0.01 * 1.5 - 0.01).tolist() * 2
    assert env._round(values) == [round(v, REWARD_DECIMALS) + 0.0 for v in values]
    env.close()
