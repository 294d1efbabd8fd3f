"""The newcomer's path (issue 18): wrappers, extras, policy options, ground truth, CLI."""

from __future__ import annotations

import subprocess
import sys

import gymnasium
import numpy as np
import pytest
from gymnasium.wrappers import RecordEpisodeStatistics

import cogmap_env
from cogmap_env.agents import make_policy, parse_policy_spec, policy_label, policy_options
from cogmap_env.info_keys import EPISODE_INFO


# ------------------------------------------------------------------ episode info key
@pytest.mark.parametrize("env_id", ["cogmap_env/CogMap-v0", "cogmap_env/CogMapTeam-v0"])
def test_record_episode_statistics_keeps_the_metrics(env_id):
    env = RecordEpisodeStatistics(gymnasium.make(env_id, max_cycles=5, sonar="ideal"))
    env.reset(seed=0)
    done = False
    while not done:
        _, _, term, trunc, info = env.step(np.zeros(env.action_space.shape, np.float32))
        done = term or trunc
    assert info["episode"]["l"] == 5  # Gymnasium's own statistics
    assert info[EPISODE_INFO]["steps"] == 5 and 0.0 <= info[EPISODE_INFO]["coverage"] <= 1.0
    env.close()


def test_sb3_monitor_keeps_the_metrics():
    monitor = pytest.importorskip("stable_baselines3.common.monitor")
    env = monitor.Monitor(gymnasium.make("cogmap_env/CogMap-v0", max_cycles=4, sonar="ideal"))
    env.reset(seed=0)
    for _ in range(4):
        _, _, term, trunc, info = env.step(np.zeros(2, np.float32))
    assert term or trunc
    assert set(info["episode"]) == {"r", "l", "t"} and info["episode"]["l"] == 4
    assert isinstance(info[EPISODE_INFO]["coverage"], float)
    assert "accuracy" in info[EPISODE_INFO]
    env.close()


def test_parallel_env_last_info_and_run_episode_use_the_key():
    from cogmap_env.agents import run_episode

    env = cogmap_env.parallel_env(world="paper_single", n_robots=1, max_cycles=3)
    result = run_episode(env, make_policy("random"), seed=0)
    assert result.metrics["steps"] == 3 and "accuracy" in result.metrics
    env.reset(seed=0)
    for _ in range(3):
        *_, infos = env.step({"robot_0": np.zeros(2, np.float32)})
    assert "episode" not in infos["robot_0"] and infos["robot_0"][EPISODE_INFO]["steps"] == 3


# ------------------------------------------------------------------ ground truth on gym ids
@pytest.mark.parametrize(
    "env_id, n", [("cogmap_env/CogMap-v0", 1), ("cogmap_env/CogMapTeam-v0", 2)]
)
def test_ground_truth_helpers_on_gymnasium_ids(env_id, n):
    kwargs = {} if n == 1 else {"n_robots": n}
    env = gymnasium.make(env_id, max_cycles=10, **kwargs)
    env.reset(seed=0)
    base = env.unwrapped
    assert base.robot_poses().shape == (n, 3)
    assert len(base.robot_maps()) == n
    assert base.merged_map().shape == base.multi.merged_map().shape
    assert base.episode_metrics()["steps"] == 0
    env.close()


# ------------------------------------------------------------------ core without extras
def test_paper_agent_and_demo_run_without_the_extras(tmp_path):
    code = (
        "import sys\n"
        "for m in ('matplotlib', 'imageio', 'pygame', 'torch', 'stable_baselines3'):\n"
        "    sys.modules[m] = None\n"
        "from cogmap_env.cli import main\n"
        f"main(['demo', '--steps', '40', '--frame-every', '20', '--out', {str(tmp_path)!r}])\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert "coverage" in out.stdout
    for name in ("merged_map.png", "episode.gif", "metrics.json"):
        assert (tmp_path / name).stat().st_size > 0


def test_point_in_polygon_matches_matplotlib():
    path = pytest.importorskip("matplotlib.path")
    from cogmap_env.mapping.corners import points_in_polygon

    rng = np.random.default_rng(0)
    for _ in range(50):
        n = int(rng.integers(3, 9))
        angles = np.sort(rng.uniform(0, 2 * np.pi, n))
        radii = rng.uniform(0.5, 2.0, n)
        poly = np.c_[radii * np.cos(angles), radii * np.sin(angles)]
        points = rng.uniform(-2.5, 2.5, (300, 2))
        expected = path.Path(poly).contains_points(points)
        np.testing.assert_array_equal(points_in_polygon(poly, points), expected)
    assert not points_in_polygon(np.zeros((2, 2)), [[0.0, 0.0]]).any()


# ------------------------------------------------------------------ policy options
def test_every_policys_options_are_reachable():
    assert make_policy("frontier", coordinate=True).coordinate is True
    frontier = make_policy("frontier?coordinate=1&replan_every=5")
    assert frontier.coordinate and frontier.config.replan_every == 5
    paper = make_policy("paper?share_maps=start_poses&follow_cruise_speed=none")
    assert paper.config.share_maps == "start_poses" and paper.config.follow_cruise_speed is None
    assert make_policy("paper", follow_speed=0.6).config.follow_speed == 0.6
    wall = make_policy("wall?side=left&distance=0.7")
    assert wall.act({"robot_0": np.full(21, 5.0, np.float32)})["robot_0"].shape == (2,)
    assert parse_policy_spec("frontier?coordinate=1") == ("frontier", {"coordinate": "1"})
    assert "coordinate" in policy_options("frontier") and "share_maps" in policy_options("paper")
    assert policy_label("frontier?coordinate=1") == "frontier_coordinate_1"
    assert "?" not in policy_label("ppo:runs/x/policy.zip?sample=1")


@pytest.mark.parametrize(
    "spec, message",
    [
        ("fronteir", "unknown policy 'fronteir'"),
        ("frontier?coordinate=2", "coordinate='2' must be 0 or 1"),
        ("frontier?bogus=1", "unknown option 'bogus'"),
        ("random?speed=1", "random: unknown option 'speed'; options: none"),
        ("paper?stuck_steps=1.5", "stuck_steps='1.5' must be int"),
        ("wall?side=up", "side must be 'left' or 'right'"),
        ("frontier?coordinate", "use key=value"),
    ],
)
def test_bad_policy_options_are_named(spec, message):
    with pytest.raises(ValueError, match=message.replace("?", r"\?")):
        make_policy(spec)
