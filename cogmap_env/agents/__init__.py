"""Policies that drive the robots from observations only, and the episode runner.

`make_policy(spec, **options)` builds one from a name: "random", "wall", "frontier", "paper",
or "ppo:path.zip" (a saved stable-baselines3 policy, needs the `train` extra). Options go as
keyword arguments or after ``?`` in the spec, ``&``-separated, e.g.
``make_policy("frontier", coordinate=True)`` or ``make_policy("frontier?coordinate=1")``;
`policy_options(name)` lists each policy's options with their defaults.
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Callable
from typing import Any

from cogmap_env.agents.base import (
    ControllerTeam,
    EpisodeResult,
    Policy,
    aec_action,
    needs_start_poses,
    obs_mode_of,
    run_episode,
)
from cogmap_env.agents.random_walk import RandomWalk
from cogmap_env.agents.wall_follower import WallFollower

#: Prefix of a saved PPO policy's spec, "ppo:PATH".
PPO_PREFIX = "ppo:"
#: Options of a PPO spec (after ``?``): 0 or 1 each.
PPO_OPTIONS = {"sample": False, "shield": None}
#: Prefix of an exported RLlib policy's spec, "rllib:DIR" (`cogmap_env.agents.mlp_policy`).
RLLIB_PREFIX = "rllib:"


def _frontier_config() -> type:
    from cogmap_env.agents.frontier import FrontierConfig

    return FrontierConfig


def _paper_config() -> type:
    from cogmap_env.agents.paper import PaperConfig

    return PaperConfig


def _config_fields(cls: type) -> dict[str, dataclasses.Field]:
    return {f.name: f for f in dataclasses.fields(cls)}


def _frontier(
    coordinate: bool = False, resolution: float = 0.1, config: Any = None, **fields: Any
) -> Policy:
    from cogmap_env.agents.frontier import Frontier

    cls = _frontier_config()
    config = dataclasses.replace(config or cls(), **fields)
    return Frontier(coordinate=coordinate, config=config, resolution=resolution)


def _paper(config: Any = None, **fields: Any) -> Policy:
    from cogmap_env.agents.paper import PaperAgent

    return PaperAgent(dataclasses.replace(config or _paper_config()(), **fields))


def _wall(
    side: str = "right",
    distance: float = 0.55,
    stuck_steps: int = 30,
    widen: float = 1.5,
    open_aim: bool = True,
) -> Policy:
    if side not in ("left", "right", "alternate"):
        raise ValueError(f"wall: side must be 'left', 'right' or 'alternate', got {side!r}")
    return WallFollower(
        side, float(distance), stuck_steps=int(stuck_steps), widen=float(widen), open_aim=open_aim
    )


POLICIES: dict[str, Callable[..., Policy]] = {
    "random": RandomWalk,
    "wall": _wall,
    "frontier": _frontier,
    "paper": _paper,
}


def _defaults(name: str) -> dict[str, tuple[Any, str]]:
    """{option: (default, type text)} of a named policy."""
    if name == "random":
        return {}
    if name == "wall":
        return {
            "side": ("right", "str"),
            "distance": (0.55, "float"),
            "stuck_steps": (30, "int"),
            "widen": (1.5, "float"),
            "open_aim": (True, "bool"),
        }
    out: dict[str, tuple[Any, str]] = {}
    if name == "frontier":
        out = {"coordinate": (False, "bool"), "resolution": (0.1, "float")}
        cls = _frontier_config()
    elif name == "paper":
        cls = _paper_config()
    else:
        raise ValueError(_unknown(name))
    for f in _config_fields(cls).values():
        out[f.name] = (f.default, str(f.type))
    return out


def policy_options(name: str) -> dict[str, Any]:
    """The options of policy `name` (a `POLICIES` key or "ppo") and their defaults.

    Frontier and paper take every field of `FrontierConfig` / `PaperConfig` (and frontier
    also ``coordinate`` and ``resolution``); wall takes ``side``, ``distance``, ``stuck_steps``
    (0: no recovery when held still), ``widen`` (0: always at ``distance``) and ``open_aim``
    (0: a blocked leave re-aims at the longest front reading, as before issue 17); ppo takes
    ``sample`` and ``shield`` (0 or 1; shield's default is what the policy was trained with).
    """
    if name in ("ppo", PPO_PREFIX):
        return dict(PPO_OPTIONS)
    return {k: v[0] for k, v in _defaults(name).items()}


def _unknown(name: str) -> str:
    return f"unknown policy {name!r}; choose from {sorted(POLICIES)} or ppo:PATH"


def _coerce(policy: str, key: str, value: Any, default: Any, kind: str) -> Any:
    """`value` (from a spec string or a keyword) as the option's type."""
    optional = "None" in kind
    if value is None or (isinstance(value, str) and value.lower() in ("none", "null")):
        if optional or default is None:
            return None
        raise ValueError(f"{policy}: option {key} cannot be None")
    try:
        if isinstance(default, bool) or kind == "bool":
            if isinstance(value, str):
                value = {"1": True, "0": False, "true": True, "false": False}[value.lower()]
            if not isinstance(value, bool | int) or value not in (0, 1):
                raise ValueError
            return bool(value)
        if isinstance(default, int) or kind == "int":
            number = float(value)
            if number != int(number):
                raise ValueError
            return int(number)
        if isinstance(default, float) or "float" in kind:
            return float(value)
    except (KeyError, TypeError, ValueError):
        expected = "0 or 1" if isinstance(default, bool) else kind
        raise ValueError(f"{policy}: option {key}={value!r} must be {expected}") from None
    return str(value) if isinstance(default, str) else value


def parse_policy_spec(spec: str) -> tuple[str, dict[str, str]]:
    """("name", {option: text}) of a spec "name?key=value&key=value" (not for ppo: specs)."""
    name, _, query = spec.partition("?")
    options: dict[str, str] = {}
    for item in filter(None, query.split("&")):
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ValueError(f"bad option {item!r} in policy {spec!r}: use key=value")
        options[key.strip()] = value.strip()
    return name.strip(), options


def policy_label(spec: str) -> str:
    """`spec` made safe for a file name: every run of other characters than letters,
    digits, '.', '-' and '_' becomes one '_' (e.g. "frontier?coordinate=1" ->
    "frontier_coordinate_1")."""
    return re.sub(r"[^A-Za-z0-9._-]+", "_", spec).strip("_") or "policy"


def make_policy(spec: str | Policy, **kwargs: Any) -> Policy:
    """A policy from its name (see `POLICIES`), "ppo:path.zip", "rllib:DIR" (an exported
    RLlib policy), or a policy object.

    Options (see `policy_options`) come as keyword arguments, after ``?`` in the spec
    (``"frontier?coordinate=1&replan_every=5"``, ``"ppo:runs/ppo/policy.zip?sample=1"``), or
    both (keywords win). Raises ``ValueError`` naming the policy for an unknown name or
    option or a bad value, ``FileNotFoundError`` for a missing PPO file.
    """
    if not isinstance(spec, str):
        if kwargs:
            raise ValueError("options need a policy name, not a policy object")
        return spec
    if spec.startswith(RLLIB_PREFIX):
        from cogmap_env.agents.mlp_policy import load_policy_spec as load_mlp

        if kwargs:
            raise ValueError(f"rllib: takes no options, got {sorted(kwargs)}")
        return load_mlp(spec)
    if spec.startswith(PPO_PREFIX):
        from cogmap_env.agents.ppo import load_policy_spec

        for key, value in kwargs.items():
            if key not in PPO_OPTIONS:
                raise ValueError(f"ppo: unknown option {key!r}; options are {list(PPO_OPTIONS)}")
            flag = _coerce("ppo", key, value, False, "bool")
            spec += ("&" if "?" in spec else "?") + f"{key}={int(flag)}"
        return load_policy_spec(spec)
    name, text_options = parse_policy_spec(spec)
    if name not in POLICIES:
        raise ValueError(_unknown(name))
    defaults = _defaults(name)
    options: dict[str, Any] = {}
    for key, value in {**text_options, **kwargs}.items():
        if key == "config" and name in ("frontier", "paper") and not isinstance(value, str):
            options[key] = value
            continue
        if key not in defaults:
            known = ", ".join(defaults) or "none"
            raise ValueError(f"{name}: unknown option {key!r}; options: {known}")
        options[key] = _coerce(name, key, value, *defaults[key])
    return POLICIES[name](**options)


__all__ = [
    "POLICIES",
    "ControllerTeam",
    "EpisodeResult",
    "Policy",
    "RandomWalk",
    "WallFollower",
    "aec_action",
    "make_policy",
    "needs_start_poses",
    "obs_mode_of",
    "parse_policy_spec",
    "policy_label",
    "policy_options",
    "run_episode",
]
