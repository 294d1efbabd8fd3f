"""Wrappers around the parallel env that keep the PettingZoo ParallelEnv API."""

from __future__ import annotations

from typing import Any

from pettingzoo import ParallelEnv
from pettingzoo.utils.wrappers import BaseParallelWrapper

from cogmap_env.agents.shield import Shield


class SafetyShield(BaseParallelWrapper):
    """Passes every robot's action through a collision filter before the env applies it.

    The filter (`cogmap_env.agents.shield.Shield`) uses only the robot's last observation
    (sonar and odometry), so a policy trained behind the shield can be evaluated with the
    same shield around it (``PPOPolicy(shield=True)``). Actions must be valid for the
    env's action space: the env's own checks run on the filtered actions, and an action of
    an unknown agent or of the wrong shape is refused with the env's error.
    """

    def __init__(self, env: ParallelEnv) -> None:
        super().__init__(env)
        self.shield = Shield()
        self.last_observations: dict[str, Any] = {}

    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, Any], dict[str, dict]]:
        """Reset the env and the shield's memory."""
        observations, infos = self.env.reset(seed=seed, options=options)
        self.shield.reset()
        self.last_observations = observations
        return observations, infos

    def step(self, actions: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        """Step the env with the shielded actions."""
        known = {a: v for a, v in actions.items() if a in self.last_observations}
        if len(known) < len(actions):  # let the env name the unknown agent
            return self.env.step(actions)
        try:
            safe = self.shield.filter(self.last_observations, known)
        except (TypeError, ValueError):  # malformed actions: the env explains them
            return self.env.step(actions)
        result = self.env.step(safe)
        self.last_observations = result[0]
        return result
