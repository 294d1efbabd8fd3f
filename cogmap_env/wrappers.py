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


class ActionRepeat(BaseParallelWrapper):
    """Applies each action for `repeat` env steps (of 100 ms) and returns the last
    observations, terminations, truncations and infos with each agent's summed rewards; an
    episode that ends inside a repeat ends the step there.

    A policy trained through it acts once every `repeat` steps: ``train_ppo.py
    --action-repeat`` saves the count with the model and ``PPOPolicy`` holds each action for
    as many steps, so it is evaluated on the plain env exactly as it was trained.
    """

    def __init__(self, env: ParallelEnv, repeat: int) -> None:
        if int(repeat) != repeat or repeat < 1:
            raise ValueError(f"action repeat must be a whole number >= 1, got {repeat!r}")
        super().__init__(env)
        self.repeat = int(repeat)

    def step(self, actions: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        """`repeat` env steps with the same actions."""
        total: dict[str, float] = {}
        for _ in range(self.repeat):
            observations, rewards, terminations, truncations, infos = self.env.step(actions)
            for agent, reward in rewards.items():
                total[agent] = total.get(agent, 0.0) + float(reward)
            if not self.env.agents:
                break
        return observations, {a: total[a] for a in rewards}, terminations, truncations, infos
