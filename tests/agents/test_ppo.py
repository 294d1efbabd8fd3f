"""PPO baseline: SB3 vec env fixes (truncation bootstrapping, seeding), training, PPOPolicy."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
pytest.importorskip("supersuit")

import supersuit
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback

import cogmap_env
from cogmap_env.agents import make_policy
from cogmap_env.agents.ppo import PPOPolicy, load_policy_spec
from cogmap_env.agents.shield import Shield
from cogmap_env.harness import training as train_ppo
from cogmap_env.harness.sb3_vec_env import (
    EPISODE_INFO,
    SuperSuitFix,
    WorldFamilyEnv,
    make_sb3_vec_env,
)

WORLD = "paper_two_robots"
ROOT = Path(__file__).resolve().parents[2]


def _tiny_args(out: Path, *extra: str) -> list[str]:
    return [
        "--out", str(out), "--worlds", WORLD, "--n-envs", "1", "--max-cycles", "24",
        "--n-steps", "32", "--batch-size", "32", "--n-epochs", "2", "--net-arch", "32,32",
        "--total-timesteps", "256", "--checkpoint-freq", "128", "--no-progress", "--quiet",
        *extra,
    ]  # fmt: skip


def _train(argv: list[str]) -> Path:
    return train_ppo.train(train_ppo.parse_args(argv))


def _zeros(env) -> np.ndarray:
    return np.zeros((env.num_envs, 2), dtype=np.float32)


# ------------------------------------------------------------------ vec env fixes
@pytest.mark.parametrize("subprocesses", [False, True])
def test_truncation_is_flagged_with_terminal_observation(subprocesses):
    env = make_sb3_vec_env(
        2, [WORLD], subprocesses, n_robots=2, max_cycles=5, random_starts=True, sonar="ideal"
    )
    try:
        assert env.num_envs == 4
        env.seed(1)
        env.reset()
        for _ in range(4):
            obs, _, dones, infos = env.step(_zeros(env))
            assert not dones.any()
            assert all("TimeLimit.truncated" not in i for i in infos)
        last_obs = obs
        obs, _, dones, infos = env.step(_zeros(env))
        assert dones.all()
        for i, info in enumerate(infos):
            assert info["TimeLimit.truncated"] is True
            terminal = info["terminal_observation"]
            assert terminal.shape == (21,) and terminal.dtype == np.float32
            # the robot stood still: its terminal observation is its own, not the reset one
            np.testing.assert_allclose(terminal[:16], last_obs[i, :16], atol=1e-3)
            assert not np.allclose(obs[i, :16], terminal[:16], atol=1e-3)
            assert isinstance(info[EPISODE_INFO]["coverage"], float)
            assert "episode" not in info
        obs, _, dones, _ = env.step(_zeros(env))
        assert not dones.any()
    finally:
        env.close()


def test_termination_is_not_flagged_as_truncation():
    env = make_sb3_vec_env(1, [WORLD], n_robots=2, max_cycles=50, coverage_goal=0.01)
    try:
        env.seed(0)
        env.reset()
        turn = np.tile(np.array([0.0, 1.0], np.float32), (env.num_envs, 1))
        for _ in range(20):  # robots turning in place sweep their beams over the floor
            _, _, dones, infos = env.step(turn)
            if dones.any():
                break
        assert dones.all()
        assert [i["TimeLimit.truncated"] for i in infos] == [False, False]
    finally:
        env.close()


class _RecordRewards(BaseCallback):
    """Keeps the env's raw rewards and dones of each step and the rollout buffer's rewards."""

    def __init__(self) -> None:
        super().__init__()
        self.raw: list[np.ndarray] = []
        self.dones: list[np.ndarray] = []
        self.buffer: np.ndarray | None = None

    def _on_step(self) -> bool:
        self.raw.append(self.locals["rewards"].copy())
        self.dones.append(self.locals["dones"].copy())
        return True

    def _on_rollout_end(self) -> None:
        if self.buffer is None:
            self.buffer = self.model.rollout_buffer.rewards.copy()


def test_ppo_bootstraps_truncations():
    env = make_sb3_vec_env(1, [WORLD], n_robots=2, max_cycles=6, random_starts=True)
    try:
        model = PPO("MlpPolicy", env, n_steps=12, batch_size=12, n_epochs=1, seed=0, device="cpu")
        rec = _RecordRewards()
        model.learn(12, callback=rec)
    finally:
        env.close()
    raw, dones, buffer = np.array(rec.raw), np.array(rec.dones), rec.buffer
    assert dones[5].all() and dones[11].all() and dones.sum() == 4
    np.testing.assert_allclose(buffer[~dones], raw[~dones], rtol=1e-6)
    # at each truncation SB3 added gamma * V(terminal observation)
    assert np.all(np.abs(buffer[dones] - raw[dones]) > 1e-6)


def test_copies_get_distinct_seeds_in_subprocesses():
    env = make_sb3_vec_env(3, [WORLD], subprocesses=True, n_robots=1, random_starts=True)
    try:
        env.seed(5)
        obs = env.reset()
    finally:
        env.close()
    assert len({tuple(np.round(o, 4)) for o in obs}) == 3


def test_several_copies_per_process_are_refused():
    par = WorldFamilyEnv([WORLD], n_robots=2)
    venv = supersuit.concat_vec_envs_v1(
        supersuit.pettingzoo_env_to_vec_env_v1(par), 4, num_cpus=2, base_class="stable_baselines3"
    )
    try:
        with pytest.raises(ValueError, match="overlapping"):
            SuperSuitFix(venv, n_agents=2)
    finally:
        venv.close()


def test_world_family_env_draws_worlds_from_the_reset_seed():
    env = WorldFamilyEnv(["generated:rooms", "generated:maze"], n_robots=2, max_cycles=10)
    drawn = []
    for seed in range(6):
        env.reset(seed=seed)
        drawn.append((env.env.world_spec, env.env.world.bounds, env.env.start_poses.tobytes()))
    again = WorldFamilyEnv(["generated:rooms", "generated:maze"], n_robots=2, max_cycles=10)
    for seed in range(6):
        again.reset(seed=seed)
        key = (again.env.world_spec, again.env.world.bounds, again.env.start_poses.tobytes())
        assert key == drawn[seed]
    assert {d[0] for d in drawn} == {"generated:rooms", "generated:maze"}


# ------------------------------------------------------------------ training and policy
def _parameters(path: Path) -> dict[str, np.ndarray]:
    model = PPO.load(path, device="cpu")
    return {k: v.detach().numpy().copy() for k, v in model.policy.state_dict().items()}


def test_same_seed_gives_identical_training(tmp_path):
    runs = {
        "a": _tiny_args(tmp_path / "a", "--seed", "3"),
        "b": _tiny_args(tmp_path / "b", "--seed", "3"),
        "c": _tiny_args(tmp_path / "c", "--seed", "4"),
    }
    params = {
        name: _parameters(train_ppo.train(train_ppo.parse_args(a))) for name, a in runs.items()
    }
    for key, value in params["a"].items():
        np.testing.assert_array_equal(value, params["b"][key])
    assert any(not np.array_equal(v, params["c"][k]) for k, v in params["a"].items())


def test_subprocess_copies_train_like_in_process_copies(tmp_path):
    extra = ("--n-envs", "2", "--seed", "1")
    inproc = train_ppo.train(
        train_ppo.parse_args(_tiny_args(tmp_path / "i", *extra, "--no-subprocesses"))
    )
    procs = train_ppo.train(
        train_ppo.parse_args(_tiny_args(tmp_path / "p", *extra, "--subprocesses"))
    )
    a, b = _parameters(inproc), _parameters(procs)
    for key in a:
        np.testing.assert_array_equal(a[key], b[key])


def test_smoke_train_save_reload_act(tmp_path):
    argv = _tiny_args(tmp_path, "--worlds", "generated:rooms,generated:obstacles")
    for option, value in [
        ("--total-timesteps", "1536"),
        ("--max-cycles", "100"),
        ("--n-steps", "128"),
        ("--batch-size", "128"),
        ("--n-envs", "2"),
        ("--checkpoint-freq", "512"),
    ]:
        argv[argv.index(option) + 1] = value
    path = _train(argv)
    assert path == tmp_path / "policy.zip" and path.is_file()
    assert sorted(p.name for p in (tmp_path / "checkpoints").iterdir())[0].startswith("ppo_")
    assert any((tmp_path / "tb").rglob("events.out.tfevents.*"))
    speed = json.loads((tmp_path / "config.json").read_text())["speed"]
    assert speed["decisions"] == 1536 and speed["cpu_seconds"] > 0
    assert 0 < speed["env_seconds"] < speed["seconds"]  # the batched env times itself
    assert 0 < speed["env_share_of_wall"] < 1 and 0 < speed["env_share_of_cpu"] < 1

    from cogmap_env.harness.evaluation import evaluate  # the harness evaluates the saved policy

    rows = evaluate(
        [f"ppo:{path}"],
        "quick",
        episodes=1,
        max_cycles=20,
        workers=1,
        out_dir=tmp_path / "eval",
        progress=False,
    )
    assert len(rows) == 2 and all(r["steps"] == 20 for r in rows)
    assert (tmp_path / "eval" / "results.csv").is_file()

    for policy in (
        PPOPolicy.load(path),
        load_policy_spec(f"ppo:{path}"),
        make_policy(f"ppo:{path}"),
    ):
        env = cogmap_env.parallel_env(
            world="generated:maze", world_seed=2, n_robots=2, max_cycles=5
        )
        obs, _ = env.reset(seed=0)
        policy.reset(seed=0)
        first = policy.act(obs)
        assert policy.maps() == {}
        while env.agents:
            actions = policy.act(obs)
            assert set(actions) == set(env.agents)
            assert all(a.shape == (2,) and np.all(np.abs(a) <= 1.0) for a in actions.values())
            obs, *_ = env.step(actions)
        env.reset(seed=0)
        obs, _ = env.reset(seed=0)
        for agent in first:  # deterministic by default
            np.testing.assert_array_equal(policy.act(obs)[agent], first[agent])


def test_shielded_training_is_saved_with_the_policy(tmp_path):
    path = _train(_tiny_args(tmp_path, "--shield"))
    checkpoint = sorted((tmp_path / "checkpoints").iterdir())[0]
    assert PPOPolicy.load(path).shield is not None
    assert load_policy_spec(f"ppo:{checkpoint}").shield is not None
    plain = load_policy_spec(f"ppo:{path}?shield=0&sample=1")
    assert plain.shield is None and not plain.deterministic
    with pytest.raises(ValueError, match="bad PPO spec setting 'shield=yes'"):
        load_policy_spec(f"ppo:{path}?shield=yes")

    shielded, raw, shield = PPOPolicy.load(path), PPOPolicy.load(path, shield=False), Shield()
    env = cogmap_env.parallel_env(world="paper_single", n_robots=1, max_cycles=30)
    changed = 0
    for heading in (-np.pi / 2, np.pi / 2):  # 5 cm from the south wall, facing it or not
        obs, _ = env.reset(seed=0, options={"start_poses": [[1.0, 0.3, heading]]})
        shielded.reset(seed=0)
        shield.reset()
        while env.agents:  # the shielded policy acts as the shield over the raw network
            actions, wanted = shielded.act(obs), raw.act(obs)
            expected = shield.filter(obs, wanted)
            np.testing.assert_array_equal(actions["robot_0"], expected["robot_0"])
            changed += not np.array_equal(expected["robot_0"], wanted["robot_0"])
            obs, *_ = env.step(actions)
    assert changed > 0


def test_map_observation_policy_trains_and_evaluates(tmp_path):
    path = _train(_tiny_args(tmp_path, "--obs-mode", "dict"))
    policy = PPOPolicy.load(path)
    assert policy.obs_mode == "dict"
    from cogmap_env.agents.ppo_features import MapAndVector

    assert isinstance(policy.model.policy.features_extractor, MapAndVector)

    from cogmap_env.harness.evaluation import evaluate  # the harness builds a dict-observation env

    rows = evaluate(
        [f"ppo:{path}"], "quick", episodes=1, max_cycles=10, workers=1,
        out_dir=tmp_path / "eval", progress=False,
    )  # fmt: skip
    assert [r["steps"] for r in rows] == [10, 10]

    env = cogmap_env.parallel_env(world=WORLD, n_robots=2, max_cycles=5, obs_mode="dict")
    obs, _ = env.reset(seed=0)
    policy.model.policy.set_training_mode(False)
    value = {k: np.stack([obs[a][k] for a in obs]) for k in obs["robot_0"]}
    blank = dict(value, map=np.full_like(value["map"], 127))  # all unknown
    feats = [
        policy.model.policy.extract_features(policy.model.policy.obs_to_tensor(v)[0])
        for v in (value, blank)
    ]
    assert not np.allclose(feats[0].detach().numpy(), feats[1].detach().numpy())

    with pytest.raises(ValueError, match="obs_mode='dict'"):
        vector_env = cogmap_env.parallel_env(world=WORLD, n_robots=2, max_cycles=5)
        policy.act(vector_env.reset(seed=0)[0])


def test_action_repeat_is_trained_saved_and_held(tmp_path):
    path = _train(_tiny_args(tmp_path, "--action-repeat", "3"))
    policy = PPOPolicy.load(path)
    assert policy.action_repeat == 3
    calls = []
    network = policy._network
    policy._network = lambda obs: calls.append(1) or network(obs)
    env = cogmap_env.parallel_env(world=WORLD, n_robots=2, max_cycles=7)
    obs, _ = env.reset(seed=0)
    policy.reset(seed=0)
    actions = []
    while env.agents:
        actions.append(policy.act(obs))
        obs, *_ = env.step(actions[-1])
    assert len(calls) == 3  # steps 0, 3 and 6 of 7
    for k in (1, 2, 4, 5):
        start = k - k % 3
        for a in actions[k]:
            np.testing.assert_array_equal(actions[k][a], actions[start][a])


def test_cli_entry_point_trains(tmp_path):
    from cogmap_env.harness.training import main

    assert main(_tiny_args(tmp_path, "--total-timesteps", "64")) == 0
    assert (tmp_path / "policy.zip").is_file()


def test_training_stops_at_exactly_the_decisions_asked_for(tmp_path, capsys):
    from cogmap_env.harness.cli import main as cli_main

    # 1 copy x 2 robots, rollouts of 32 x 2 = 64 decisions: 100 is not a whole rollout
    with pytest.raises(SystemExit) as done:
        cli_main(["train", *_tiny_args(tmp_path, "--total-timesteps", "100")])
    assert done.value.code == 0
    speed = json.loads((tmp_path / "config.json").read_text())["speed"]
    assert speed["decisions"] == 100 and speed["robot_steps"] == 100
    assert "saved" in capsys.readouterr().out
    repeat = tmp_path / "r"
    train_ppo.main(_tiny_args(repeat, "--total-timesteps", "101", "--action-repeat", "2"))
    speed = json.loads((repeat / "config.json").read_text())["speed"]
    assert speed["decisions"] == 102 and speed["robot_steps"] == 204  # whole vector steps
    out = capsys.readouterr().out.splitlines()[-1]
    assert "102 decisions = 204 robot steps (action repeat 2)" in out


def test_progress_bar_ends_at_the_total(tmp_path, capsys):
    args = [a for a in _tiny_args(tmp_path, "--total-timesteps", "100") if a != "--no-progress"]
    train_ppo.main(args)
    err = capsys.readouterr().err
    assert "100/100" in err and "101/100" not in err


def test_bad_training_input_is_one_line_and_status_2(tmp_path, capsys):
    for extra in (
        ("--worlds", "nowhere"),
        ("--env-kwarg", "sonar"),
        ("--env-kwarg", "sonar=bogus"),
        ("--total-timesteps", "0"),
        ("--net-arch", "a,b"),
    ):
        try:
            status = train_ppo.main(_tiny_args(tmp_path, *extra))
        except SystemExit as exc:
            status = exc.code
        err = capsys.readouterr().err.strip()
        assert status == 2 and len(err.splitlines()) == 1 and "error" in err, (extra, err)
    assert not (tmp_path / "policy.zip").exists()


def test_baselines_script_is_a_thin_wrapper_over_the_package():
    script = ROOT / "baselines" / "train_ppo.py"
    out = subprocess.run(
        [sys.executable, str(script), "--help"], capture_output=True, text=True, check=True
    )
    assert "decisions" in out.stdout and "--total-timesteps" in out.stdout
    source = (ROOT / "cogmap_env" / "harness" / "training.py").read_text()
    assert "baselines/" not in source and "parents[1]" not in source  # works from a wheel


def test_bad_specs_and_paths(tmp_path):
    with pytest.raises(ValueError, match="ppo:PATH"):
        load_policy_spec("ppo:")
    with pytest.raises(ValueError, match="ppo:PATH"):
        load_policy_spec("frontier")
    with pytest.raises(FileNotFoundError, match="no PPO policy"):
        PPOPolicy.load(tmp_path / "missing.zip")


def test_missing_train_extra_is_explained(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "stable_baselines3", None)
    (tmp_path / "p.zip").write_bytes(b"")
    with pytest.raises(ImportError, match=r"pip install cogmap-env\[train\]"):
        PPOPolicy.load(tmp_path / "p.zip")


def test_agent_module_imports_no_torch():
    code = "import sys, cogmap_env.agents.ppo; print('torch' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
