"""The shipped neural sonar model: trained on env data, better than the cone model on
worlds it never saw, loadable without pickles, reproducible, and pluggable into the env."""

from __future__ import annotations

from importlib import resources

import numpy as np
import pytest

import cogmap_env
from cogmap_env.agents.random_walk import RandomWalk
from cogmap_env.harness.sensor_data import CELLS, generate_samples
from cogmap_env.mapping import CognitiveMap
from cogmap_env.mapping.sensor_models import cone_model
from cogmap_env.mapping.sensor_network import (
    SensorNetwork,
    cross_entropy,
    load_default,
    roc_auc,
    train,
)
from cogmap_env.metric.network_model import network_sensor_model


@pytest.fixture(scope="module")
def held_out():
    # world seeds drawn from 123456 never match the training run's (seed 0) worlds
    return generate_samples(["generated:obstacles", "generated:rooms"], 600, seed=123456)


def test_shipped_network_beats_cone_model_on_unseen_worlds(held_out):
    x, y = held_out
    assert 0.4 < y.mean() < 0.6 and len(y) > 2000  # balanced
    net = load_default()
    p_net, p_cone = net.predict(x), cone_model(*x.T.astype(np.float64))
    assert cross_entropy(p_net, y) < cross_entropy(p_cone, y) - 0.05
    assert roc_auc(p_net, y) > roc_auc(p_cone, y)


def test_weights_load_without_pickle():
    ref = resources.files("cogmap_env") / "data" / "sensor_network.npz"
    with resources.as_file(ref) as path, np.load(path, allow_pickle=False) as z:
        assert set(z.files) == {"w1", "b1", "w2", "b2", "low", "high"}
        assert all(z[k].dtype == np.float64 for k in z.files)
        w1 = z["w1"]
    net = load_default()
    assert np.array_equal(net.w1, w1) and w1.shape[1] == 4
    assert max(np.abs(net.w1).max(), np.abs(net.w2).max()) <= 1.75


def test_samples_exclude_the_body_and_are_deterministic():
    assert len(CELLS) == 14 * 14 - 16  # the central 4 x 4 cells lie under the robot
    a = generate_samples(["paper_single"], 60, seed=3)
    b = generate_samples(["paper_single"], 60, seed=3)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    assert a[0].dtype == np.float32 and a[1].dtype == np.uint8


def test_training_is_reproducible_from_seed(held_out, tmp_path):
    x, y = held_out[0][:3000], held_out[1][:3000]
    a = train(x, y, hidden=4, epochs=2, seed=5)
    b = train(x, y, hidden=4, epochs=2, seed=5)
    assert np.array_equal(a.w1, b.w1) and np.array_equal(a.w2, b.w2) and a.b2 == b.b2
    a.save(tmp_path / "net.npz")
    assert np.array_equal(SensorNetwork.load(tmp_path / "net.npz").predict(x), a.predict(x))


def test_env_runs_with_the_network_and_coverage_grows():
    env = cogmap_env.parallel_env(
        world="paper_single", n_robots=1, max_cycles=200, sensor_model=network_sensor_model()
    )
    obs, infos = env.reset(seed=0)
    policy = RandomWalk()
    policy.reset(0)
    cmap = CognitiveMap(sensor_model=load_default())
    known = []
    for step in range(150):
        obs, _, _, _, infos = env.step(policy.act(obs, infos))
        cmap.update(obs["robot_0"][:16], obs["robot_0"][16:19])
        if step % 50 == 49:
            known.append(int((env.unwrapped.merged_map().labels() >= 0).sum()))
    env.close()
    assert known[0] > 0 and known[-1] > known[0]
    assert cmap.grid.probabilities().std() > 0.05  # the local grid learned something
