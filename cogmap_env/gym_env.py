"""Gymnasium single-robot and centralised-team versions of the environment."""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from cogmap_env.env import CogMapEnv


class CogMapGymEnv(gymnasium.Env):
    """One robot exploring a world: the observation and action of `CogMapEnv`'s robot_0.

    Arguments are those of `CogMapEnv` (``n_robots`` is fixed to 1).
    """

    metadata = CogMapEnv.metadata

    def __init__(self, **kwargs: Any) -> None:
        if kwargs.get("n_robots", 1) != 1:
            raise ValueError("CogMap-v0 has one robot; use CogMapTeam-v0 for several")
        kwargs["n_robots"] = 1
        self.multi = CogMapEnv(**kwargs)
        self.render_mode = self.multi.render_mode
        self.observation_space = self.multi.observation_space("robot_0")
        self.action_space = self.multi.action_space("robot_0")

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        obs, infos = self.multi.reset(seed=seed, options=options)
        return obs["robot_0"], infos["robot_0"]

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        obs, rew, term, trunc, infos = self.multi.step({"robot_0": action})
        return obs["robot_0"], rew["robot_0"], term["robot_0"], trunc["robot_0"], infos["robot_0"]

    def render(self) -> np.ndarray | None:
        return self.multi.render()

    def close(self) -> None:
        self.multi.close()


class CogMapTeamGymEnv(gymnasium.Env):
    """N robots under one centralised policy: stacked observations (N, 21), joint action (N, 2).

    The reward is the team reward (the sum of the robots' rewards); the info is robot_0's,
    which carries the team metrics, plus ``robots`` with every robot's info.
    """

    metadata = CogMapEnv.metadata

    def __init__(self, **kwargs: Any) -> None:
        self.multi = CogMapEnv(**kwargs)
        self.render_mode = self.multi.render_mode
        n = self.multi.n_robots
        one = self.multi.observation_space("robot_0")
        self.observation_space = spaces.Box(
            np.tile(one.low, (n, 1)), np.tile(one.high, (n, 1)), dtype=np.float32
        )
        self.action_space = spaces.Box(-1.0, 1.0, shape=(n, 2), dtype=np.float32)

    def _stack(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        return np.stack([obs[a] for a in self.multi.possible_agents])

    def _info(self, infos: dict[str, dict]) -> dict:
        info = dict(infos["robot_0"])
        info["robots"] = infos
        return info

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        obs, infos = self.multi.reset(seed=seed, options=options)
        return self._stack(obs), self._info(infos)

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        a = np.asarray(action, dtype=np.float64)
        if a.shape != self.action_space.shape:
            raise ValueError(
                f"team action must have shape {self.action_space.shape}, got {a.shape}"
            )
        agents = self.multi.possible_agents
        obs, rew, term, trunc, infos = self.multi.step({ag: a[i] for i, ag in enumerate(agents)})
        reward = float(sum(rew.values()))
        return self._stack(obs), reward, any(term.values()), any(trunc.values()), self._info(infos)

    def render(self) -> np.ndarray | None:
        return self.multi.render()

    def close(self) -> None:
        self.multi.close()
