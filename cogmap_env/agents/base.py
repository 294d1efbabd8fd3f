"""The policy API shared by every agent, and the episode runner.

A team policy maps observations to actions, both dicts keyed by agent name. It sees only
observations (sonar, odometry), never true poses or the true map. Most policies are a team
of independent per-robot controllers (`ControllerTeam`), which also makes them usable in
PettingZoo's AEC loop (`aec_action`), where one robot acts at a time.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from cogmap_env.info_keys import EPISODE_INFO


class Policy(Protocol):
    """What every agent implements."""

    def reset(self, seed: int | None = None) -> None:
        """Forget the last episode; seed the policy's own randomness."""

    def act(
        self, observations: dict[str, np.ndarray], infos: dict[str, dict] | None = None
    ) -> dict[str, np.ndarray]:
        """One action (2,) in [-1, 1] per agent that has an observation.

        `infos` are the env's infos of the same step; a policy may read only what the env
        deliberately shares there (e.g. ``start_pose`` with ``share_start_poses=True``).
        """

    def maps(self) -> dict[str, Any]:
        """Each robot's maps (for merging, drawing and export); {} if it keeps none."""


def obs_mode_of(policy: Any) -> str:
    """The env ``obs_mode`` a policy needs: its ``obs_mode`` attribute, default "vector"."""
    return getattr(policy, "obs_mode", "vector")


def needs_start_poses(policy: Any) -> bool:
    """Whether a policy reads the start poses the env shares (``share_start_poses=True``):
    its ``needs_start_poses`` attribute if it has one, else True for a coordinated team
    (``coordinate`` true, e.g. ``frontier?coordinate=1``) or a paper agent with
    ``share_maps="start_poses"``. The harness and the CLI build the env accordingly."""
    flag = getattr(policy, "needs_start_poses", None)
    if flag is not None:
        return bool(flag)
    if getattr(policy, "coordinate", False) is True:
        return True
    return getattr(getattr(policy, "config", None), "share_maps", None) == "start_poses"


class HeldActions:
    """A network's actions held for `repeat` env steps, the action repeat it was trained with.

    `act(observations, network)` calls ``network(observations)`` (a dict of actions) on every
    `repeat`-th step, or when an agent without a held action appears, and returns the held
    actions in between.
    """

    def __init__(self, repeat: int = 1) -> None:
        self.repeat = int(repeat)
        self.reset()

    def reset(self) -> None:
        """Start an episode: the next step asks the network."""
        self._held: dict[str, np.ndarray] = {}
        self._steps = 0

    def act(
        self,
        observations: dict[str, Any],
        network: Callable[[dict[str, Any]], dict[str, np.ndarray]],
    ) -> dict[str, np.ndarray]:
        """The actions for `observations`: the network's, or the held ones."""
        agents = list(observations)
        hold = self._steps % self.repeat != 0 and set(agents) <= set(self._held)
        self._steps += 1
        if not hold:
            self._held = network(observations)
        return {a: self._held[a] for a in agents}


class Controller(Protocol):
    """One robot's decision maker inside a `ControllerTeam`."""

    def act(self, observation: np.ndarray) -> np.ndarray: ...


class ControllerTeam:
    """A team policy made of one independent controller per robot.

    `make_controller(agent, rng)` builds a robot's controller on first sight of the agent;
    `reset(seed)` rebuilds them all, each with its own generator spawned from the seed.
    """

    def __init__(self, make_controller: Callable[[str, np.random.Generator], Controller]):
        self._make = make_controller
        self._controllers: dict[str, Controller] = {}
        self._seed = np.random.SeedSequence()

    def reset(self, seed: int | None = None) -> None:
        self._seed = np.random.SeedSequence(seed)
        self._controllers = {}

    def controller(self, agent: str) -> Controller:
        """The controller of `agent`, created on first use."""
        if agent not in self._controllers:
            child = np.random.SeedSequence(self._seed.entropy, spawn_key=(agent_index(agent),))
            self._controllers[agent] = self._make(agent, np.random.default_rng(child))
        return self._controllers[agent]

    def act(
        self, observations: dict[str, np.ndarray], infos: dict[str, dict] | None = None
    ) -> dict[str, np.ndarray]:
        return {
            agent: np.asarray(self.controller(agent).act(obs), dtype=np.float32)
            for agent, obs in observations.items()
        }

    def maps(self) -> dict[str, Any]:
        return {agent: c.map() for agent, c in self._controllers.items() if hasattr(c, "map")}


def agent_index(agent: str) -> int:
    """The robot index of an agent name ("robot_3" -> 3; 0 for a name without one)."""
    tail = agent.rsplit("_", 1)[-1]
    return int(tail) if tail.isdigit() else 0


def aec_action(policy: Policy, agent: str, observation: np.ndarray) -> np.ndarray:
    """The action of one agent in an AEC loop (`for agent in env.agent_iter(): ...`)."""
    return policy.act({agent: observation})[agent]


@dataclass
class EpisodeResult:
    """What `run_episode` returns.

    `metrics` is the env's final ``cogmap_episode`` info (`EPISODE_INFO`; else the last
    info); `series` holds per-step team values (e.g. coverage) when the env reports them;
    `frames` rendered RGB frames.
    """

    metrics: dict[str, Any]
    steps: int
    total_reward: float
    series: dict[str, list[float]] = field(default_factory=dict)
    frames: list[np.ndarray] = field(default_factory=list)
    maps: dict[str, Any] = field(default_factory=dict)
    agent_seconds: float = 0.0


def _recorded_frame(env: Any, step: int, info: dict) -> Any:
    """`env.render()`, with the step / coverage counter where the frame is our renderer's."""
    from cogmap_env.rendering import Renderer, stamp_status, status_text

    frame = env.render()
    base = getattr(env, "unwrapped", env)
    if isinstance(getattr(base, "_renderer", None), Renderer) and frame is not None:
        frame = stamp_status(frame, status_text(step, getattr(base, "max_cycles", None), info))
    return frame


def run_episode(
    env: Any,
    policy: Policy,
    seed: int | None = None,
    options: dict | None = None,
    max_steps: int | None = None,
    record: bool = False,
    record_every: int = 1,
    series_keys: tuple[str, ...] = ("coverage", "explored"),
) -> EpisodeResult:
    """Run one episode of a parallel env with `policy`; return an `EpisodeResult`.

    The end-of-episode metrics are its ``metrics`` (the env's ``cogmap_episode`` info).

    Args:
        env: a PettingZoo parallel env (e.g. `cogmap_env.parallel_env(...)`).
        policy: any `Policy`.
        seed: reset seed for the env and the policy.
        options: reset options (e.g. ``{"start_poses": ...}``).
        max_steps: stop earlier than the env's truncation.
        record: render a frame (env must have ``render_mode="rgb_array"``) every
            `record_every` steps; the env's renderer frames get a step / coverage counter
            in their status band (`rendering.stamp_status`).
        series_keys: info keys (team values) recorded every step.
    """
    import time

    observations, infos = env.reset(seed=seed, options=options)
    policy.reset(seed)
    result = EpisodeResult(metrics={}, steps=0, total_reward=0.0)
    result.series = {k: [] for k in series_keys}
    if record:
        result.frames.append(_recorded_frame(env, 0, next(iter((infos or {}).values()), {})))
    last_info: dict = {}
    while env.agents and (max_steps is None or result.steps < max_steps):
        t0 = time.perf_counter()
        actions = policy.act(observations, infos)
        result.agent_seconds += time.perf_counter() - t0
        observations, rewards, _, _, infos = env.step(actions)
        result.steps += 1
        result.total_reward += float(sum(rewards.values()))
        if infos:
            last_info = next(iter(infos.values()))
            for key in series_keys:
                if key in last_info:
                    result.series[key].append(float(last_info[key]))
        if record and result.steps % record_every == 0:
            result.frames.append(_recorded_frame(env, result.steps, last_info))
    result.metrics = dict(last_info.get(EPISODE_INFO, last_info))
    result.maps = policy.maps()
    return result
