"""The multi-robot exploration environment (PettingZoo parallel API)."""

from __future__ import annotations

import math
import warnings
from typing import Any, Protocol, runtime_checkable

import gymnasium
import numba
import numpy as np
from gymnasium import spaces
from gymnasium.utils import EzPickle
from pettingzoo import ParallelEnv

from cogmap_env import robot
from cogmap_env.metric import scores
from cogmap_env.metric.mapper import MetricMapper
from cogmap_env.metric.occupancy import OccupancyGrid, egocentric_crop
from cogmap_env.metric.rewards import RewardConfig, reward_config
from cogmap_env.sim.odometry import Odometry, OdometryModel, odometry_model
from cogmap_env.sim.physics import DEFAULT_SUBSTEPS, Physics
from cogmap_env.sim.sonar import SonarModel, SonarRing, sonar_model
from cogmap_env.worlds.catalog import is_family, load_world
from cogmap_env.worlds.world import START_CLEARANCE, World, WorldError

#: Cell size of the metric maps and the ground-truth raster (m).
MAP_RESOLUTION = 0.1
#: Steps between two trail points kept for rendering.
TRAIL_EVERY = 5
#: A step gains coverage when the net coverage (share of the reachable free cells) exceeds
#: its best so far in the episode by more than this; ``stalled`` counts steps without a gain.
STALL_EPSILON = 1e-4

#: Bound on odometry position estimates in the observation (m).
ODOM_POSITION_LIMIT = 500.0
#: Bounds on odometry velocity estimates in the observation (m/s, rad/s).
ODOM_SPEED_LIMIT = 2.0 * robot.MAX_SPEED
ODOM_TURN_LIMIT = 2.0 * robot.MAX_TURN_RATE
OBS_SIZE = robot.N_SONARS + 5
#: Full-scale commands (m/s, rad/s) that actions in [-1, 1] are fractions of.
_COMMAND_SCALE = (float(robot.MAX_SPEED), float(robot.MAX_TURN_RATE))


#: Limits of the constructor's size arguments (README: "Trusted files and size limits").
MAX_ROBOTS = 64
MAX_CYCLES = 10_000_000
MAX_SUBSTEPS = 100
MIN_MAP_SIZE, MAX_MAP_SIZE = 8, 512


def _check_int(name: str, value: Any, low: int, high: int) -> None:
    """ValueError naming `name` unless `value` is an integer (not a bool) in [low, high]."""
    if (
        not isinstance(value, int | np.integer)
        or isinstance(value, bool | np.bool_)
        or not low <= value <= high
    ):
        raise ValueError(f"{name} must be an integer in [{low}, {high}], got {value!r:.60}")


def _observation_space() -> spaces.Box:
    n = robot.N_SONARS
    low = np.concatenate(
        [
            np.full(n, robot.SONAR_MIN_RANGE),
            [-ODOM_POSITION_LIMIT, -ODOM_POSITION_LIMIT, -math.pi, -ODOM_SPEED_LIMIT],
            [-ODOM_TURN_LIMIT],
        ]
    )
    high = np.concatenate(
        [
            np.full(n, robot.SONAR_MAX_RANGE),
            [ODOM_POSITION_LIMIT, ODOM_POSITION_LIMIT, math.pi, ODOM_SPEED_LIMIT],
            [ODOM_TURN_LIMIT],
        ]
    )
    return spaces.Box(low.astype(np.float32), high.astype(np.float32), dtype=np.float32)


@numba.njit(cache=True)
def _add_distance(distance, poses, previous):
    """distance (N,) += the straight-line moves (m) between previous and current poses."""
    for i in range(distance.shape[0]):
        distance[i] += math.hypot(poses[i, 0] - previous[i, 0], poses[i, 1] - previous[i, 1])


@numba.njit(cache=True)
def _pack_observations(ranges, estimate, velocity, low, high):
    """float32 (N, 21) rows [ranges, estimate, velocity] clipped to [low, high]."""
    n, s = ranges.shape
    out = np.empty((n, s + 5), dtype=np.float32)
    for i in range(n):
        for k in range(s + 5):
            if k < s:
                v = ranges[i, k]
            elif k < s + 3:
                v = estimate[i, k - s]
            else:
                v = velocity[i, k - s - 3]
            if v < low[k]:
                v = low[k]
            if v > high[k]:
                v = high[k]
            out[i, k] = v
    return out


class CogMapEnv(ParallelEnv, EzPickle):
    """N Pioneer 2DX robots with sonar and odometry exploring an indoor world.

    Agents are ``robot_0 .. robot_{N-1}``; all act every 100 ms step.

    Observation per robot, ``Box(float32, (21,))``:

    | index | meaning | unit | range |
    |---|---|---|---|
    | 0-15 | sonar ranges, ARIA order (0 left ... 7 right, 8-15 rear) | m | [0.1, 5.0] |
    | 16-17 | odometry position estimate x, y in the robot's own start frame | m | +/-500 |
    | 18 | odometry heading estimate | rad | [-pi, pi] |
    | 19 | odometry forward speed estimate | m/s | +/-1.0 |
    | 20 | odometry turn rate estimate | rad/s | +/-3.49 |

    Action per robot, ``Box(-1, 1, (2,), float32)``: forward speed and turn rate as fractions
    of the maximum (0.5 m/s, 100 deg/s; positive turns left). Out-of-range actions are clipped
    to [-1, 1]; NaN/inf or a wrong shape raise ``ValueError``. The robot follows the command
    within the Pioneer's acceleration limits.

    Infos (per robot, every step): coverage (net correctly known share of the reachable
    free cells, see `cogmap_env.metric.mapper`), coverage_area (m^2), explored, false_free
    (SOLID cells labelled free / SOLID cells labelled), step, collisions, wall_collisions,
    distance (m), team_collisions, team_distance, and
    ``start_pose`` with ``share_start_poses``. The last step of an episode adds
    ``"cogmap_episode"`` (`cogmap_env.info_keys.EPISODE_INFO`), the `episode_metrics` dict
    (obstacle_recall, false_free, wrong_free_area, accuracy, steps_to_50/90, map_coverage,
    overlap, stalled: steps of the longest stretch without a coverage gain, ...); it is not
    called "episode", the
    key of Gymnasium's and SB3's episode-statistics wrappers.

    Args:
        world: a world name (see ``cogmap_env.worlds.catalog.world_names()`` or
            ``cogmap worlds``), a family member such as ``"generated:rooms"``, a YAML/JSON
            world file or map_server YAML path, ``"bitmap:plan.png?resolution=0.05"``, or a
            ``World``.
        n_robots: number of robots (agents ``robot_0 .. robot_{N-1}``).
        max_cycles: steps before truncation (100 ms each; 3000 = 5 min of robot time).
        sonar: sonar preset ("ideal", "pioneer", "harsh"), a dict of `SonarModel` fields
            overriding "pioneer", or a ``SonarModel``.
        odometry: odometry preset ("none", "pioneer", "harsh"), a dict of `OdometryModel`
            fields overriding "pioneer", or an ``OdometryModel``.
        render_mode: None, "rgb_array" (``render()`` returns uint8 (H, W, 3)) or "human"
            (a pygame window at ``metadata["render_fps"]``; the ``render`` extra).
        world_seed: generator seed of a family world such as "generated:rooms" (None:
            seed 0).
        resample_world: draw a new world of the family (`world` must be one, e.g.
            "generated:maze") at every reset, its generator seed taken from the reset seed.
        random_starts: sample start poses from the reset seed even if the world has starts
            (worlds without enough starts are always sampled).
        substeps: Pymunk substeps per 100 ms step (default 4; fewer is faster, coarser).
        obs_mode: "vector" (``Box(float32, (21,))``, above) or "dict": ``{"vector": (21,),
            "map": uint8 (1, map_size, map_size)}``, an egocentric heading-up crop of the
            robot's own occupancy grid (0 occupied, 127 unknown, 255 free).
        map_size: side of the "dict" map crop in cells of 0.1 m.
        reward: a dict of `cogmap_env.metric.rewards.RewardConfig` fields or a config:
            ``coverage`` (per m^2 of newly known free space, 1.0), ``collision`` (penalty per
            contact begun, 0.5), ``time`` (cost per step, 0.01), ``shared`` (team reward to
            every robot, True; False: each robot its own gain and collisions).
        coverage_goal: terminate the episode when merged coverage reaches this share
            (0, 1]; None: run to `max_cycles`.
        merge: how the merged map is scored: "known_poses" (robots' grids placed at their
            true start poses; the default) or "topological" (the paper's map merging on the
            robots' maps, reported as ``merge_*`` metrics), or an object with
            ``evaluate(robot_maps, true_start_poses, truth) -> dict``.
        merge_every: with a merger, also merge every this many steps (0: at the end only).
        sensor_model: inverse sensor model of the metric maps (default:
            ``cogmap_env.metric.beam_model.BeamModel.for_sonar(sonar)``), e.g.
            ``cogmap_env.metric.occupancy.ElfesConeModel()`` (the Elfes cone, which clears through
            walls) or ``cogmap_env.metric.network_model.network_sensor_model()``.
        share_start_poses: put each robot's start pose in robot 0's start frame into its
            infos (``start_pose``: x, y, theta), for agents that coordinate; off by default,
            since it is knowledge a real team would need to measure.
    """

    metadata = {
        "name": "cogmap_v0",
        "render_modes": ["human", "rgb_array"],
        "render_fps": 10,
        "is_parallelizable": True,
    }

    def __init__(
        self,
        world: str | World = "paper_two_robots",
        n_robots: int = 2,
        max_cycles: int = 3000,
        sonar: str | SonarModel | dict = "pioneer",
        odometry: str | OdometryModel | dict = "pioneer",
        render_mode: str | None = None,
        world_seed: int | None = None,
        resample_world: bool = False,
        random_starts: bool = False,
        substeps: int = DEFAULT_SUBSTEPS,
        obs_mode: str = "vector",
        map_size: int = 64,
        reward: RewardConfig | dict | None = None,
        coverage_goal: float | None = None,
        merge: str | Any = "known_poses",
        merge_every: int = 0,
        sensor_model: Any = None,
        share_start_poses: bool = False,
    ) -> None:
        EzPickle.__init__(
            self,
            world=world,
            n_robots=n_robots,
            max_cycles=max_cycles,
            sonar=sonar,
            odometry=odometry,
            render_mode=render_mode,
            world_seed=world_seed,
            resample_world=resample_world,
            random_starts=random_starts,
            substeps=substeps,
            obs_mode=obs_mode,
            map_size=map_size,
            reward=reward,
            coverage_goal=coverage_goal,
            merge=merge,
            merge_every=merge_every,
            sensor_model=sensor_model,
            share_start_poses=share_start_poses,
        )
        _check_int("n_robots", n_robots, 1, MAX_ROBOTS)
        _check_int("max_cycles", max_cycles, 1, MAX_CYCLES)
        if world_seed is not None:
            _check_int("world_seed", world_seed, 0, 2**63 - 1)
        _check_int("substeps", substeps, 1, MAX_SUBSTEPS)
        _check_int("map_size", map_size, MIN_MAP_SIZE, MAX_MAP_SIZE)
        _check_int("merge_every", merge_every, 0, MAX_CYCLES)
        for name, flag in (
            ("resample_world", resample_world),
            ("random_starts", random_starts),
            ("share_start_poses", share_start_poses),
        ):
            if not isinstance(flag, bool | np.bool_):
                raise ValueError(f"{name} must be True or False, got {flag!r:.60}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be None or one of {self.metadata['render_modes']}, "
                f"got {render_mode!r:.60}"
            )
        if obs_mode not in ("vector", "dict"):
            raise ValueError(f"obs_mode must be 'vector' or 'dict', got {obs_mode!r:.60}")
        if coverage_goal is not None:
            real = isinstance(coverage_goal, int | float | np.integer | np.floating)
            if isinstance(coverage_goal, bool | np.bool_) or not real or not 0 < coverage_goal <= 1:
                raise ValueError(
                    f"coverage_goal must be None or a number in (0, 1], got {coverage_goal!r:.60}"
                )
        if sensor_model is not None and not (
            callable(getattr(sensor_model, "update", None))
            and callable(getattr(sensor_model, "reach", None))
        ):
            raise ValueError(
                "sensor_model must be None or an inverse sensor model with update() and reach() "
                f"(e.g. cogmap_env.metric.occupancy.ElfesConeModel()), got {sensor_model!r:.60}"
            )
        if resample_world and not (isinstance(world, str) and is_family(world)):
            raise ValueError(
                f"resample_world needs a world family such as 'generated:rooms', got {world!r}"
            )
        self.world_spec = world
        self.resample_world = resample_world
        self.world = load_world(world, seed=world_seed)
        self.n_robots = int(n_robots)
        self.max_cycles = int(max_cycles)
        self.render_mode = render_mode
        self.random_starts = random_starts
        self.share_start_poses = share_start_poses
        self.obs_mode = obs_mode
        self.map_size = int(map_size)
        self.reward_config = reward_config(reward)
        self.coverage_goal = coverage_goal
        self.merger = make_merger(merge)
        self.merge_every = int(merge_every)
        self.sensor_model = sensor_model
        self.sonar_model = sonar_model(sonar)
        if not (
            self.sonar_model.min_range >= robot.SONAR_MIN_RANGE
            and self.sonar_model.max_range <= robot.SONAR_MAX_RANGE
        ):
            raise ValueError(
                f"sonar fields 'min_range' and 'max_range' must lie in the observation's "
                f"[{robot.SONAR_MIN_RANGE}, {robot.SONAR_MAX_RANGE}] m, got "
                f"{self.sonar_model.min_range} and {self.sonar_model.max_range}"
            )
        self.odometry_model = odometry_model(odometry)
        self.possible_agents = [f"robot_{i}" for i in range(self.n_robots)]
        self.agents: list[str] = []
        self._index = {a: i for i, a in enumerate(self.possible_agents)}
        vector_space = _observation_space()
        self._obs_low = vector_space.low.astype(np.float64)
        self._obs_high = vector_space.high.astype(np.float64)
        if obs_mode == "dict":
            map_space = spaces.Box(0, 255, shape=(1, self.map_size, self.map_size), dtype=np.uint8)
            obs_space: spaces.Space = spaces.Dict({"vector": vector_space, "map": map_space})
        else:
            obs_space = vector_space
        act_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self.observation_spaces = {a: obs_space for a in self.possible_agents}
        self.action_spaces = {a: act_space for a in self.possible_agents}
        self.substeps = int(substeps)
        self._renderer = None
        self._build_world()
        self._rng = np.random.default_rng()
        self.num_cycles = 0

    def _build_world(self) -> None:
        self.physics = Physics(self.world, self.n_robots, self.substeps)
        self.sonar = SonarRing(self.world.segments, self.sonar_model)
        self.odometry = Odometry(self.n_robots, self.odometry_model)
        self.truth = self.world.raster(MAP_RESOLUTION)
        self.mapper = MetricMapper(
            self.n_robots,
            self.truth,
            sensor_model=self.sensor_model,
            sonar=self.sonar_model,
            mixed=self.world.mixed_cells(MAP_RESOLUTION),
        )
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # ----------------------------------------------------------------- spaces
    def observation_space(self, agent: str) -> spaces.Box:
        """The observation space of `agent` (see the class docstring)."""
        return self.observation_spaces[self._check_agent(agent)]

    def action_space(self, agent: str) -> spaces.Box:
        """The action space of `agent`: Box(-1, 1, (2,)) of speed and turn fractions."""
        return self.action_spaces[self._check_agent(agent)]

    def _check_agent(self, agent: str) -> str:
        if agent not in self._index:
            raise ValueError(f"unknown agent {agent!r}; agents are {self.possible_agents}")
        return agent

    # ----------------------------------------------------------------- episode
    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, dict]]:
        """Start an episode.

        Options: ``start_poses``, a sequence of N world poses (x, y, theta) (m, rad); each is
        validated (inside the bounds, clear of obstacles and of the other robots).
        """
        if seed is not None:
            _check_int("seed", seed, 0, 2**63 - 1)
            self._rng = np.random.default_rng(int(seed))
        if options is not None and not isinstance(options, dict):
            raise ValueError(
                f"reset options must be a dict such as {{'start_poses': ...}}, got "
                f"{type(options).__name__}"
            )
        options = options or {}
        unknown = {str(k) for k in options} - {"start_poses"}
        if unknown:
            warnings.warn(
                f"ignoring unknown reset option(s) {sorted(unknown)}; known: ['start_poses']",
                stacklevel=2,
            )
        if self.resample_world:
            world_seed = int(self._rng.integers(2**31))
            self.world = load_world(self.world_spec, seed=world_seed)
            self._build_world()
        poses = self._start_poses(options.get("start_poses"))
        self.physics.reset(poses)
        self.odometry.reset(poses, self._rng)
        self.mapper.reset(poses)
        self.start_poses = poses.copy()
        self.agents = list(self.possible_agents)
        self.num_cycles = 0
        self.distance = np.zeros(self.n_robots)
        self.trails: list[list[tuple[float, float]]] = [[(p[0], p[1])] for p in poses]
        self._coverage_series: list[float] = []
        self._collisions_seen = [0] * self.n_robots
        self._merge_report: dict[str, Any] = {}
        self._poses = poses
        self._ranges = self.sonar.read(poses, self._rng)
        self.mapper.update(self.odometry.estimate, self._ranges, poses, self.sonar.sight)
        # the longest stall: best net coverage so far, steps since it rose, longest such run
        self._stall_top = self.mapper.coverage
        self._stall_run = 0
        self._stall_longest = 0
        return self._observations(), self._infos()

    def _start_poses(self, requested: Any) -> np.ndarray:
        w = self.world
        if requested is not None:
            try:
                if isinstance(requested, str | bytes | dict):
                    raise TypeError
                arr = np.asarray(requested, dtype=np.float64)
            except (TypeError, ValueError, OverflowError):
                raise WorldError(f"start_poses must be numbers, got {requested!r:.80}") from None
            if arr.shape != (self.n_robots, 3):
                raise WorldError(
                    f"start_poses must have shape ({self.n_robots}, 3) for {self.n_robots} "
                    f"robots, got {arr.shape}"
                )
            return w.check_starts(arr, "start_poses")  # the world files' check
        if not self.random_starts and len(w.starts) >= self.n_robots:
            return np.array(w.starts[: self.n_robots], dtype=np.float64)
        return w.sample_poses(self.n_robots, self._rng, clearance=START_CLEARANCE)

    def step(
        self, actions: dict[str, Any]
    ) -> tuple[dict, dict[str, float], dict[str, bool], dict[str, bool], dict[str, dict]]:
        """Apply one action per live agent for 100 ms; return the PettingZoo 5-tuple."""
        if not self.agents:
            raise RuntimeError("step() called with no live agents: call reset() first")
        target = self._targets(actions)
        physics = self.physics
        physics.step(target)
        poses = physics.poses()
        _add_distance(self.distance, poses, self._poses)
        self.odometry.update(poses, self._rng, robot.CONTROL_PERIOD)
        self._poses = poses
        if self.num_cycles % TRAIL_EVERY == 0:
            for trail, p in zip(self.trails, poses, strict=True):
                trail.append((p[0], p[1]))
        self._ranges = self.sonar.read(poses, self._rng)
        mapper = self.mapper
        gains = mapper.update(self.odometry.estimate, self._ranges, poses, self.sonar.sight)
        self.num_cycles += 1
        coverage = mapper.coverage
        self._coverage_series.append(coverage)
        if coverage > self._stall_top + STALL_EPSILON:
            self._stall_top, self._stall_run = coverage, 0
        else:
            self._stall_run += 1
            if self._stall_run > self._stall_longest:
                self._stall_longest = self._stall_run
        collisions = physics.collisions.tolist()
        new_collisions = [c - s for c, s in zip(collisions, self._collisions_seen, strict=True)]
        values = self.reward_config.rewards(gains.tolist(), new_collisions)
        self._collisions_seen = collisions
        if self.merger is not None and self.merge_every and self.num_cycles % self.merge_every == 0:
            self._run_merger()
        truncated = self.num_cycles >= self.max_cycles
        goal = self.coverage_goal is not None and coverage >= self.coverage_goal
        agents = self.agents
        index = self._index
        rewards = {a: values[index[a]] for a in agents}
        observations = self._observations()
        infos = self._infos()
        terminations = dict.fromkeys(agents, goal)
        truncations = dict.fromkeys(agents, truncated and not goal)
        if truncated or goal:
            if self.merger is not None:
                self._run_merger()
            episode = self.episode_metrics()
            for info in infos.values():
                info["cogmap_episode"] = dict(episode)
            self.agents = []
        return observations, rewards, terminations, truncations, infos

    def _targets(self, actions: Any) -> list[list[float]]:
        """Validated, clipped and scaled commands [v (m/s), omega (rad/s)] per robot."""
        if not isinstance(actions, dict):
            raise ValueError(f"actions must be a dict keyed by agent, got {type(actions).__name__}")
        agents = self.agents
        if len(actions) != len(agents) or not all(map(actions.__contains__, agents)):
            self._explain_agents(actions)
        v_max, w_max = _COMMAND_SCALE
        isfinite = math.isfinite
        ndarray = np.ndarray
        out = []
        for agent in agents:
            action = actions[agent]
            if type(action) is ndarray and action.shape == (2,) and action.dtype.kind == "f":
                v, w = action.tolist()
            else:
                self._check_action(agent, action)
                v, w = np.asarray(action, dtype=np.float64).tolist()
            if not (isfinite(v) and isfinite(w)):
                self._check_action(agent, action)
            out.append([min(max(v, -1.0), 1.0) * v_max, min(max(w, -1.0), 1.0) * w_max])
        return out

    def _explain_agents(self, actions: dict) -> None:
        for agent in actions:
            if agent not in self._index:
                raise ValueError(f"unknown agent {agent!r} in actions; agents are {self.agents}")
        for agent in self.agents:
            if agent not in actions:
                raise ValueError(f"no action for {agent}: every live agent must act")

    @staticmethod
    def _check_action(agent: str, action: Any) -> None:
        try:
            raw = np.asarray(action)  # no dtype: strings, complex, dates... stay what they are
        except (TypeError, ValueError, OverflowError):
            raise ValueError(f"{agent}: action must be 2 numbers, got {action!r:.60}") from None
        if raw.dtype.kind not in "fiu":
            raise ValueError(
                f"{agent}: action must be 2 numbers (real, not {raw.dtype}), got {action!r:.60}"
            )
        a = raw.astype(np.float64)
        if a.shape != (2,):
            raise ValueError(f"{agent}: action must have shape (2,), got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{agent}: action holds NaN or infinite values: {a.tolist()}")

    def _observations(self) -> dict[str, Any]:
        odometry = self.odometry
        obs = _pack_observations(
            self._ranges, odometry.estimate, odometry.velocity, self._obs_low, self._obs_high
        )
        index = self._index
        if self.obs_mode == "vector":
            return {a: obs[index[a]] for a in self.agents}
        grids = self.mapper.robot_maps()
        out = {}
        for a in self.agents:
            i = index[a]
            crop = egocentric_crop(grids[i], odometry.estimate[i], self.map_size)
            out[a] = {"vector": obs[i], "map": crop[None]}
        return out

    def _infos(self) -> dict[str, dict]:
        m = self.mapper
        physics = self.physics
        walls = physics.wall_collisions.tolist()
        collisions = [w + r for w, r in zip(walls, physics.robot_collisions.tolist(), strict=True)]
        distance = self.distance.tolist()
        coverage, area, explored, false_free = m.coverage, m.coverage_area, m.explored, m.false_free
        team_collisions, team_distance = sum(collisions), float(self.distance.sum())
        step, index, share = self.num_cycles, self._index, self.share_start_poses
        infos = {}
        for a in self.agents:
            i = index[a]
            infos[a] = info = {
                "coverage": coverage,
                "coverage_area": area,
                "explored": explored,
                "false_free": false_free,
                "team_collisions": team_collisions,
                "team_distance": team_distance,
                "step": step,
                "collisions": collisions[i],
                "wall_collisions": walls[i],
                "distance": distance[i],
            }
            if share:
                info["start_pose"] = self._start_pose_in_team_frame(i)
        return infos

    def _start_pose_in_team_frame(self, i: int) -> tuple[float, float, float]:
        x0, y0, t0 = self.start_poses[0]
        x, y, t = self.start_poses[i]
        c, s = math.cos(t0), math.sin(t0)
        dx, dy = x - x0, y - y0
        return (c * dx + s * dy, -s * dx + c * dy, math.remainder(t - t0, math.tau))

    def episode_metrics(self) -> dict[str, Any]:
        """The metrics of the episode so far (the ``episode`` info of its last step).

        Keys: coverage (net correctly known share of the reachable free cells, see
        `cogmap_env.metric.mapper`), coverage_area (m^2), obstacle_recall (share of the
        obstacle faces next to seen free cells that the map marks occupied within one cell),
        false_free (SOLID cells labelled free / SOLID cells labelled), wrong_free_area (m^2
        of walls, obstacles and unreachable space labelled free), map_coverage (share of
        reachable free cells labelled free, seen or not and nothing subtracted: what
        coverage was before 0.2), explored, accuracy, acceptance_index, steps_to_50,
        steps_to_90 (None if not reached), overlap, collisions, wall_collisions, distance
        (m), steps, stalled (steps of the longest stretch so far, the current one included, in
        which net coverage never exceeded its earlier best, from the reset on, by more than
        `STALL_EPSILON`), and the topological merge report (``merge_*``) when a merger runs.
        """
        m = self.mapper
        labels = m.merged_map().labels()
        summary = scores.episode_summary(
            self._coverage_series, labels, self.truth, explored=m.explored
        )
        summary["map_coverage"] = summary["coverage"]  # labels of the final merged map
        summary["coverage"] = m.coverage
        summary["coverage_area"] = m.coverage_area
        summary["known_pose_coverage"] = m.coverage
        summary["obstacle_recall"] = m.obstacle_recall()
        summary["false_free"] = m.false_free
        summary["wrong_free_area"] = m.wrong_free_area
        summary["overlap"] = m.overlap()
        summary["collisions"] = int(self.physics.collisions.sum())
        summary["wall_collisions"] = int(self.physics.wall_collisions.sum())
        summary["distance"] = float(self.distance.sum())
        summary["steps"] = self.num_cycles
        summary["stalled"] = self._stall_longest
        summary.update(self._merge_report)
        return summary

    def _run_merger(self) -> None:
        """Run the topological merger on the robots' maps; keep the better report.

        It first merges grids rebuilt from the robots' own histories with
        `NarrowClearingModel` (narrow clearing, echoes explaining away known floor: far more
        merges with the Pioneer sonar), then, if some robot stayed unmerged, the robots'
        plain grids (better with single-ray sonar, where the first can be ambiguous); the
        merger's `last_map` and `last_result` are those of the report kept. Merges that a
        second transform explains nearly as well (a symmetric room's twin) are refused
        (`merge.GRID_OPTIONS`): neither accepted a wrong merge in `benchmarks/merging.py`.
        """
        from cogmap_env.metric.occupancy import ElfesConeModel
        from cogmap_env.metric.robot_map_model import mapper_robot_maps

        merger = self.merger
        report = merger.evaluate(mapper_robot_maps(self.mapper), self.start_poses, self.truth)
        if report.get("merge_accepted", 1.0) < 1.0:
            kept = isinstance(merger, KeepsLastMerge)
            first = (merger.last_map, merger.last_result) if kept else (None, None)
            cone_maps = mapper_robot_maps(self.mapper, ElfesConeModel())
            plain = merger.evaluate(cone_maps, self.start_poses, self.truth)
            if plain.get("merge_accepted", 0.0) > report["merge_accepted"]:
                report = plain
            elif kept and first[0] is not None:
                merger.last_map, merger.last_result = first
        self._merge_report = report

    # ----------------------------------------------------------------- ground truth
    def robot_poses(self) -> np.ndarray:
        """True world poses (N, 3) of the robots' rotation centres: for tests and metrics."""
        return self.physics.poses()

    def robot_maps(self) -> list[OccupancyGrid]:
        """Each robot's occupancy grid in its own odometry frame (drift included)."""
        return self.mapper.robot_maps()

    def merged_map(self) -> OccupancyGrid:
        """The known-pose merged grid in the world frame, aligned with `truth`."""
        return self.mapper.merged_map()

    def render(self) -> np.ndarray | None:
        """Render per `render_mode` (rgb_array: uint8 (H, W, 3); human: a window)."""
        if self.render_mode is None:
            gymnasium.logger.warn("render() called with render_mode=None")
            return None
        if self._renderer is None:
            from cogmap_env.rendering import Renderer

            self._renderer = Renderer(self.world, mode=self.render_mode)
        frame = self._renderer.frame(
            self._poses,
            self._ranges,
            self.trails,
            self.mapper.merged_map(),
            self.mapper.estimated_world_poses,
        )
        return frame if self.render_mode == "rgb_array" else None

    def close(self) -> None:
        """Release the renderer's window, if any."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


class Merger(Protocol):
    """What the env's ``merge`` option takes besides its names ("topological" gives
    `cogmap_env.metric.topological_merger.TopologicalMerger`)."""

    def evaluate(
        self, robot_maps: list[OccupancyGrid], true_start_poses: np.ndarray, truth: Any
    ) -> dict[str, Any]:
        """Merge the robots' grids (each in its odometry frame; start poses (N, 3) m, rad,
        truth the world's ground-truth raster) and return the ``merge_*`` report."""
        ...


@runtime_checkable
class KeepsLastMerge(Protocol):
    """A `Merger` that keeps its last merge: ``last_map`` (the merged grid in the world frame,
    or None) and ``last_result`` (its merge result). When the env merges twice and keeps the
    first report, it puts these back (`CogMapEnv._run_merger`)."""

    last_map: OccupancyGrid | None
    last_result: Any


def make_merger(merge: Any) -> Merger | None:
    """The merger for the env's `merge` option: None for "known_poses".

    "topological" gives `cogmap_env.metric.topological_merger.TopologicalMerger()`; any other
    object must have ``evaluate(robot_maps, true_start_poses, truth) -> dict`` (the ``merge_*``
    report).
    """
    if merge == "known_poses" or merge is None:
        return None
    if merge == "topological":
        from cogmap_env.metric.topological_merger import TopologicalMerger

        return TopologicalMerger()
    if isinstance(merge, str) or not hasattr(merge, "evaluate"):
        raise ValueError(
            f"merge must be 'known_poses', 'topological' or an object with evaluate(), "
            f"got {merge!r}"
        )
    return merge
