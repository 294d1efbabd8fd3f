"""The newcomer's path (issue 18): wrappers, extras, policy options, ground truth, CLI."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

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
        "from cogmap_env.harness.cli import main\n"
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
        ("wall?side=up", "side must be 'left', 'right' or 'alternate', got 'up'"),
        ("frontier?coordinate", "use key=value"),
    ],
)
def test_bad_policy_options_are_named(spec, message):
    with pytest.raises(ValueError, match=message.replace("?", r"\?")):
        make_policy(spec)


# ------------------------------------------------------------------ cogmap eval and the CLI
def _cli(*argv: str) -> int:
    from cogmap_env.harness.cli import main

    try:
        main(list(argv))
    except SystemExit as exc:
        return int(exc.code or 0)
    return 0


@pytest.mark.parametrize(
    "argv, message",
    [
        (["eval", "--policy", "random,ppo:missing.zip"], "policy 'ppo:missing.zip'"),
        (["eval", "--policy", "random,fronteir"], "unknown policy 'fronteir'"),
        (["eval", "--policy", "frontier?coordinate=yes"], "must be 0 or 1"),
        (["eval", "--suite", "everything"], "invalid choice: 'everything'"),
        (["eval", "--episodes", "0"], "must be >= 1"),
        (["eval", "--world", "nowhere"], "unknown world 'nowhere'"),
        (["eval", "--robots", "2"], "--robots goes with --world"),
        (["demo", "--world", "plan.png"], "bitmap:plan.png?resolution="),
        (["demo", "--policy", "paper?bogus=1"], "unknown option 'bogus'"),
        (["render", "--robots", "x"], "'x' is not a whole number"),
        (["worlds", "nowhere"], "unknown world 'nowhere'"),
    ],
)
def test_bad_cli_input_is_one_line_and_status_2(tmp_path, capsys, argv, message):
    status = _cli(*argv, *(["--out", str(tmp_path / "out")] if argv[0] == "eval" else []))
    err = capsys.readouterr().err.strip()
    assert status == 2
    assert len(err.splitlines()) == 1 and message in err, err
    assert not (tmp_path / "out" / "results.csv").exists()  # nothing ran


def test_eval_prints_its_plan_and_leaves_columns_past_the_episode_empty(tmp_path, capsys):
    out = tmp_path / "eval"
    argv = ["eval", "--policy", "random,frontier?coordinate=1", "--world", "paper_single"]
    argv += ["--robots", "1,2", "--episodes", "1", "--steps", "30", "--workers", "1"]
    assert _cli(*argv, "--out", str(out)) == 0
    captured = capsys.readouterr()
    assert "2 policies x 2 scenarios" in captured.err and "= 4 episodes of 30 steps" in captured.err
    import csv

    with open(out / "results.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 4
    assert all(r["coverage_at_500"] == "" and r["coverage_at_3000"] == "" for r in rows)
    table = (out / "results.md").read_text()
    assert "| random | 1 | 1 | - | - | - |" in table
    names = sorted(p.name for p in out.iterdir())
    assert "merged_map_frontier_coordinate_1.png" in names and not any("?" in n for n in names)
    wrote = captured.out.strip().splitlines()[-1]
    assert wrote.startswith("wrote ") and all(Path(p).exists() for p in wrote[6:].split(", "))


def test_eval_without_matplotlib_does_not_claim_a_plot(tmp_path):
    code = (
        "import sys\nsys.modules['matplotlib'] = None\n"
        "from cogmap_env.harness.cli import main\n"
        f"main(['eval', '--policy', 'random', '--suite', 'quick', '--episodes', '1', "
        f"'--steps', '5', '--workers', '1', '--out', {str(tmp_path)!r}])\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert "coverage.png" not in out.stdout and not (tmp_path / "coverage.png").exists()
    assert "no coverage.png" in out.stderr


def test_interrupted_eval_keeps_finished_episodes(tmp_path):
    import signal
    import time

    out = tmp_path / "eval"
    argv = ["eval", "--policy", "random", "--suite", "quick", "--episodes", "200"]
    argv += ["--steps", "50", "--workers", "1", "--out", str(out)]
    # a shell's background job starts with SIGINT ignored, which the child would inherit
    code = "import signal\nsignal.signal(signal.SIGINT, signal.default_int_handler)\n"
    code += f"from cogmap_env.harness.cli import main\nmain({argv!r})\n"
    proc = subprocess.Popen([sys.executable, "-c", code], stderr=subprocess.PIPE, text=True)
    csv_path = out / "results.csv"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        if csv_path.exists() and len(csv_path.read_text().splitlines()) >= 4:
            break
        time.sleep(0.2)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    lines = csv_path.read_text().splitlines()
    assert lines[0].startswith("policy,world") and 4 <= len(lines) < 401
    assert "| random |" in (out / "results.md").read_text()
    assert "interrupted" in err


def test_cli_help_lists_suites_policies_and_defaults(capsys):
    from cogmap_env.harness.cli import build_parser

    assert _cli("eval", "--help") == 0
    text = " ".join(capsys.readouterr().out.split())
    for word in ("generated", "quick", "frontier[?coordinate=1", "ppo:PATH", "default: 3000"):
        assert word in text, word
    demo = " ".join(
        build_parser()._subparsers._group_actions[0].choices["demo"].format_help().split()
    )
    assert "default: paper_two_robots" in demo and "episode length" in demo


# ------------------------------------------------------------------ worlds
def test_image_worlds_and_user_world_labels(tmp_path):
    from PIL import Image

    from cogmap_env.worlds.catalog import describe_worlds
    from cogmap_env.worlds.world import WorldError

    img = np.full((40, 60), 255, dtype=np.uint8)
    img[15:25, 25:35] = 0
    Image.fromarray(img).save(tmp_path / "plan.png")
    with pytest.raises(WorldError, match="World.from_bitmap"):
        cogmap_env.parallel_env(world=str(tmp_path / "plan.png"))
    env = cogmap_env.parallel_env(world=f"bitmap:{tmp_path / 'plan.png'}?resolution=0.1")
    assert env.world.size == pytest.approx((6.0, 4.0))
    with pytest.raises(WorldError, match="resolution=M"):
        cogmap_env.load_world(f"bitmap:{tmp_path / 'plan.png'}")
    (tmp_path / "box.yaml").write_text("name: box\nbounds: [0, 0, 10, 8]\n")
    rows = describe_worlds([str(tmp_path / "box.yaml"), "generated:maze"])
    assert rows[0]["description"] == "world file (name 'box')"
    assert rows[1]["description"].startswith("generated family")


# ------------------------------------------------------------------ human window
def test_human_window_keeps_to_its_frame_rate_and_obeys_close(monkeypatch):
    import time

    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    pygame = pytest.importorskip("pygame")
    from cogmap_env.rendering import HumanWindow

    window = HumanWindow((64, 48), fps=20)
    frame = np.zeros((48, 64, 3), dtype=np.uint8)
    start = time.perf_counter()
    for _ in range(6):
        window.show(frame)
    assert time.perf_counter() - start >= 5 / 20 - 0.02  # 5 intervals of 50 ms at least
    pygame.event.post(pygame.event.Event(pygame.QUIT))
    window.show(frame)
    assert window.closed
    window.show(frame)  # dropped, no error


# ------------------------------------------------------------------ compile notice
def test_compile_notice_only_when_a_kernel_compiles(tmp_path):
    from cogmap_env.compiling import NOTICE

    code = (
        "import numpy as np, cogmap_env\n"
        "from cogmap_env.env import _add_distance\n"
        "_add_distance(np.zeros(1), np.zeros((1, 3)), np.ones((1, 3)))\n"
    )
    env = {**__import__("os").environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    runs = [
        subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
        for _ in range(2)
    ]
    assert all(r.returncode == 0 for r in runs), runs[0].stderr
    assert runs[0].stderr.count(NOTICE) == 1  # cold cache: one line
    assert NOTICE not in runs[1].stderr  # warm cache: silent


# ------------------------------------------------------------------ small things
def test_rewards_carry_no_float_noise():
    from cogmap_env.metric.rewards import RewardConfig

    assert RewardConfig(time=0.0).rewards([1.7e-18, 0.0], [0, 0]) == [0.0, 0.0]
    own = RewardConfig(time=0.0, shared=False).rewards([0.1 + 0.2 - 0.3, 0.01], [0, 0])
    assert own == [0.0, 0.01] and str(own[0]) == "0.0"
    assert RewardConfig().rewards([0.02, 0.01], [1, 0]) == [-0.48, -0.48]


def test_docs_the_code_cites_ship_with_the_repository():
    root = Path(__file__).resolve().parents[1]
    design = (root / "docs" / "DESIGN.md").read_text()
    assert "## 2. Robot: Pioneer 2DX" in design and "## 5. The paper's stack" in design
    readme = (root / "README.md").read_text()
    assert "../shared" not in readme and "docs/DESIGN.md" in readme
    assert "issue 2" not in (root / "benchmarks" / "throughput.py").read_text()


def test_env_docstring_documents_every_argument():
    import inspect

    doc = inspect.getdoc(cogmap_env.CogMapEnv)
    for name in inspect.signature(cogmap_env.CogMapEnv.__init__).parameters:
        if name != "self":
            assert f"\n    {name}:" in "\n" + doc.split("Args:", 1)[1], name


def test_coordinated_policies_get_the_start_poses_they_read():
    from cogmap_env.agents import needs_start_poses
    from cogmap_env.harness.evaluation import Job, Scenario, run_job

    assert needs_start_poses(make_policy("frontier?coordinate=1"))
    assert needs_start_poses(make_policy("paper?share_maps=start_poses"))
    assert not any(needs_start_poses(make_policy(n)) for n in ("frontier", "paper", "random"))
    row, _, _ = run_job(Job("frontier?coordinate=1", Scenario("paper_two_robots", 2), 0, 20))
    assert row["steps"] == 20 and row["policy"] == "frontier?coordinate=1"


def test_training_module_runs_as_a_script():
    """`python -m cogmap_env.harness.training` is `cogmap train` (bad input: one line, 2)."""
    proc = subprocess.run(
        [sys.executable, "-m", "cogmap_env.harness.training", "--total-timesteps", "0"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2
    assert "--total-timesteps" in proc.stderr
