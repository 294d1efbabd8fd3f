"""RLlib multi-agent PPO on a local Ray instance: training changes the shared policy, the env's
metrics reach RLlib's results, and the exported policy is RLlib's actor (`ray` extra)."""

from __future__ import annotations

import numpy as np
import pytest

ray = pytest.importorskip("ray")
pytest.importorskip("ray.rllib")
torch = pytest.importorskip("torch")

from cogmap_env.agents import make_policy, run_episode  # noqa: E402
from cogmap_env.harness import rllib_training  # noqa: E402

ARGS = [
    "--iterations", "2", "--num-env-runners", "1", "--num-cpus", "2",
    "--train-batch-size", "256", "--minibatch-size", "64", "--num-epochs", "2",
    "--max-cycles", "160", "--worlds", "generated:rooms,paper_two_robots", "--quiet",
]  # fmt: skip


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """A short RLlib run: (results, initial export, final export folder)."""
    from ray.tune.registry import register_env

    out = tmp_path_factory.mktemp("rllib")
    args = rllib_training.parse_args([*ARGS, "--out", str(out)])
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        register_env(rllib_training.ENV_NAME, rllib_training.make_rllib_env)
        algo = rllib_training.build_config(args).build_algo()
        module = algo.get_module(rllib_training.POLICY_ID)
        rllib_training.export_policy(module, out / "initial", 4, "initial")
        results = [algo.train() for _ in range(args.iterations)]
        module = algo.get_module(rllib_training.POLICY_ID)
        rllib_training.export_policy(module, out / "final", 4, "final")
        obs = np.random.default_rng(0).uniform(0, 5, (8, 21)).astype(np.float32)
        with torch.no_grad():
            dist = module.forward_inference({"obs": torch.from_numpy(obs)})["action_dist_inputs"]
        algo.stop()
    finally:
        ray.shutdown()
    return results, out, obs, dist.numpy()


@pytest.mark.slow
def test_training_changes_the_policy_and_reports_the_env_metrics(trained):
    results, out, _, _ = trained
    before = make_policy(f"rllib:{out / 'initial'}")
    after = make_policy(f"rllib:{out / 'final'}")
    changed = [not np.allclose(w0, w1) for (w0, _), (w1, _) in zip(before.layers, after.layers)]
    assert all(changed)
    runners = results[-1]["env_runners"]
    assert 0.0 <= runners["cogmap/coverage"] <= 1.0
    assert 0.0 <= runners["cogmap/obstacle_recall"] <= 1.0
    assert runners["cogmap/distance"] > 0.0
    assert rllib_training.decisions_of(results[-1]) >= 2 * 256


@pytest.mark.slow
def test_exported_policy_is_the_modules_mean_action(trained):
    _, out, obs, dist = trained
    policy = make_policy(f"rllib:{out / 'final'}")
    np.testing.assert_allclose(policy.forward(obs)[:, :2], dist[:, :2], atol=1e-4)
    import cogmap_env

    env = cogmap_env.parallel_env(world="paper_two_robots", n_robots=2, max_cycles=40)
    result = run_episode(env, policy, seed=0)
    assert result.steps == 40


def test_bad_options_are_one_line_errors(capsys):
    assert rllib_training.main(["--iterations", "0"]) == 2
    assert "--iterations" in capsys.readouterr().err
    assert rllib_training.main(["--env-kwarg", "nokey"]) == 2


@pytest.mark.slow
def test_env_runners_step_the_vector_env(tmp_path):
    """`--vector-envs 3`: each env runner steps one CogMapVectorEnv (one robot per world);
    the run checkpoints, exports and reports the env's metrics."""
    import json

    argv = [*ARGS[: ARGS.index("--worlds")], "--vector-envs", "3", "--out", str(tmp_path)]
    assert rllib_training.main(argv) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["decisions"] >= 2 * 256
    assert "coverage" in summary["history"][-1]
    assert (tmp_path / "checkpoint").is_dir()
    policy = make_policy(f"rllib:{tmp_path}")
    assert policy.action_repeat == 4
