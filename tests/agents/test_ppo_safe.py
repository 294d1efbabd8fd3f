"""Loading a PPO policy never unpickles: the safe format, SB3 zips read as plain tensors,
crafted and junk files refused (issue 22, defect 2)."""

from __future__ import annotations

import base64
import io
import json
import os
import pickle
import zipfile
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

import torch
from stable_baselines3 import PPO

import cogmap_env
from cogmap_env.agents import make_policy, run_episode
from cogmap_env.agents.ppo import REPEAT_ATTRIBUTE, SHIELD_ATTRIBUTE, PPOPolicy
from cogmap_env.agents.ppo_features import MapAndVector, ScaledObservation
from cogmap_env.agents.ppo_format import (
    PolicyFileError,
    PolicyNotFoundError,
    convert_zip,
    load_any,
    save_policy,
)
from cogmap_env.gym_env import CogMapGymEnv


class Payload:
    """Unpickling this writes a marker file: what a crafted policy file would do."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (Path.write_text, (self.marker, "code ran"))


def _model(obs_mode: str = "vector", **attrs) -> PPO:
    env = CogMapGymEnv(world="paper_single", max_cycles=5, obs_mode=obs_mode, map_size=32)
    dict_obs = obs_mode == "dict"
    model = PPO(
        "MultiInputPolicy" if dict_obs else "MlpPolicy",
        env,
        n_steps=8,
        batch_size=8,
        seed=0,
        device="cpu",
        policy_kwargs={
            "net_arch": [16, 8],
            "features_extractor_class": MapAndVector if dict_obs else ScaledObservation,
        },
    )
    with torch.no_grad():  # distinct, non-trivial weights
        for p in model.policy.parameters():
            p.add_(torch.randn_like(p) * 0.3)
    for key, value in attrs.items():
        setattr(model, key, value)
    return model


def _observations(obs_mode: str = "vector") -> dict:
    env = cogmap_env.parallel_env(
        world="paper_two_robots", n_robots=2, obs_mode=obs_mode, map_size=32, max_cycles=5
    )
    obs, _ = env.reset(seed=0)
    for _ in range(3):
        obs, *_ = env.step({a: [0.5, 0.3] for a in env.agents})
    return obs


def _expected(model: PPO, obs: dict) -> dict:
    agents = list(obs)
    first = obs[agents[0]]
    if isinstance(first, dict):
        batch = {k: np.stack([obs[a][k] for a in agents]) for k in first}
    else:
        batch = np.stack([obs[a] for a in agents])
    actions, _ = model.policy.predict(batch, deterministic=True)
    return {a: np.clip(actions[i], -1, 1) for i, a in enumerate(agents)}


@pytest.fixture(scope="module")
def vector_model() -> PPO:
    return _model(**{SHIELD_ATTRIBUTE: True, REPEAT_ATTRIBUTE: 3})


@pytest.mark.parametrize("obs_mode", ["vector", "dict"])
def test_safe_format_round_trip_acts_like_the_model(tmp_path, obs_mode):
    model = _model(obs_mode)
    path = save_policy(model, tmp_path / "policy")
    assert path == tmp_path / "policy.json" and (tmp_path / "policy.npz").is_file()
    settings = json.loads(path.read_text())
    assert settings["obs_mode"] == obs_mode and settings["net_arch"]["pi"] == [16, 8]
    obs = _observations(obs_mode)
    expected = _expected(model, obs)
    for spec in (f"ppo:{path}", f"ppo:{tmp_path / 'policy'}", f"ppo:{tmp_path / 'policy.npz'}"):
        policy = make_policy(spec)
        assert policy.obs_mode == obs_mode
        actions = policy.act(obs)
        for agent in obs:
            np.testing.assert_allclose(actions[agent], expected[agent], rtol=1e-6, atol=1e-7)


def test_sb3_zip_is_read_without_unpickling(tmp_path, vector_model):
    zip_path = tmp_path / "policy.zip"
    vector_model.save(zip_path)
    policy = PPOPolicy.load(zip_path)
    assert policy.shield is not None and policy.action_repeat == 3  # from data's plain JSON
    obs = _observations()
    raw = PPOPolicy.load(zip_path, shield=False)
    expected = _expected(vector_model, obs)
    for agent, action in raw.act(obs).items():
        np.testing.assert_allclose(action, expected[agent], rtol=1e-6, atol=1e-7)
    out = convert_zip(zip_path, tmp_path / "converted")
    converted = PPOPolicy.load(out, shield=False)
    assert converted.action_repeat == 3 and PPOPolicy.load(out).shield is not None
    for agent, action in converted.act(obs).items():
        np.testing.assert_allclose(action, expected[agent], rtol=1e-6, atol=1e-7)


def _rewrite_zip(src: Path, dst: Path, replace: dict[str, bytes | None]) -> Path:
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            if item.filename in replace:
                if replace[item.filename] is not None:
                    zout.writestr(item.filename, replace[item.filename])
            else:
                zout.writestr(item, zin.read(item.filename))
        for name, data in replace.items():
            if name not in zin.namelist() and data is not None:
                zout.writestr(name, data)
    return dst


def test_crafted_zip_runs_no_code(tmp_path, vector_model):
    good = tmp_path / "good.zip"
    vector_model.save(good)
    marker = tmp_path / "marker.txt"
    evil = base64.b64encode(pickle.dumps(Payload(marker))).decode()
    with zipfile.ZipFile(good) as z:
        data = json.loads(z.read("data"))
    for key in ("observation_space", "action_space", "policy_class", "lr_schedule"):
        data[key] = {":type:": "<class 'x'>", ":serialized:": evil}
    crafted = _rewrite_zip(good, tmp_path / "crafted.zip", {"data": json.dumps(data).encode()})

    for load in (
        lambda: PPOPolicy.load(crafted),
        lambda: make_policy(f"ppo:{crafted}"),
        lambda: convert_zip(crafted, tmp_path / "c2"),
    ):
        load()
        assert not marker.exists()
    # the payload is real: SB3's own loader runs it (what cogmap never calls)
    with pytest.raises(Exception):  # noqa: B017 - whatever SB3 makes of the payload's result
        PPO.load(crafted, device="cpu")
    assert marker.exists()


def test_pickle_in_policy_pth_is_refused(tmp_path, vector_model):
    good = tmp_path / "good.zip"
    vector_model.save(good)
    marker = tmp_path / "marker.txt"
    buffer = io.BytesIO()
    state = dict(vector_model.policy.state_dict())
    state["extra"] = Payload(marker)
    torch.save(state, buffer)
    crafted = _rewrite_zip(good, tmp_path / "pth.zip", {"policy.pth": buffer.getvalue()})
    with pytest.raises(PolicyFileError, match="not plain tensors"):
        PPOPolicy.load(crafted)
    assert not marker.exists()


def test_junk_zips_and_files_are_refused_with_clear_errors(tmp_path, vector_model):
    good = tmp_path / "good.zip"
    vector_model.save(good)
    with zipfile.ZipFile(good) as z:
        data = z.read("data")
    cases = {
        "notzip.zip": (b"hello", "not a zip"),
        "nodata.zip": (_rewrite_zip(good, tmp_path / "a.zip", {"data": None}), "no 'data'"),
        "badjson.zip": (_rewrite_zip(good, tmp_path / "b.zip", {"data": b"{"}), "not valid JSON"),
        "nopth.zip": (_rewrite_zip(good, tmp_path / "c.zip", {"policy.pth": None}), "policy.pth"),
        "junkpth.zip": (
            _rewrite_zip(good, tmp_path / "d.zip", {"policy.pth": b"junk"}),
            "not plain tensors",
        ),
        "list.zip": (_rewrite_zip(good, tmp_path / "e.zip", {"data": b"[1]"}), "JSON object"),
        "shield.zip": (
            _rewrite_zip(
                good,
                tmp_path / "f.zip",
                {"data": data.replace(b'"cogmap_shield": true', b'"cogmap_shield": "yes"')},
            ),
            "'shield'",
        ),
        "empty.zip": (b"", "not a zip"),
    }
    for name, (content, message) in cases.items():
        path = tmp_path / name
        if isinstance(content, Path):
            content.rename(path)
        else:
            path.write_bytes(content)
        with pytest.raises(PolicyFileError, match=message):
            PPOPolicy.load(path)
    with pytest.raises(PolicyNotFoundError, match="no PPO policy"):
        make_policy(f"ppo:{tmp_path / 'absent.json'}")
    os.mkfifo(tmp_path / "fifo.json")  # would block a plain open() forever
    with pytest.raises(PolicyFileError, match="not a regular file"):
        load_any(tmp_path / "fifo.json")
    (tmp_path / "dir.zip").mkdir()
    with pytest.raises(PolicyFileError, match="not a regular file"):
        make_policy(f"ppo:{tmp_path / 'dir.zip'}")


def test_bad_safe_format_files_are_refused(tmp_path):
    model = _model()
    path = save_policy(model, tmp_path / "p")
    settings = json.loads(path.read_text())
    weights = dict(np.load(tmp_path / "p.npz"))

    def write(name: str, s: dict | str, w: dict | None = None) -> Path:
        (tmp_path / f"{name}.json").write_text(s if isinstance(s, str) else json.dumps(s))
        with open(tmp_path / f"{name}.npz", "wb") as f:
            np.savez(f, **(weights if w is None else w))
        return tmp_path / f"{name}.json"

    bad_settings = {
        "activation": ("os.system", "'activation'"),
        "net_arch": ({"pi": [10**9], "vf": [8]}, "net_arch.pi"),
        "action_repeat": (0, "'action_repeat'"),
        "obs_mode": ("image", "'obs_mode'"),
        "format": ("pickle", "'format'"),
        "vector_low": ([float("nan")] * 21, "'vector_low'"),
        "shield": ("yes", "'shield'"),
    }
    for key, (value, message) in bad_settings.items():
        with pytest.raises(PolicyFileError, match=message):
            PPOPolicy.load(write(f"s_{key}", {**settings, key: value}))
    with pytest.raises(PolicyFileError, match="unknown setting"):
        PPOPolicy.load(write("extra", {**settings, "policy_class": "x"}))
    with pytest.raises(PolicyFileError, match="nested deeper"):
        PPOPolicy.load(write("deep", "[" * 5000 + "]" * 5000))
    with pytest.raises(PolicyFileError, match="do not fit"):
        PPOPolicy.load(write("missing", settings, {k: v for k, v in list(weights.items())[1:]}))
    with pytest.raises(PolicyFileError, match="need"):
        PPOPolicy.load(write("shape", {**settings, "net_arch": {"pi": [16, 9], "vf": [16, 8]}}))
    nan = {k: np.full_like(v, np.nan) if v.dtype.kind == "f" else v for k, v in weights.items()}
    with pytest.raises(PolicyFileError, match="NaN"):
        PPOPolicy.load(write("nan", settings, nan))
    objects = dict(weights, log_std=np.array([Payload(tmp_path / "m")], dtype=object))
    (tmp_path / "obj.json").write_text(json.dumps(settings))
    np.savez(tmp_path / "obj.npz", **objects)  # an object array: only loadable by unpickling
    with pytest.raises(PolicyFileError, match="not a valid .npz"):
        PPOPolicy.load(tmp_path / "obj.json")
    assert not (tmp_path / "m").exists()


def test_the_shipped_explorer_loads_safely_and_drives():
    """``ppo:bundled`` (cogmap_env/data/ppo_explorer.*) is the README's PPO row: it loads from
    the safe format and moves both robots on a world it was not trained on."""
    from cogmap_env.agents.ppo import bundled_policy_path

    assert bundled_policy_path().is_file() and bundled_policy_path().with_suffix(".npz").is_file()
    policy = make_policy("ppo:bundled")
    assert policy.action_repeat == 4 and policy.obs_mode == "vector"
    env = cogmap_env.parallel_env(world="paper_two_robots", n_robots=2, max_cycles=200)
    result = run_episode(env, policy, seed=0)
    assert result.metrics["distance"] > 2.0
