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


#: Steps the shield may hold a robot still against its policy's command to move before it
#: turns it away (`SafetyFilter.hold_steps`): a learned policy that keeps driving into a wall
#: was otherwise held there for the rest of the episode.
HOLD_STEPS = 30


class Shield:
    """One `SafetyFilter` per agent, created on first use; `filter` replaces unsafe actions.

    Actions are fractions of full speed and turn rate in [-1, 1] (the env's action space);
    a safe action is kept as it is, an unsafe one becomes the nearest safe candidate; a
    robot held still `HOLD_STEPS` steps in a row is turned away or backed off.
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
            f = self._filters.get(agent)
            if f is None:
                f = self._filters[agent] = SafetyFilter(hold_steps=HOLD_STEPS)
            obs = vector_of(observations[agent])
            safe = f.filter(obs[SONAR], obs[POSE], wanted)
            out[agent] = safe.astype(np.float32)
        return out
