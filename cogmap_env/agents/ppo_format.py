"""The safe PPO policy format: network weights (.npz) plus settings (.json), never a pickle.

A policy saved as ``policy.json`` + ``policy.npz`` (same stem) is loaded by building a fresh
stable-baselines3 ``ActorCriticPolicy`` from the JSON settings and copying the arrays of the
``.npz`` into it (``np.load(allow_pickle=False)``): reading it runs no code from the file.

Settings (``policy.json``)::

    {"format": "cogmap-ppo-policy", "version": 1,
     "obs_mode": "vector" | "dict", "vector_low": [...], "vector_high": [...],
     "map_size": 64, "map_features": 128, "pool": 4,          # dict mode only
     "action_dim": 2, "net_arch": {"pi": [128, 128], "vf": [128, 128]},
     "activation": "tanh", "share_features_extractor": true,
     "shield": false, "action_repeat": 1}

A stable-baselines3 ``.zip`` (``model.save``) is read without unpickling too: only its
``policy.pth`` (through ``torch.load(weights_only=True)``, which refuses any object but
tensors) and the plain JSON values of its ``data`` file; the settings come from the weights'
shapes. SB3's ``PPO.load`` is never called: it unpickles parts of ``data``, which can run
code. A zip that needs a pickle to be understood is refused with `PolicyFileError`.

`save_policy(model, path)` writes the safe format (``baselines/train_ppo.py`` does, next
to ``policy.zip``); `convert_zip(zip_path)` turns an SB3 zip into it
(``python -m cogmap_env.agents.ppo_format IN.zip [OUT]``).
"""

from __future__ import annotations

import io
import json
import math
import re
import sys
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from cogmap_env import safe_io

#: Model attributes (saved in the .zip by SB3) set by ``train_ppo.py --shield`` and
#: ``--action-repeat``.
SHIELD_ATTRIBUTE = "cogmap_shield"
REPEAT_ATTRIBUTE = "cogmap_action_repeat"
_INSTALL_HINT = "PPO policies need stable-baselines3 and torch: pip install cogmap-env[train]"

FORMAT = "cogmap-ppo-policy"
VERSION = 1
#: Largest settings JSON, SB3 ``data`` member and weights file read (bytes).
MAX_SETTINGS_BYTES = 1024 * 1024
MAX_WEIGHTS_BYTES = 256 * 1024 * 1024
#: Largest hidden layer, number of layers and observation vector of a policy network.
MAX_LAYER_WIDTH = 4096
MAX_LAYERS = 16
MAX_VECTOR = 4096
MAX_MAP_SIZE = 512
#: Longest action repeat a policy may ask for (env steps).
MAX_ACTION_REPEAT = 1000
#: Activations a settings file may name: lower-case name -> torch.nn class name.
ACTIVATIONS = {
    "tanh": "Tanh",
    "relu": "ReLU",
    "elu": "ELU",
    "leakyrelu": "LeakyReLU",
    "silu": "SiLU",
    "gelu": "GELU",
    "sigmoid": "Sigmoid",
}
_SETTINGS_KEYS = {
    "format",
    "version",
    "obs_mode",
    "vector_low",
    "vector_high",
    "map_size",
    "map_features",
    "pool",
    "action_dim",
    "net_arch",
    "activation",
    "share_features_extractor",
    "shield",
    "action_repeat",
}


class PolicyFileError(ValueError):
    """A policy file is malformed, unsafe (needs unpickling) or does not fit its settings."""


class PolicyNotFoundError(PolicyFileError, FileNotFoundError):
    """No policy file at the given path."""


# ---------------------------------------------------------------------- settings
def _int(settings: dict, key: str, low: int, high: int, src: str) -> int:
    value = settings.get(key)
    if not isinstance(value, int) or isinstance(value, bool) or not low <= value <= high:
        raise PolicyFileError(
            f"{src}: '{key}' must be an integer in [{low}, {high}], got {value!r:.40}"
        )
    return value


def _layers(value: Any, key: str, src: str) -> list[int]:
    if not isinstance(value, list) or len(value) > MAX_LAYERS:
        raise PolicyFileError(f"{src}: '{key}' must be a list of at most {MAX_LAYERS} widths")
    for width in value:
        ok = isinstance(width, int) and not isinstance(width, bool)
        if not ok or not 1 <= width <= MAX_LAYER_WIDTH:
            raise PolicyFileError(
                f"{src}: '{key}' widths must be integers in [1, {MAX_LAYER_WIDTH}], got {width!r}"
            )
    return list(value)


def check_settings(settings: Any, src: str) -> dict[str, Any]:
    """Validated settings (see the module docstring); PolicyFileError naming the field."""
    if not isinstance(settings, dict):
        raise PolicyFileError(f"{src}: settings must be a JSON object")
    unknown = set(settings) - _SETTINGS_KEYS
    if unknown:
        raise PolicyFileError(f"{src}: unknown setting(s) {sorted(map(str, unknown))}")
    if settings.get("format") != FORMAT or settings.get("version") != VERSION:
        raise PolicyFileError(
            f"{src}: 'format'/'version' must be {FORMAT!r} / {VERSION}, got "
            f"{settings.get('format')!r:.40} / {settings.get('version')!r:.20}"
        )
    out: dict[str, Any] = {"format": FORMAT, "version": VERSION}
    mode = settings.get("obs_mode")
    if mode not in ("vector", "dict"):
        raise PolicyFileError(f"{src}: 'obs_mode' must be 'vector' or 'dict', got {mode!r:.40}")
    out["obs_mode"] = mode
    bounds = []
    for key in ("vector_low", "vector_high"):
        value = settings.get(key)
        if not isinstance(value, list) or not 1 <= len(value) <= MAX_VECTOR:
            raise PolicyFileError(f"{src}: '{key}' must be a list of 1 to {MAX_VECTOR} numbers")
        if not all(
            isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
            for v in value
        ):
            raise PolicyFileError(f"{src}: '{key}' must hold finite numbers")
        bounds.append(np.asarray(value, dtype=np.float32))
    if bounds[0].shape != bounds[1].shape or not np.all(bounds[0] < bounds[1]):
        raise PolicyFileError(f"{src}: 'vector_low' must be below 'vector_high', same length")
    out["vector_low"], out["vector_high"] = settings["vector_low"], settings["vector_high"]
    if mode == "dict":
        out["map_size"] = _int(settings, "map_size", 4, MAX_MAP_SIZE, src)
        out["map_features"] = _int(settings, "map_features", 1, MAX_LAYER_WIDTH, src)
        out["pool"] = _int(settings, "pool", 1, out["map_size"], src)
    out["action_dim"] = _int(settings, "action_dim", 2, 2, src)
    arch = settings.get("net_arch")
    if not isinstance(arch, dict) or set(arch) != {"pi", "vf"}:
        raise PolicyFileError(f"{src}: 'net_arch' must be {{'pi': [...], 'vf': [...]}}")
    out["net_arch"] = {k: _layers(arch[k], f"net_arch.{k}", src) for k in ("pi", "vf")}
    act = settings.get("activation")
    if not isinstance(act, str) or act not in ACTIVATIONS:
        raise PolicyFileError(
            f"{src}: 'activation' must be one of {sorted(ACTIVATIONS)}, got {act!r:.40}"
        )
    out["activation"] = act
    for key in ("share_features_extractor", "shield"):
        if not isinstance(settings.get(key), bool):
            raise PolicyFileError(f"{src}: '{key}' must be true or false")
        out[key] = settings[key]
    out["action_repeat"] = _int(settings, "action_repeat", 1, MAX_ACTION_REPEAT, src)
    return out


# ---------------------------------------------------------------------- building
def _import_sb3() -> Any:
    try:
        import stable_baselines3  # noqa: F401 - first, so a missing package is reported
        import torch
        from stable_baselines3.common import policies
    except ImportError as exc:
        raise ImportError(_INSTALL_HINT) from exc
    return torch, policies


def build_network(settings: dict[str, Any], weights: dict[str, np.ndarray], src: str) -> Any:
    """A fresh SB3 actor-critic policy (eval mode, CPU) built from validated `settings`,
    its parameters and buffers copied from `weights` (every key must match)."""
    torch, policies = _import_sb3()
    import gymnasium
    from gymnasium import spaces

    from cogmap_env.agents.ppo_features import MapAndVector, ScaledObservation

    low = np.asarray(settings["vector_low"], dtype=np.float32)
    high = np.asarray(settings["vector_high"], dtype=np.float32)
    vector = spaces.Box(low, high, dtype=np.float32)
    kwargs: dict[str, Any] = {
        "net_arch": dict(settings["net_arch"]),
        "activation_fn": getattr(torch.nn, ACTIVATIONS[settings["activation"]]),
        "share_features_extractor": settings["share_features_extractor"],
    }
    if settings["obs_mode"] == "dict":
        size = settings["map_size"]
        obs_space: gymnasium.Space = spaces.Dict(
            {"map": spaces.Box(0, 255, (1, size, size), np.uint8), "vector": vector}
        )
        cls = policies.MultiInputActorCriticPolicy
        kwargs["features_extractor_class"] = MapAndVector
        kwargs["features_extractor_kwargs"] = {
            "map_features": settings["map_features"],
            "pool": settings["pool"],
        }
    else:
        obs_space = vector
        cls = policies.ActorCriticPolicy
        kwargs["features_extractor_class"] = ScaledObservation
    action_space = spaces.Box(-1.0, 1.0, (settings["action_dim"],), np.float32)
    try:
        network = cls(obs_space, action_space, lambda _: 0.0, **kwargs)
    except (ValueError, RuntimeError, TypeError) as exc:
        raise PolicyFileError(f"{src}: the settings do not make a network: {exc}") from None
    expected = network.state_dict()
    if set(weights) != set(expected):
        missing, extra = sorted(set(expected) - set(weights)), sorted(set(weights) - set(expected))
        raise PolicyFileError(
            f"{src}: the weights do not fit the settings (missing {missing[:4]}, "
            f"unexpected {extra[:4]})"
        )
    tensors = {}
    for key, value in weights.items():
        shape = tuple(expected[key].shape)
        if value.shape != shape or value.dtype.kind not in "fiu":
            raise PolicyFileError(
                f"{src}: weight {key!r} has shape {value.shape} ({value.dtype}), the settings "
                f"need {shape}"
            )
        if value.dtype.kind == "f" and not np.all(np.isfinite(value)):
            raise PolicyFileError(f"{src}: weight {key!r} holds NaN or infinite values")
        tensors[key] = torch.as_tensor(np.array(value), dtype=expected[key].dtype)
    network.load_state_dict(tensors, strict=True)
    network.set_training_mode(False)
    return network


# ---------------------------------------------------------------------- safe format
def _read_json(path: Path, limit: int) -> Any:
    data = safe_io.read_limited(path, limit, PolicyFileError, "policy settings")
    text = safe_io.decode_text(data, PolicyFileError, f"policy settings {path}")
    return safe_io.parse_document(text, True, PolicyFileError, f"policy settings {path}")


def _npz_arrays(data: bytes, src: str) -> dict[str, np.ndarray]:
    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as npz:
            if len(npz.files) > 1000:
                raise PolicyFileError(f"{src}: more than 1000 arrays")
            return {key: npz[key] for key in npz.files}
    except PolicyFileError:
        raise
    except Exception as exc:
        raise PolicyFileError(f"{src}: not a valid .npz of arrays: {exc}") from None


def load_safe(path: str | Path) -> tuple[Any, dict[str, Any]]:
    """(network, settings) of a safe-format policy: ``path`` is its .json (or .npz, or the
    common stem). Nothing in the files is unpickled."""
    path = Path(path)
    stem = path.with_suffix("") if path.suffix in (".json", ".npz") else path
    settings_path, weights_path = stem.with_suffix(".json"), stem.with_suffix(".npz")
    if not settings_path.exists() and not weights_path.exists():
        raise PolicyNotFoundError(f"no PPO policy at {str(path)!r}")
    settings = check_settings(_read_json(settings_path, MAX_SETTINGS_BYTES), str(settings_path))
    data = safe_io.read_limited(weights_path, MAX_WEIGHTS_BYTES, PolicyFileError, "weights")
    weights = _npz_arrays(data, str(weights_path))
    return build_network(settings, weights, str(weights_path)), settings


def settings_of(network: Any, shield: bool, action_repeat: int) -> dict[str, Any]:
    """The safe-format settings of an SB3 actor-critic `network` trained by cogmap."""
    from cogmap_env.agents.ppo_features import MapAndVector, ScaledObservation

    space = network.observation_space
    dict_obs = hasattr(space, "spaces")
    vector = space["vector"] if dict_obs else space
    extractor = network.features_extractor_class
    if extractor is not (MapAndVector if dict_obs else ScaledObservation):
        raise PolicyFileError(f"features extractor {extractor.__name__} has no safe format")
    if getattr(network, "use_sde", False) or getattr(network, "squash_output", False):
        raise PolicyFileError("gSDE / squashed policies have no safe format")
    arch = network.net_arch
    arch = dict(arch) if isinstance(arch, dict) else {"pi": list(arch), "vf": list(arch)}
    out: dict[str, Any] = {
        "format": FORMAT,
        "version": VERSION,
        "obs_mode": "dict" if dict_obs else "vector",
        "vector_low": np.asarray(vector.low, dtype=np.float64).reshape(-1).tolist(),
        "vector_high": np.asarray(vector.high, dtype=np.float64).reshape(-1).tolist(),
        "action_dim": int(np.prod(network.action_space.shape)),
        "net_arch": {"pi": list(arch.get("pi", [])), "vf": list(arch.get("vf", []))},
        "activation": network.activation_fn.__name__.lower(),
        "share_features_extractor": bool(network.share_features_extractor),
        "shield": bool(shield),
        "action_repeat": int(action_repeat),
    }
    if dict_obs:
        kwargs = {"map_features": 128, "pool": 4, **network.features_extractor_kwargs}
        out.update(
            map_size=int(space["map"].shape[-1]),
            map_features=int(kwargs["map_features"]),
            pool=int(kwargs["pool"]),
        )
    return check_settings(out, "settings")


def save_policy(
    model: Any, path: str | Path, shield: bool | None = None, action_repeat: int | None = None
) -> Path:
    """Write `model` (an SB3 PPO, or its ``.policy``) as ``<stem>.json`` + ``<stem>.npz``;
    returns the .json path. `shield`/`action_repeat` default to the model's attributes
    set by ``train_ppo.py`` (`SHIELD_ATTRIBUTE`, `REPEAT_ATTRIBUTE`)."""
    network = getattr(model, "policy", model)
    if shield is None:
        shield = bool(getattr(model, SHIELD_ATTRIBUTE, False))
    if action_repeat is None:
        action_repeat = int(getattr(model, REPEAT_ATTRIBUTE, 1))
    settings = settings_of(network, shield, action_repeat)
    stem = Path(path)
    stem = stem.with_suffix("") if stem.suffix in (".json", ".npz", ".zip") else stem
    stem.parent.mkdir(parents=True, exist_ok=True)
    arrays = {k: v.detach().cpu().numpy() for k, v in network.state_dict().items()}
    with open(stem.with_suffix(".npz"), "wb") as f:
        np.savez(f, **arrays)
    stem.with_suffix(".json").write_text(json.dumps(settings, indent=1))
    return stem.with_suffix(".json")


# ---------------------------------------------------------------------- SB3 zip, no pickle
_ACTIVATION_RE = re.compile(r"torch\.nn\.modules\.activation\.(\w+)'")
_MAP_RE = re.compile(r"'map': Box\(0, 255, \(1, (\d+), (\d+)\), uint8\)")


def _member(z: zipfile.ZipFile, name: str, limit: int, src: str) -> bytes:
    try:
        info = z.getinfo(name)
    except KeyError:
        raise PolicyFileError(f"{src}: not an SB3 policy zip (no '{name}' in it)") from None
    if info.file_size > limit:
        raise PolicyFileError(f"{src}: '{name}' is {info.file_size} bytes, over {limit}")
    try:
        with z.open(info) as f:
            data = f.read(limit + 1)
    except (zipfile.BadZipFile, OSError, EOFError, RuntimeError, ValueError) as exc:
        raise PolicyFileError(f"{src}: cannot read '{name}': {exc}") from None
    if len(data) > limit:
        raise PolicyFileError(f"{src}: '{name}' is over {limit} bytes")
    return data


def _layer_widths(weights: dict[str, np.ndarray], prefix: str) -> list[int]:
    widths, i = [], 0
    while f"{prefix}.{i}.weight" in weights:
        widths.append(int(weights[f"{prefix}.{i}.weight"].shape[0]))
        i += 2  # Linear, activation, Linear, ...
    return widths


def read_zip(path: str | Path) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """(settings, weights) of an SB3 ``model.save`` zip, read without unpickling anything.

    The weights come from ``policy.pth`` through ``torch.load(weights_only=True)``; the
    settings from the weights' names and shapes, and from plain values of ``data`` (the
    cogmap shield and action repeat, net_arch and activation names). PolicyFileError for
    anything else (a junk zip, a pickle in ``policy.pth``, an unknown network).
    """
    torch, _ = _import_sb3()
    path = Path(path)
    src = str(path)
    raw = safe_io.read_limited(path, MAX_WEIGHTS_BYTES, PolicyFileError, "PPO policy")
    try:
        z = zipfile.ZipFile(io.BytesIO(raw))
    except (zipfile.BadZipFile, OSError, ValueError, EOFError) as exc:
        raise PolicyFileError(f"{src}: not a zip file: {exc}") from None
    with z:
        text = safe_io.decode_text(
            _member(z, "data", MAX_SETTINGS_BYTES, src), PolicyFileError, f"{src}: data"
        )
        meta = safe_io.parse_document(text, True, PolicyFileError, f"{src}: data")
        pth = _member(z, "policy.pth", MAX_WEIGHTS_BYTES, src)
    if not isinstance(meta, dict):
        raise PolicyFileError(f"{src}: 'data' must be a JSON object")
    try:
        state = torch.load(io.BytesIO(pth), map_location="cpu", weights_only=True)
    except Exception as exc:
        raise PolicyFileError(
            f"{src}: policy.pth is not plain tensors (refused, nothing unpickled): {exc}"
        ) from None
    if not isinstance(state, dict) or not all(
        isinstance(k, str) and isinstance(v, torch.Tensor) for k, v in state.items()
    ):
        raise PolicyFileError(f"{src}: policy.pth must be a state dict of tensors")
    try:
        weights = {k: v.detach().cpu().numpy() for k, v in state.items()}
    except (TypeError, RuntimeError) as exc:
        raise PolicyFileError(f"{src}: policy.pth holds tensors numpy cannot read: {exc}") from None
    if meta.get("use_sde") not in (None, False):
        raise PolicyFileError(f"{src}: gSDE policies are not supported")
    shared = "features_extractor.centre" in weights or any(
        k.startswith("features_extractor.vector.") for k in weights
    )
    ext = "features_extractor" if shared else "pi_features_extractor"
    dict_obs = any(k.startswith(f"{ext}.map.") for k in weights)
    centre_key = f"{ext}.vector.centre" if dict_obs else f"{ext}.centre"
    if centre_key not in weights or centre_key.replace("centre", "half_width") not in weights:
        raise PolicyFileError(
            f"{src}: not a cogmap PPO network (no {centre_key!r}: a features extractor other "
            "than ScaledObservation/MapAndVector cannot be rebuilt without unpickling)"
        )
    centre = weights[centre_key].astype(np.float64).reshape(-1)
    half = weights[centre_key.replace("centre", "half_width")].astype(np.float64).reshape(-1)
    if centre.shape != half.shape or not np.all(np.isfinite(centre) & np.isfinite(half)):
        raise PolicyFileError(f"{src}: bad observation scaling buffers")
    kwargs = meta.get("policy_kwargs") if isinstance(meta.get("policy_kwargs"), dict) else {}
    found = _ACTIVATION_RE.search(str(kwargs.get("activation_fn", "")))
    if "action_net.weight" not in weights:
        raise PolicyFileError(f"{src}: not an actor-critic network (no 'action_net.weight')")
    settings: dict[str, Any] = {
        "format": FORMAT,
        "version": VERSION,
        "obs_mode": "dict" if dict_obs else "vector",
        "vector_low": (centre - half).tolist(),
        "vector_high": (centre + half).tolist(),
        "action_dim": int(weights["action_net.weight"].shape[0]),
        "net_arch": {
            "pi": _layer_widths(weights, "mlp_extractor.policy_net"),
            "vf": _layer_widths(weights, "mlp_extractor.value_net"),
        },
        "activation": found.group(1).lower() if found else "tanh",  # SB3's default
        "share_features_extractor": shared,
        "shield": meta.get("cogmap_shield", False),
        "action_repeat": meta.get("cogmap_action_repeat", 1),
    }
    if dict_obs:
        space = meta.get("observation_space")
        match = _MAP_RE.search(str(space.get("spaces", "")) if isinstance(space, dict) else "")
        if match is None or match.group(1) != match.group(2):
            raise PolicyFileError(f"{src}: cannot read the map crop size without unpickling")
        settings.update(
            map_size=int(match.group(1)),
            map_features=int(weights[f"{ext}.map.6.weight"].shape[0]),
            pool=4,
        )
    return check_settings(settings, src), weights


def load_zip(path: str | Path) -> tuple[Any, dict[str, Any]]:
    """(network, settings) of an SB3 zip, read by `read_zip` (nothing unpickled)."""
    settings, weights = read_zip(path)
    return build_network(settings, weights, str(path)), settings


def convert_zip(zip_path: str | Path, out: str | Path | None = None) -> Path:
    """Write the safe format (.json + .npz) of an SB3 zip, read without unpickling; `out`
    defaults to the zip's stem. Returns the .json path."""
    settings, weights = read_zip(zip_path)
    network = build_network(settings, weights, str(zip_path))
    stem = Path(out) if out is not None else Path(zip_path).with_suffix("")
    return save_policy(network, stem, settings["shield"], settings["action_repeat"])


def load_any(path: str | Path) -> tuple[Any, dict[str, Any]]:
    """(network, settings) of a policy at `path`: a safe-format .json/.npz/stem, or an SB3
    .zip read without unpickling (a stem finds ``stem.json`` first, then ``stem.zip``)."""
    if not str(path) or not Path(path).name:
        raise PolicyFileError(f"a PPO policy needs a file path, got {str(path)!r}")
    path = Path(path)
    if path.suffix == ".zip":
        if not path.exists():
            raise PolicyNotFoundError(f"no PPO policy at {str(path)!r}")
        return load_zip(path)
    if path.suffix in (".json", ".npz") or path.with_suffix(".json").exists():
        return load_safe(path)
    if path.with_suffix(".zip").is_file():
        return load_zip(path.with_suffix(".zip"))
    if path.is_file():
        raise PolicyFileError(f"{path}: a PPO policy is a .json + .npz pair or an SB3 .zip")
    raise PolicyNotFoundError(f"no PPO policy at {str(path)!r}")


def main(argv: list[str] | None = None) -> int:
    """``python -m cogmap_env.agents.ppo_format IN.zip [OUT]``: convert to the safe format."""
    args = sys.argv[1:] if argv is None else argv
    if not 1 <= len(args) <= 2:
        print("usage: python -m cogmap_env.agents.ppo_format IN.zip [OUT_STEM]", file=sys.stderr)
        return 2
    print(f"wrote {convert_zip(args[0], args[1] if len(args) > 1 else None)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
