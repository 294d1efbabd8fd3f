"""A collision shield for any team policy: each robot's action through a `SafetyFilter`.

The shield sees what the policy sees, each robot's observation (its 16 sonar ranges and
its odometry pose), so it can wrap a learned policy at evaluation time and the env during
training alike (`cogmap_env.wrappers.SafetyShield`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from cogmap_env.agents.reactive import SafetyFilter
from cogmap_env.observation import POSE, SONAR


def vector_of(observation: Any) -> np.ndarray:
    """The (21,) vector observation of a robot (the "vector" entry in dict mode)."""
    if isinstance(observation, dict):
        observation = observation["vector"]
    return np.asarray(observation, dtype=np.float64)


class Shield:
    """One `SafetyFilter` per agent, created on first use; `filter` replaces unsafe actions.

    Actions are fractions of full speed and turn rate in [-1, 1] (the env's action space);
    a safe action is kept as it is, an unsafe one becomes the nearest safe candidate.
    """

    def __init__(self) -> None:
        self._filters: dict[str, SafetyFilter] = {}

    def reset(self) -> None:
        """Forget remembered echoes and commands (call at every episode start)."""
        self._filters.clear()

    def filter(self, observations: dict[str, Any], actions: dict[str, Any]) -> dict[str, Any]:
        """Safe actions, float32 (2,), for the agents of `actions` from their observations.

        Raises ValueError for an action that is not 2 finite numbers (nothing is repaired).
        """
        out = {}
        for agent, action in actions.items():
            wanted = np.asarray(action, dtype=np.float64)
            if wanted.shape != (2,) or not np.all(np.isfinite(wanted)):
                raise ValueError(f"{agent}: action must be 2 finite numbers, got {action!r}")
            f = self._filters.setdefault(agent, SafetyFilter())
            obs = vector_of(observations[agent])
            safe = f.filter(obs[SONAR], obs[POSE], wanted)
            out[agent] = safe.astype(np.float32)
        return out
