"""Issue 17: the episode's ``stalled`` metric (longest stretch of steps without a coverage gain),
on real episodes (Pymunk, sonar, odometry), in the single env, the vector env and `cogmap eval`."""

from __future__ import annotations

import math

import numpy as np

import cogmap_env
from cogmap_env import CogMapEnv, CogMapVectorEnv
from cogmap_env.agents import make_policy
from cogmap_env.env import STALL_EPSILON
from cogmap_env.harness.evaluation import TABLE_COLUMNS, markdown_table
from cogmap_env.info_keys import EPISODE_INFO


def _reference(series: list[float]) -> int:
    """Longest run of steps whose coverage is no new best (by more than STALL_EPSILON) of the
    series so far; series[0] is the reset's coverage."""
    best, run, top = 0, 0, series[0]
    for c in series[1:]:
        if c > top + STALL_EPSILON:
            top, run = c, 0
        else:
            run += 1
            best = max(best, run)
    return best


def _wall_follower_episode(steps: int, stop_at: int | None) -> tuple[dict, list[float]]:
    """One wall follower in paper_single; from `stop_at` on it sends (0, 0). Returns the
    episode dict and the coverage of the reset and of every step."""
    env = cogmap_env.parallel_env(world="paper_single", n_robots=1, max_cycles=steps)
    policy = make_policy("wall")
    obs, infos = env.reset(seed=0)
    policy.reset(0)
    series = [env.unwrapped.mapper.coverage]
    t = 0
    while env.agents:
        if stop_at is not None and t >= stop_at:
            actions = {a: np.zeros(2, dtype=np.float32) for a in obs}
        else:
            actions = policy.act(obs, infos)
        obs, _, _, _, infos = env.step(actions)
        series.append(infos["robot_0"]["coverage"])
        t += 1
    return infos["robot_0"][EPISODE_INFO], series


def test_a_robot_that_stops_stalls_for_the_rest_of_the_episode():
    stopped, series = _wall_follower_episode(700, stop_at=300)
    assert stopped["stalled"] == _reference(series)
    # it brakes within a few steps, then no scan counts (motion-gated map): no gain again
    assert 390 <= stopped["stalled"] <= 400  # measured 399
    moving, series = _wall_follower_episode(700, stop_at=None)
    assert moving["stalled"] == _reference(series)
    assert moving["stalled"] < 200  # measured 103: it keeps finding new floor
    assert moving["coverage"] > stopped["coverage"]


def test_stalled_counts_a_team_that_never_moves():
    env = CogMapEnv(world="paper_two_robots", n_robots=2, max_cycles=50)
    env.reset(seed=3)
    for _ in range(50):
        *_, infos = env.step({a: np.zeros(2) for a in env.agents})
    assert infos["robot_0"][EPISODE_INFO]["stalled"] == 50
    assert env.episode_metrics()["steps"] == 50


def test_vector_env_reports_the_single_envs_stall():
    # worlds idle on some steps and autoreset: world k's episode dict equals a single env's
    vec = CogMapVectorEnv(num_envs=2, n_robots=2, max_cycles=60)
    singles = [CogMapEnv(n_robots=2, max_cycles=60) for _ in range(2)]
    vec.reset(seed=5)
    for k, s in enumerate(singles):
        s.reset(seed=5 + k)
    rng = np.random.default_rng(0)
    agents = vec.possible_agents
    finals = 0
    for t in range(130):
        # world 1 stands still for stretches: long stalls, then gains again
        actions = rng.uniform(-1, 1, (2, 2, 2))
        if 20 <= t % 60 < 45:
            actions[1] = 0.0
        active = np.array([True, t % 4 != 1])
        _, _, _, _, infos = vec.step(actions, active)
        for k, single in enumerate(singles):
            if not active[k]:
                continue
            *_, i = single.step({a: actions[k, j] for j, a in enumerate(agents)})
            if not single.agents:
                finals += 1
                assert infos["_final_info"][k]
                vec_ep = infos["final_info"][k][agents[0]][EPISODE_INFO]
                assert vec_ep["stalled"] == i[agents[0]][EPISODE_INFO]["stalled"]
                single.reset()
            else:
                assert (
                    vec.sync(k).episode_metrics()["stalled"] == single.episode_metrics()["stalled"]
                ), (t, k)
    assert finals >= 3
    vec.close()


def test_evaluation_table_reports_the_stall_and_the_share_over_1000_steps():
    rows = [
        {"policy": "p", "n_robots": 2, "stalled": 1500},
        {"policy": "p", "n_robots": 2, "stalled": 100},
        {"policy": "p", "n_robots": 2, "stalled": 200},
        {"policy": "p", "n_robots": 2, "stalled": 1001},
    ]
    for r in rows:
        r.update({c: None for c in ("coverage_at_500", "coverage_at_1000", "coverage_at_3000")})
    table = markdown_table(
        [dict.fromkeys(c for c in TABLE_COLUMNS if not c.startswith("stalled")) | r for r in rows]
    )
    head, _, line = table.splitlines()
    cells = [c.strip() for c in line.strip("|").split("|")]
    columns = [c.strip() for c in head.strip("|").split("|")]
    assert cells[columns.index("stalled")] == "700"
    assert math.isclose(float(cells[columns.index("stalled_over_1000")]), 0.5)
