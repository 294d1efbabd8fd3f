"""The safe MLP policy format (exported RLlib policies): round trip, refusals, evaluation."""

from __future__ import annotations

import json

import numpy as np
import pytest

import cogmap_env
from cogmap_env.agents import make_policy, run_episode
from cogmap_env.agents.mlp_policy import MLPPolicy, MLPPolicyError


def _policy(seed: int = 0, repeat: int = 1) -> MLPPolicy:
    rng = np.random.default_rng(seed)
    shapes = [(16, 21), (16, 16), (4, 16)]
    layers = [(rng.normal(0, 0.5, s), rng.normal(0, 0.1, s[0])) for s in shapes]
    return MLPPolicy(layers, ["tanh", "tanh", "linear"], action_dim=2, action_repeat=repeat)


def test_round_trip_gives_the_same_actions(tmp_path):
    policy = _policy()
    path = policy.save(tmp_path / "p")
    loaded = make_policy(f"rllib:{tmp_path / 'p'}")
    obs = {
        f"robot_{i}": np.random.default_rng(i).uniform(0, 5, 21).astype(np.float32) for i in (0, 1)
    }
    a, b = policy.act(obs), loaded.act(obs)
    for agent in obs:
        np.testing.assert_allclose(a[agent], b[agent], atol=1e-6)
        assert a[agent].dtype == np.float32 and np.all(np.abs(a[agent]) <= 1.0)
    assert json.loads(path.read_text())["format"] == "cogmap-mlp-policy"


def test_action_is_the_clipped_mean_and_held_for_the_repeat():
    policy = _policy(repeat=3)
    rng = np.random.default_rng(5)
    first = {"robot_0": rng.uniform(0, 5, 21)}
    expected = np.clip(policy.forward(first["robot_0"][None])[0, :2], -1, 1)
    np.testing.assert_allclose(policy.act(first)["robot_0"], expected, atol=1e-6)
    other = {"robot_0": rng.uniform(0, 5, 21)}
    np.testing.assert_allclose(policy.act(other)["robot_0"], expected, atol=1e-6)
    np.testing.assert_allclose(policy.act(other)["robot_0"], expected, atol=1e-6)
    fresh = np.clip(policy.forward(other["robot_0"][None])[0, :2], -1, 1)
    np.testing.assert_allclose(policy.act(other)["robot_0"], fresh, atol=1e-6)


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda s, a: s.update(format="other"), "format"),
        (lambda s, a: s.update(activations=["tanh", "tanh", "exec"]), "activation"),
        (lambda s, a: s.update(obs_dim=20), "shape"),
        (lambda s, a: s.update(action_repeat=0), "action_repeat"),
        (lambda s, a: a.pop("b2"), "do not match"),
        (lambda s, a: a.update(w0=np.full((16, 21), np.nan, np.float32)), "finite"),
    ],
)
def test_bad_files_are_refused_naming_the_field(tmp_path, edit, message):
    _policy().save(tmp_path)
    settings = json.loads((tmp_path / "policy.json").read_text())
    with np.load(tmp_path / "policy.npz") as npz:
        arrays = {k: npz[k] for k in npz.files}
    edit(settings, arrays)
    (tmp_path / "policy.json").write_text(json.dumps(settings))
    np.savez(tmp_path / "policy.npz", **arrays)
    with pytest.raises(MLPPolicyError, match=message):
        MLPPolicy.load(tmp_path)


def test_a_pickled_array_is_refused(tmp_path):
    _policy().save(tmp_path)
    with np.load(tmp_path / "policy.npz") as npz:
        arrays = {k: npz[k] for k in npz.files}
    arrays["w0"] = np.array([object()], dtype=object)
    np.savez(tmp_path / "policy.npz", **arrays)
    with pytest.raises(MLPPolicyError, match="plain-array"):
        MLPPolicy.load(tmp_path)


def test_missing_files_name_the_path(tmp_path):
    with pytest.raises(FileNotFoundError, match="policy.json"):
        make_policy(f"rllib:{tmp_path}")


def test_an_episode_runs_and_the_policy_drives():
    env = cogmap_env.parallel_env(world="paper_two_robots", n_robots=2, max_cycles=60)
    result = run_episode(env, _policy(seed=3), seed=1)
    assert result.metrics["distance"] > 0.1
