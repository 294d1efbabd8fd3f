"""Wrappers around the parallel env that keep the PettingZoo ParallelEnv API."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium.utils import EzPickle
from pettingzoo import ParallelEnv
from pettingzoo.utils.wrappers import BaseParallelWrapper

from cogmap_env.agents.shield import Shield
from cogmap_env.env import CogMapEnv
from cogmap_env.worlds.catalog import is_family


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


class WorldFamilyEnv(ParallelEnv, EzPickle):
    """The parallel `CogMapEnv` on a mix of worlds: a world spec is drawn at every reset.

    One inner `CogMapEnv` is kept per spec; a family spec such as "generated:rooms" is built
    with ``resample_world=True``, so it also draws a new generator seed at every reset. At
    ``reset(seed)`` the spec and the inner env's reset seed are drawn from the reset seed's
    RNG (unseeded resets continue it). Agents, spaces, rewards and infos are the inner env's.

    Args:
        worlds: world specs accepted by ``CogMapEnv(world=...)``, e.g. "generated:maze".
        shield: pass actions through `cogmap_env.wrappers.SafetyShield` (the collision
            shield the policy is then evaluated with).
        action_repeat: apply each action for this many env steps
            (`cogmap_env.wrappers.ActionRepeat`; 1: every step).
        **env_kwargs: the other ``CogMapEnv`` arguments (n_robots, max_cycles, ...).
    """

    metadata = CogMapEnv.metadata

    def __init__(
        self,
        worlds: Sequence[str],
        shield: bool = False,
        action_repeat: int = 1,
        **env_kwargs: Any,
    ) -> None:
        EzPickle.__init__(self, worlds, shield=shield, action_repeat=action_repeat, **env_kwargs)
        if not worlds:
            raise ValueError("worlds must not be empty")
        self.worlds = list(worlds)
        self.shield = shield
        self.action_repeat = int(action_repeat)
        self.env_kwargs = dict(env_kwargs)
        self._envs: dict[str, ParallelEnv] = {}
        self._rng = np.random.default_rng()
        self.env = self._inner(self.worlds[0])
        self.possible_agents = list(self.env.possible_agents)
        self.render_mode = self.env.render_mode

    def _inner(self, spec: str) -> ParallelEnv:
        if spec not in self._envs:
            family = isinstance(spec, str) and is_family(spec)
            env = CogMapEnv(world=spec, resample_world=family, **self.env_kwargs)
            env = SafetyShield(env) if self.shield else env
            self._envs[spec] = (
                ActionRepeat(env, self.action_repeat) if self.action_repeat > 1 else env
            )
        return self._envs[spec]

    @property
    def agents(self) -> list[str]:  # type: ignore[override]
        """Live agents of the current inner env."""
        return self.env.agents

    def observation_space(self, agent: str) -> Any:
        """The inner env's observation space of `agent`."""
        return self.env.observation_space(agent)

    def action_space(self, agent: str) -> Any:
        """The inner env's action space of `agent`."""
        return self.env.action_space(agent)

    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, dict]]:
        """Draw a world spec and start an episode on it (see the class docstring)."""
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        self.env = self._inner(self.worlds[int(self._rng.integers(len(self.worlds)))])
        return self.env.reset(seed=int(self._rng.integers(2**31)), options=options)

    def step(self, actions: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        """Step the current inner env."""
        return self.env.step(actions)

    def render(self) -> np.ndarray | None:
        """Render the current inner env."""
        return self.env.render()

    def close(self) -> None:
        """Close every inner env."""
        for env in self._envs.values():
            env.close()
