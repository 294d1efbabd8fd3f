"""Policies that drive the robots from observations only, and the episode runner.

`make_policy(spec)` builds one from a name: "random", "wall", "frontier", "paper", or
"ppo:path.zip" (a saved stable-baselines3 policy, needs the `train` extra).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from cogmap_env.agents.base import (
    ControllerTeam,
    EpisodeResult,
    Policy,
    aec_action,
    obs_mode_of,
    run_episode,
)
from cogmap_env.agents.random_walk import RandomWalk
from cogmap_env.agents.wall_follower import WallFollower


def _frontier() -> Policy:
    from cogmap_env.agents.frontier import Frontier

    return Frontier()


def _paper() -> Policy:
    from cogmap_env.agents.paper import PaperAgent

    return PaperAgent()


POLICIES: dict[str, Callable[[], Policy]] = {
    "random": RandomWalk,
    "wall": WallFollower,
    "frontier": _frontier,
    "paper": _paper,
}


def make_policy(spec: str | Policy, **kwargs: Any) -> Policy:
    """A policy from its name (see `POLICIES`), "ppo:path.zip", or a policy object."""
    if not isinstance(spec, str):
        return spec
    if spec.startswith("ppo:"):
        from cogmap_env.agents.ppo import load_policy_spec

        return load_policy_spec(spec)
    if spec not in POLICIES:
        raise ValueError(f"unknown policy {spec!r}; choose from {sorted(POLICIES)} or ppo:PATH")
    return POLICIES[spec](**kwargs)


__all__ = [
    "POLICIES",
    "ControllerTeam",
    "EpisodeResult",
    "Policy",
    "RandomWalk",
    "WallFollower",
    "aec_action",
    "make_policy",
    "obs_mode_of",
    "run_episode",
]
