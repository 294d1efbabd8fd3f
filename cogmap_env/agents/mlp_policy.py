"""A policy network run in NumPy from the safe MLP format: no torch, no pickle.

Policies trained outside stable-baselines3 (RLlib's PPO, `cogmap_env.harness.rllib_training`)
are exported to this format: ``policy.json`` (settings) and ``policy.npz`` (one weight matrix
and bias per layer, read with ``np.load(allow_pickle=False)``). The network maps the env's
vector observation (21 floats) through dense layers to the action distribution's inputs; the
first ``action_dim`` outputs are the Gaussian's mean, which the policy sends, clipped to the
action space [-1, 1] (the clip RLlib's action unsquashing applies too). Settings::

    {"format": "cogmap-mlp-policy", "version": 1, "obs_dim": 21, "action_dim": 2,
     "activations": ["tanh", "tanh", "linear"], "action_repeat": 4, "source": "..."}

with arrays ``w0, b0, w1, b1, ...`` (``w_k`` of shape (out, in), as torch stores it). The
agent spec is ``"rllib:DIR"`` (``DIR/policy.json``) or ``"rllib:path/to/policy.json"``.
"""

from __future__ import annotations

import io
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from cogmap_env import safe_io
from cogmap_env.agents.base import HeldActions

FORMAT = "cogmap-mlp-policy"
VERSION = 1
SPEC_PREFIX = "rllib:"
MAX_SETTINGS_BYTES = 1024 * 1024
MAX_WEIGHTS_BYTES = 256 * 1024 * 1024
MAX_LAYERS = 16
MAX_LAYER_WIDTH = 4096
MAX_ACTION_REPEAT = 1000

#: Element-wise activations a settings file may name.
ACTIVATIONS: dict[str, Callable[[np.ndarray], np.ndarray]] = {
    "linear": lambda x: x,
    "tanh": np.tanh,
    "relu": lambda x: np.maximum(x, 0.0),
    "elu": lambda x: np.where(x > 0.0, x, np.expm1(np.minimum(x, 0.0))),
    "silu": lambda x: x / (1.0 + np.exp(-x)),
    "leakyrelu": lambda x: np.where(x > 0.0, x, 0.01 * x),
}


class MLPPolicyError(ValueError):
    """A policy file that is not a valid MLP policy (the message names the file and field)."""


def _settings_path(path: str | Path) -> Path:
    p = Path(path)
    return p / "policy.json" if p.is_dir() else p


def check_network(settings: Any, weights: dict[str, np.ndarray], src: str) -> dict[str, Any]:
    """The validated settings of an MLP policy, after checking its arrays against them.

    Raises `MLPPolicyError` naming the field for a wrong format, count, shape or value.
    """
    if not isinstance(settings, dict) or settings.get("format") != FORMAT:
        raise MLPPolicyError(f"{src}: not a {FORMAT!r} settings file (field 'format')")
    if settings.get("version") != VERSION:
        raise MLPPolicyError(f"{src}: unsupported version {settings.get('version')!r}")
    out: dict[str, Any] = {}
    for key, high in (("obs_dim", MAX_LAYER_WIDTH), ("action_dim", 64)):
        value = settings.get(key)
        if not isinstance(value, int) or isinstance(value, bool) or not 1 <= value <= high:
            raise MLPPolicyError(f"{src}: field {key!r} must be an integer in [1, {high}]")
        out[key] = value
    repeat = settings.get("action_repeat", 1)
    if not isinstance(repeat, int) or isinstance(repeat, bool):
        raise MLPPolicyError(f"{src}: field 'action_repeat' must be an integer")
    if not 1 <= repeat <= MAX_ACTION_REPEAT:
        raise MLPPolicyError(f"{src}: field 'action_repeat' must be in [1, {MAX_ACTION_REPEAT}]")
    out["action_repeat"] = repeat
    acts = settings.get("activations")
    if not isinstance(acts, list) or not 1 <= len(acts) <= MAX_LAYERS:
        raise MLPPolicyError(f"{src}: field 'activations' must list 1-{MAX_LAYERS} names")
    for name in acts:
        if name not in ACTIVATIONS:
            raise MLPPolicyError(
                f"{src}: unknown activation {name!r} in 'activations'; known: {list(ACTIVATIONS)}"
            )
    out["activations"] = list(acts)
    expected = {f"{kind}{k}" for k in range(len(acts)) for kind in ("w", "b")}
    if set(weights) != expected:
        raise MLPPolicyError(
            f"{src}: arrays {sorted(weights)} do not match the {len(acts)} layers "
            f"(expected {sorted(expected)})"
        )
    width = out["obs_dim"]
    for k in range(len(acts)):
        w, b = weights[f"w{k}"], weights[f"b{k}"]
        if w.ndim != 2 or w.shape[1] != width or not 1 <= w.shape[0] <= MAX_LAYER_WIDTH:
            raise MLPPolicyError(f"{src}: w{k} has shape {w.shape}, expected (n, {width})")
        if b.shape != (w.shape[0],):
            raise MLPPolicyError(f"{src}: b{k} has shape {b.shape}, expected ({w.shape[0]},)")
        for name, arr in ((f"w{k}", w), (f"b{k}", b)):
            if arr.dtype.kind != "f" or not np.all(np.isfinite(arr)):
                raise MLPPolicyError(f"{src}: {name} must hold finite floats")
        width = w.shape[0]
    if width < out["action_dim"]:
        raise MLPPolicyError(
            f"{src}: the last layer has {width} outputs, fewer than action_dim {out['action_dim']}"
        )
    out["source"] = str(settings.get("source", ""))[:200]
    return out


class MLPPolicy:
    """A team policy: one dense network shared by every robot, run in NumPy.

    Args:
        weights: ``[(w0, b0), (w1, b1), ...]``, ``w_k`` of shape (out, in).
        activations: one name of `ACTIVATIONS` per layer.
        action_dim: the first outputs that are the action's mean.
        action_repeat: env steps each action is held for (as in training).
    """

    obs_mode = "vector"

    def __init__(
        self,
        weights: list[tuple[np.ndarray, np.ndarray]],
        activations: list[str],
        action_dim: int = 2,
        action_repeat: int = 1,
    ) -> None:
        self.layers = [(np.asarray(w, np.float64), np.asarray(b, np.float64)) for w, b in weights]
        self.activations = [ACTIVATIONS[a] for a in activations]
        self.activation_names = list(activations)
        self.action_dim = int(action_dim)
        self._hold = HeldActions(action_repeat)

    @property
    def action_repeat(self) -> int:
        """Env steps each action is held for."""
        return self._hold.repeat

    @classmethod
    def load(cls, path: str | Path) -> MLPPolicy:
        """The policy in ``policy.json`` + ``policy.npz`` (or a folder holding them)."""
        settings_file = _settings_path(path)
        weights_file = settings_file.with_suffix(".npz")
        for f in (settings_file, weights_file):
            if not f.is_file():
                raise FileNotFoundError(f"MLP policy file {f} does not exist")
        raw = safe_io.read_limited(settings_file, MAX_SETTINGS_BYTES, MLPPolicyError, "settings")
        text = safe_io.decode_text(raw, MLPPolicyError, "settings")
        try:
            settings = json.loads(text)
        except json.JSONDecodeError as exc:
            raise MLPPolicyError(f"{settings_file}: not JSON ({exc})") from exc
        data = safe_io.read_limited(weights_file, MAX_WEIGHTS_BYTES, MLPPolicyError, "weights")
        try:
            with np.load(io.BytesIO(data), allow_pickle=False) as npz:
                arrays = {k: npz[k] for k in npz.files}
        except (ValueError, OSError) as exc:
            raise MLPPolicyError(f"{weights_file}: not a plain-array .npz ({exc})") from exc
        s = check_network(settings, arrays, str(settings_file))
        n = len(s["activations"])
        layers = [(arrays[f"w{k}"], arrays[f"b{k}"]) for k in range(n)]
        return cls(layers, s["activations"], s["action_dim"], s["action_repeat"])

    def save(self, path: str | Path, source: str = "") -> Path:
        """Write ``policy.json`` + ``policy.npz`` into folder `path`; return the JSON's path."""
        folder = Path(path)
        folder.mkdir(parents=True, exist_ok=True)
        settings = {
            "format": FORMAT,
            "version": VERSION,
            "obs_dim": int(self.layers[0][0].shape[1]),
            "action_dim": self.action_dim,
            "activations": self.activation_names,
            "action_repeat": self.action_repeat,
            "source": source,
        }
        arrays: dict[str, np.ndarray] = {}
        for k, (w, b) in enumerate(self.layers):
            arrays[f"w{k}"], arrays[f"b{k}"] = w.astype(np.float32), b.astype(np.float32)
        check_network(settings, arrays, str(folder))
        np.savez(folder / "policy.npz", **arrays)
        (folder / "policy.json").write_text(json.dumps(settings, indent=1) + "\n")
        return folder / "policy.json"

    def forward(self, batch: np.ndarray) -> np.ndarray:
        """The network's outputs (B, out) for observations `batch` (B, obs_dim)."""
        x = np.asarray(batch, np.float64)
        for (w, b), act in zip(self.layers, self.activations):
            x = act(x @ w.T + b)
        return x

    def reset(self, seed: int | None = None) -> None:
        """Start an episode (the policy is deterministic; `seed` is unused)."""
        self._hold.reset()

    def act(
        self, observations: dict[str, np.ndarray], infos: dict[str, dict] | None = None
    ) -> dict[str, np.ndarray]:
        """One action (2,) float32 in [-1, 1] per agent in `observations`: the mean action."""
        if not observations:
            return {}
        return self._hold.act(observations, self._mean_actions)

    def _mean_actions(self, observations: dict[str, Any]) -> dict[str, np.ndarray]:
        """The network's mean actions, clipped to [-1, 1], for every agent in `observations`."""
        agents = list(observations)
        first = observations[agents[0]]
        if isinstance(first, dict):
            raise ValueError("an MLP policy reads the vector observation: use obs_mode='vector'")
        batch = np.stack([np.asarray(observations[a], np.float64) for a in agents])
        if batch.shape[1] != self.layers[0][0].shape[1]:
            raise ValueError(
                f"MLP policy expects {self.layers[0][0].shape[1]} observation values, "
                f"got {batch.shape[1]}"
            )
        actions = np.clip(self.forward(batch)[:, : self.action_dim], -1.0, 1.0)
        return {a: actions[i].astype(np.float32) for i, a in enumerate(agents)}

    def maps(self) -> dict[str, Any]:
        """{}: the network keeps no maps."""
        return {}


def load_policy_spec(spec: str) -> MLPPolicy:
    """The policy of an agent spec ``"rllib:DIR"`` or ``"rllib:path/policy.json"``."""
    path = spec[len(SPEC_PREFIX) :] if isinstance(spec, str) else ""
    if not isinstance(spec, str) or not spec.startswith(SPEC_PREFIX) or not path:
        raise ValueError(f"an RLlib agent spec is 'rllib:DIR' (DIR/policy.json), got {spec!r:.80}")
    return MLPPolicy.load(path)
