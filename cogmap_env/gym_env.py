"""Gymnasium single-robot and centralised-team versions of the environment."""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from cogmap_env.env import CogMapEnv
from cogmap_env.metric.occupancy import OccupancyGrid


class _GroundTruth:
    """Ground-truth helpers of the wrapped `CogMapEnv` (``self.multi``): for metrics and tests.

    On a ``gymnasium.make(...)`` env reach them through ``env.unwrapped``.
    """

    multi: CogMapEnv

    def robot_poses(self) -> np.ndarray:
        """True world poses (N, 3) of the robots (see `CogMapEnv.robot_poses`)."""
        return self.multi.robot_poses()

    def robot_maps(self) -> list[OccupancyGrid]:
        """Each robot's occupancy grid in its own odometry frame (`CogMapEnv.robot_maps`)."""
        return self.multi.robot_maps()

    def merged_map(self) -> OccupancyGrid:
        """The known-pose merged grid in the world frame (`CogMapEnv.merged_map`)."""
        return self.multi.merged_map()

    def episode_metrics(self) -> dict[str, Any]:
        """The metrics of the episode so far (`CogMapEnv.episode_metrics`)."""
        return self.multi.episode_metrics()


class CogMapGymEnv(_GroundTruth, gymnasium.Env):
    """One robot exploring a world: the observation and action of `CogMapEnv`'s robot_0.

    Arguments are those of `CogMapEnv` (``n_robots`` is fixed to 1). The wrapped parallel
    env is ``multi``; ``robot_poses()``, ``robot_maps()``, ``merged_map()`` and
    ``episode_metrics()`` give its ground truth (``env.unwrapped.merged_map()`` after
    ``gymnasium.make``). The last step's info holds the episode metrics under
    ``"cogmap_episode"``, clear of the "episode" key of Gymnasium's and SB3's wrappers.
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


class CogMapTeamGymEnv(_GroundTruth, gymnasium.Env):
    """N robots under one centralised policy: stacked observations (N, 21), joint action (N, 2).

    The reward is the team reward (the sum of the robots' rewards); the info is robot_0's,
    which carries the team metrics, plus ``robots`` with every robot's info. Ground truth
    as in `CogMapGymEnv` (``robot_poses()``, ``robot_maps()``, ``merged_map()``).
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
