"""The batched vector env: M independent worlds of N robots stepped together (issue 20).

`CogMapVectorEnv` holds M `CogMapEnv` worlds and steps them as one: Pymunk physics world by
world (M spaces, one loop), then odometry, sonar ray casting, the metric mapper, rewards and
observation packing each as one compiled call over all M x N robots. World k gives exactly
the observations, rewards and infos of a single `CogMapEnv` reset with the same seed (its
RNG stream, its physics, its kernels; `tests/test_vector_env.py`).

Gymnasium faces (`CogMapGymVectorEnv`, `CogMapTeamGymVectorEnv`) serve
``gymnasium.make_vec("cogmap_env/CogMap-v0", num_envs=M, vectorization_mode="vector_entry_point")``
and the team id; `cogmap_env.harness.sb3_batched.BatchedSB3VecEnv` is the Stable-Baselines3
face (one index per robot).

Autoreset is **same-step** (Gymnasium's ``AutoresetMode.SAME_STEP``, SB3's convention): the
step on which world k's episode ends returns world k's first observation of its next
episode, and the infos hold the episode's last observation under ``"final_obs"`` and its
last infos under ``"final_info"`` (with ``"_final_obs"`` / ``"_final_info"`` masks). The
next episode continues world k's RNG stream, as ``reset()`` without a seed does on a
single env.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from numba import typed
from pymunk._chipmunk_cffi import lib as _cp

from cogmap_env import robot
from cogmap_env.env import (
    _COMMAND_SCALE,
    STALL_EPSILON,
    CogMapEnv,
    _add_distance,
    _check_int,
    _pack_observations,
)
from cogmap_env.info_keys import EPISODE_INFO
from cogmap_env.metric.batch import (
    scale_actions,
    step_beams_batch,
    step_infos,
    step_tail,
)
from cogmap_env.metric.beam_model import BeamModel
from cogmap_env.metric.rewards import REWARD_DECIMALS
from cogmap_env.sim import chipmunk
from cogmap_env.sim.batch import (
    SegmentGrids,
    integrate_batch,
    ramp_commands,
    read_batch,
    step_spaces,
    take_draws,
)
from cogmap_env.worlds.catalog import is_family
from cogmap_env.worlds.world import World

#: Largest number of worlds of one vector env.
MAX_WORLDS = 65_536
#: Infos keys that are the team's (one value per world) and the robot's (one per robot).
TEAM_KEYS = ("coverage", "coverage_area", "explored", "false_free", "team_collisions",
             "team_distance", "step")  # fmt: skip
ROBOT_KEYS = ("collisions", "wall_collisions", "distance")
_NO_DRAWS = np.zeros((0, 0))
#: Steps of Gaussian draws taken from each world's RNG at once (rewound at resets).
DRAW_BLOCK = 32
#: Distinct unrounded rewards kept by `CogMapVectorEnv._round` before it starts afresh.
ROUND_MEMO = 4096


class CogMapVectorEnv:
    """M worlds of N Pioneer robots stepped together; arrays of shape (M, N, ...).

    | array | shape | dtype | meaning |
    |---|---|---|---|
    | observation | (M, N, 21) | float32 | each robot's `CogMapEnv` observation (below) |
    | action | (M, N, 2) | float | speed, turn rate fractions, clipped to [-1, 1] |
    | reward | (M, N) | float64 | each robot's `CogMapEnv` reward |
    | terminated | (M,) | bool | world k reached the coverage goal |
    | truncated | (M,) | bool | world k ran `max_cycles` steps |

    Observation of a robot (as `CogMapEnv`): 0-15 sonar ranges (m, [0.1, 5.0]), 16-17
    odometry x, y (m, +/-500), 18 odometry heading (rad), 19 speed (m/s), 20 turn rate
    (rad/s). Action: forward speed and turn rate as fractions of 0.5 m/s and 100 deg/s.

    Infos: team keys (coverage, coverage_area, explored, false_free, team_collisions,
    team_distance, step) as (M,) arrays, robot keys (collisions, wall_collisions, distance)
    as (M, N) arrays, ``start_pose`` (M, N, 3) with ``share_start_poses``; on a step where
    world k's episode ends, ``final_obs[k]`` (N, 21) and ``final_info[k]`` (the single env's
    per-agent info dicts of the last step, with ``"cogmap_episode"``), masks ``_final_obs``
    and ``_final_info``; autoreset is same-step (module docstring). `agent_infos(infos, k)`
    gives world k's infos as the single env's per-agent dicts.

    Bad input raises ``ValueError`` naming it: an action array of the wrong shape, or
    holding NaN or inf.

    Args:
        num_envs: number of worlds M.
        world: a world spec of `CogMapEnv` (every world the same) or a sequence of specs
            (world k gets spec ``k % len``); family specs with ``resample_world=True`` draw a
            new world at each reset from that world's reset seed.
        n_robots: robots per world N.
        draw_worlds: with a sequence of specs, every reset of world k draws its spec as
            `cogmap_env.harness.sb3_vec_env.WorldFamilyEnv` does (a selector RNG seeded by
            the reset seed draws the spec, then the reset seed of that spec's env; family
            specs resample their world), so that world k is a ``WorldFamilyEnv(world)``
            reset with the same seed; False: world k keeps spec ``k % len``.
        **kwargs: the other `CogMapEnv` arguments (max_cycles, sonar, odometry, reward,
            coverage_goal, random_starts, substeps, merge, share_start_poses, ...); not
            ``obs_mode="dict"``, ``render_mode`` or a ``sensor_model`` other than
            `BeamModel` (use `CogMapEnv` copies for those).
    """

    def __init__(
        self,
        num_envs: int = 1,
        world: str | World | Sequence[str | World] = "paper_two_robots",
        n_robots: int = 2,
        draw_worlds: bool = False,
        **kwargs: Any,
    ) -> None:
        _check_int("num_envs", num_envs, 1, MAX_WORLDS)
        if kwargs.get("obs_mode", "vector") != "vector":
            raise ValueError("CogMapVectorEnv supports obs_mode='vector' only")
        if kwargs.get("render_mode") is not None:
            raise ValueError("CogMapVectorEnv does not render: use CogMapEnv for render_mode")
        sensor = kwargs.get("sensor_model")
        if sensor is not None and not isinstance(sensor, BeamModel):
            raise ValueError(
                "CogMapVectorEnv supports the default BeamModel sensor model only, got "
                f"{type(sensor).__name__}"
            )
        if isinstance(world, str | World):
            specs: list[str | World] = [world]
        else:
            specs = list(world)
            if not specs:
                raise ValueError("world must be a spec or a non-empty sequence of specs")
        if not isinstance(draw_worlds, bool):
            raise ValueError(f"draw_worlds must be True or False, got {draw_worlds!r:.60}")
        self.num_envs = m = int(num_envs)
        self._specs, self._draw_worlds = specs, draw_worlds
        self._env_kwargs = dict(kwargs, n_robots=n_robots)
        self._pool: list[dict[int, CogMapEnv]] = [{} for _ in range(m)]
        self._selectors = [np.random.default_rng() for _ in range(m)]
        self.envs = [self._inner(k, 0 if draw_worlds else k % len(specs)) for k in range(m)]
        first = self.envs[0]
        self.n_robots = n = first.n_robots
        self.max_cycles = first.max_cycles
        self.possible_agents = list(first.possible_agents)
        self.single_observation_space = first.observation_space("robot_0")
        self.single_action_space = first.action_space("robot_0")
        self.reward_config = first.reward_config
        self.coverage_goal = first.coverage_goal
        self.share_start_poses = first.share_start_poses
        self._obs_low, self._obs_high = first._obs_low, first._obs_high
        self._resolution = first.mapper.resolution
        self._res2 = self._resolution**2
        self._model = first.mapper.model
        self._see_half = first.mapper._sight_half
        sm = first.sonar_model
        self._sonar_noisy = bool(sm.noise_base or sm.noise_per_metre)
        self._sonar_dropout = bool(sm.dropout)
        self._odom_noisy = bool(first.odometry._noisy)
        rows = m * n
        # world-major per-robot state; each world's objects hold views of its rows
        self._poses = np.zeros((rows, 3))
        self._all = np.ones(m, dtype=bool)
        self._world_index = np.arange(m)
        self._targets = np.zeros((rows, 2))
        self._commands = np.zeros((rows, 2))
        self._prev_poses = np.zeros((rows, 3))
        self._distance = np.zeros(rows)
        self._estimate = np.zeros((rows, 3))
        self._velocity = np.zeros((rows, 2))
        self._odom_previous = np.zeros((rows, 3))
        self._odom_scale = np.ones((rows, 2))
        self._ranges = np.zeros((rows, robot.N_SONARS))
        self._sight = np.zeros((rows, robot.N_SONARS))
        self._starts = np.zeros((rows, 3))
        self._est_world = np.zeros((rows, 3))
        self._gains = np.zeros(rows, dtype=np.int64)
        self._last_used = np.zeros((rows, 6))
        self._wall = np.zeros(rows, dtype=np.int64)
        self._robot = np.zeros(rows, dtype=np.int64)
        self._seen = np.zeros(rows, dtype=np.int64)
        self._counts = np.zeros((m, 4), dtype=np.int64)
        self._stamp_ids = np.zeros((m, 1), dtype=np.int64)
        self._steps = np.zeros(m, dtype=np.int64)
        self._explored_free = np.zeros(m, dtype=np.int64)
        self._first = np.zeros(m, dtype=np.int64)
        self._n_free = np.zeros(m, dtype=np.int64)
        self._origins = np.zeros((m, 2))
        self._hist_cap = np.zeros(m, dtype=np.int64)
        self._coverage_hist = np.zeros((m, min(self.max_cycles, 1024)))
        # `CogMapEnv`'s longest-stall state per world: best coverage, current and longest run
        self._stall_top = np.zeros(m)
        self._stall_run = np.zeros(m, dtype=np.int64)
        self._stall_longest = np.zeros(m, dtype=np.int64)
        per_step = (3 * n if self._odom_noisy else 0) + (16 * n if self._sonar_noisy else 0)
        self._block = np.zeros((m, DRAW_BLOCK, per_step))
        self._block_used = np.full(m, DRAW_BLOCK, dtype=np.int64)
        self._refill_due = True  # some world has used its whole block
        self._block_state: list[dict | None] = [None] * m
        self._noise = np.zeros((rows, 3)) if self._odom_noisy else np.zeros((0, 3))
        self._sonar_noise = np.zeros((rows, 16)) if self._sonar_noisy else _NO_DRAWS
        self._drop = np.zeros((rows, 16)) if self._sonar_dropout else _NO_DRAWS
        self._grids = typed.List([e.mapper._merged.logodds for e in self.envs])
        self._stamps = typed.List([e.mapper._stamp for e in self.envs])
        self._truths = typed.List([e.mapper._truth for e in self.envs])
        self._explored = typed.List([e.mapper._explored for e in self.envs])
        self._seen_bits = typed.List([e.mapper._seen_bits for e in self.envs])
        self._hist_pose = typed.List([e.mapper._hist_pose for e in self.envs])
        self._hist_ranges = typed.List([e.mapper._hist_ranges for e in self.envs])
        self._echo_points = typed.List([e.mapper._echo_points for e in self.envs])
        self._worlds: list[World | None] = [None] * m
        self._segment_grids: SegmentGrids | None = None
        self._ray_offsets = first.sonar._offsets
        self._sonar_axes, self._sonar_twins = first.sonar._axes, first.sonar._twins
        self._sonar_params = first.sonar._params
        self._started = False
        self._raw_rewards = np.zeros(m if self.reward_config.shared else rows)
        self._rounded: dict[float, float] = {}
        # each world's Chipmunk pointers (set by `_bind`) for `step_spaces`
        self._chipmunk = chipmunk.functions() if chipmunk.SUPPORTED else None
        self._space_addrs = np.zeros(m, dtype=np.int64)
        self._substeps = np.ones(m, dtype=np.int64)
        self._body_addrs = np.zeros(rows, dtype=np.int64)
        self._control_addrs = np.zeros(rows, dtype=np.int64)

    def _inner(self, k: int, spec: int) -> CogMapEnv:
        """World k's env of spec index `spec` (built once; families resample with draws)."""
        env = self._pool[k].get(spec)
        if env is None:
            world = self._specs[spec]
            kwargs = self._env_kwargs
            if self._draw_worlds:
                kwargs = dict(kwargs, resample_world=isinstance(world, str) and is_family(world))
            env = self._pool[k][spec] = CogMapEnv(world=world, **kwargs)
        return env

    def _reset_world(self, k: int, seed: int | None, options: dict | None) -> tuple[dict, dict]:
        """Reset world k (drawing its spec with `draw_worlds`) and bind its state."""
        self._rewind(k)
        if self._draw_worlds:
            if seed is not None:
                self._selectors[k] = np.random.default_rng(seed)
            rng = self._selectors[k]
            self.envs[k] = env = self._inner(k, int(rng.integers(len(self._specs))))
            out = env.reset(seed=int(rng.integers(2**31)), options=options)
        else:
            out = self.envs[k].reset(seed=seed, options=options)
        self._bind(k)
        return out

    # ----------------------------------------------------------------- binding
    def _bind(self, k: int) -> None:
        """Copy world k's state into the batch rows and point its objects at them."""
        env, n = self.envs[k], self.n_robots
        rows = slice(k * n, (k + 1) * n)

        def bind(obj: Any, attr: str, batch: np.ndarray, index: Any = rows) -> None:
            batch[index] = getattr(obj, attr)
            setattr(obj, attr, batch[index])

        if env.world is not self._worlds[k]:
            self._worlds[k] = env.world
            self._segment_grids = None  # rebuilt before the next step
        ph, od, mp = env.physics, env.odometry, env.mapper
        self._commands[rows] = ph._command
        self._space_addrs[k] = chipmunk.address(ph._space_ptr)
        self._substeps[k] = ph.substeps
        self._body_addrs[rows] = [chipmunk.address(b) for b in ph._body_ptrs]
        self._control_addrs[rows] = [chipmunk.address(c) for c in ph._control_ptrs]
        bind(ph, "wall_collisions", self._wall)
        bind(ph, "robot_collisions", self._robot)
        bind(od, "estimate", self._estimate)
        bind(od, "velocity", self._velocity)
        bind(od, "_previous", self._odom_previous)
        bind(od, "_scale", self._odom_scale)
        bind(env, "distance", self._distance)
        bind(mp, "starts", self._starts)
        bind(mp, "estimated_world_poses", self._est_world)
        bind(mp, "_gains", self._gains)
        bind(mp, "_last_used", self._last_used)
        bind(mp, "_counts", self._counts, k)
        bind(mp, "_stamp_ids", self._stamp_ids, k)
        self._poses[rows] = env._poses
        self._prev_poses[rows] = env._poses
        self._ranges[rows] = env._ranges
        self._sight[rows] = env.sonar.sight
        self._seen[rows] = env._collisions_seen
        self._steps[k] = mp.steps
        self._stall_top[k] = env._stall_top
        self._stall_run[k] = env._stall_run
        self._stall_longest[k] = env._stall_longest
        self._explored_free[k] = mp._explored_free
        self._n_free[k] = mp._n_free
        self._origins[k] = mp._merged.origin
        self._hist_cap[k] = mp._hist_pose.shape[1]
        self._grids[k] = mp._merged.logodds
        self._stamps[k] = mp._stamp
        self._truths[k] = mp._truth
        self._explored[k] = mp._explored
        self._seen_bits[k] = mp._seen_bits
        self._hist_pose[k] = mp._hist_pose
        self._hist_ranges[k] = mp._hist_ranges
        self._echo_points[k] = mp._echo_points

    def sync(self, k: int) -> CogMapEnv:
        """World k's `CogMapEnv`, brought up to date (its mapper, episode metrics, maps).

        Its state is shared with the vector env: read it, do not step or reset it.
        """
        env, n = self.envs[k], self.n_robots
        rows = slice(k * n, (k + 1) * n)
        self._rewind(k)
        mp = env.mapper
        env.physics._command = self._commands[rows].tolist()
        t = int(self._steps[k])
        mp.steps = t
        mp._explored_free = int(self._explored_free[k])
        env.num_cycles = t - 1
        env._coverage_series = self._coverage_hist[k, : t - 1].tolist()
        env._stall_top = float(self._stall_top[k])
        env._stall_run = int(self._stall_run[k])
        env._stall_longest = int(self._stall_longest[k])
        env._collisions_seen = self._seen[rows].tolist()
        env._poses = self._poses[rows].copy()
        env._ranges = self._ranges[rows].copy()
        env.sonar.sight = self._sight[rows].copy()
        return env

    # ----------------------------------------------------------------- episode
    def reset(
        self, seed: int | Sequence[int | None] | None = None, options: dict | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset every world: world k with seed ``seed + k`` (a sequence: its k-th seed;
        None: each world continues its RNG). `options` go to every world's reset.

        Returns observations (M, N, 21) and infos (class docstring)."""
        m = self.num_envs
        if seed is None or isinstance(seed, int | np.integer):
            if seed is not None:
                _check_int("seed", seed, 0, 2**63 - 1 - m)
            seeds = [None if seed is None else int(seed) + k for k in range(m)]
        else:
            seeds = list(seed)
            if len(seeds) != m:
                raise ValueError(f"expected {m} seeds, one per world, got {len(seeds)}")
        for k in range(m):
            self._reset_world(k, seeds[k], options)
        self._coverage_hist[:] = 0.0
        self._started = True
        return self._observations(), self._infos()

    def _check_actions(self, actions: Any) -> np.ndarray:
        """(M * N, 2) float64 targets (m/s, rad/s): validated, clipped, scaled."""
        shape = (self.num_envs, self.n_robots, 2)
        flat = (shape[0] * shape[1], 2)
        if type(actions) is np.ndarray and actions.dtype.kind == "f":
            a = actions
        else:
            try:
                a = np.asarray(actions)
            except (TypeError, ValueError, OverflowError):
                raise ValueError(f"actions must be numbers of shape {shape}") from None
            if a.dtype.kind not in "fiu":
                raise ValueError(f"actions must be real numbers, got dtype {a.dtype}")
            a = a.astype(np.float64)
        if a.shape != shape and a.shape != flat:
            raise ValueError(f"actions must have shape {shape} (or {flat}), got {a.shape}")
        out = self._targets
        bad = scale_actions(a.reshape(flat), _COMMAND_SCALE[0], _COMMAND_SCALE[1], out)
        if bad >= 0:
            k, i = divmod(int(bad), self.n_robots)
            raise ValueError(
                f"actions hold NaN or infinite values (world {k}, robot_{i}: "
                f"{a.reshape(flat)[bad].tolist()})"
            )
        return out

    def step(
        self, actions: np.ndarray, active: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Apply actions (M, N, 2) for 100 ms in every world (or in the worlds where the
        bool mask `active` (M,) is True: the others are left exactly as they are, with
        reward 0 and flags False; for action repeat).

        Returns observations (M, N, 21), rewards (M, N), terminated (M,), truncated (M,)
        and infos (class docstring); finished worlds are reset in the same step.
        """
        if not self._started:
            raise RuntimeError("step() called before reset()")
        targets = self._check_actions(actions)
        m, n = self.num_envs, self.n_robots
        if active is None:
            active = self._all
        else:
            active = np.asarray(active)
            if active.shape != (m,) or active.dtype != np.bool_:
                raise ValueError(f"active must be a bool array of shape ({m},)")
        envs = self.envs
        if self._segment_grids is None:
            self._segment_grids = SegmentGrids.of([e.sonar for e in envs])
        # physics: Pymunk, one space per world
        self._prev_poses = self._poses
        self._poses = poses = self._step_physics(targets, active)
        _add_distance(self._distance, poses, self._prev_poses)  # + 0.0 where idle
        # the RNG draws of each world in the single env's order: odometry, sonar noise, drops
        self._draw(active)
        integrate_batch(
            n,
            active,
            self._estimate,
            self._odom_previous,
            poses,
            self._odom_scale,
            envs[0].odometry._alphas,
            self._noise,
            robot.CONTROL_PERIOD,
            self._velocity,
        )
        g = self._segment_grids
        read_batch(
            poses,
            n,
            active,
            g.segments,
            g.lengths,
            g.cell_start,
            g.cell_items,
            g.offsets,
            g.geometry,
            self._ray_offsets,
            self._sonar_axes,
            self._sonar_twins,
            self._sonar_params,
            self._sonar_noise,
            self._drop,
            self._ranges,
            self._sight,
        )
        if (self._steps >= self._hist_cap).any():
            self._grow_histories()
        step_beams_batch(
            n,
            active,
            self._grids,
            self._origins,
            self._resolution,
            self._starts,
            self._estimate,
            poses,
            self._ranges,
            self._sight,
            self._model.sonar_poses,
            self._model.params,
            self._see_half,
            self._stamps,
            self._stamp_ids,
            self._truths,
            self._explored,
            self._seen_bits,
            self._counts,
            self._est_world,
            self._gains,
            self._hist_pose,
            self._hist_ranges,
            self._steps,
            self._last_used,
            self._echo_points,
            self._first,
        )
        self._explored_free += self._first
        cycles = self._steps - 1  # num_cycles of each world after this step
        infos = self._infos()
        coverage = infos["coverage"]
        col = cycles.max()
        if col > self._coverage_hist.shape[1]:
            grown = np.zeros((m, 2 * self._coverage_hist.shape[1]))
            grown[:, : self._coverage_hist.shape[1]] = self._coverage_hist
            self._coverage_hist = grown
        idle = active is not self._all and not active.all()
        terminated, truncated = np.empty(m, dtype=bool), np.empty(m, dtype=bool)
        raw = self._raw_rewards
        weights, goal = self._tail_params()
        step_tail(active, self._coverage_hist, self._stall_top, self._stall_run,
                  self._stall_longest, STALL_EPSILON, self._wall, self._robot, self._seen,
                  self._gains, self._res2, n, weights, self.reward_config.shared, raw,
                  self.max_cycles, goal, terminated, truncated, coverage,
                  self._steps)  # fmt: skip
        rounded = np.array(self._round(raw.tolist()))
        rewards = np.repeat(rounded, n) if self.reward_config.shared else rounded
        rewards = rewards.reshape(m, n)
        if idle:
            rewards[~active] = 0.0
        merge_every = envs[0].merge_every
        if envs[0].merger is not None and merge_every:
            for k in np.flatnonzero((cycles % merge_every == 0) & active).tolist():
                self.sync(k)._run_merger()
        obs = self._observations()
        done = np.flatnonzero(terminated | truncated)
        if len(done):
            self._autoreset(done.tolist(), obs, infos)
        return obs, rewards, terminated, truncated, infos

    def _tail_params(self) -> tuple[np.ndarray, float]:
        """`step_tail`'s reward weights (coverage, collision, time) and coverage goal (NaN:
        none), from the current `reward_config` and `coverage_goal` (under 1 us a step)."""
        rc, goal = self.reward_config, self.coverage_goal
        weights = np.array([rc.coverage, rc.collision, rc.time], np.float64)
        return weights, math.nan if goal is None else float(goal)

    def _round(self, raw: list[float]) -> list[float]:
        """`RewardConfig.rewards`' rounding, ``round(v, REWARD_DECIMALS) + 0.0``, of each
        value, memoised (a step's rewards take few distinct values)."""
        memo = self._rounded
        if len(memo) > ROUND_MEMO:
            memo.clear()
        out = []
        for v in raw:
            r = memo.get(v)
            if r is None:
                r = memo[v] = round(v, REWARD_DECIMALS) + 0.0
            out.append(r)
        return out

    def _step_physics(self, targets: np.ndarray, active: np.ndarray) -> np.ndarray:
        """`Physics.step` then `Physics.poses` of every active world: the acceleration limits
        in one compiled call, then the same Chipmunk calls in the same order in another
        (`step_spaces`; the cffi loop `_step_physics_python` where that is unsupported)."""
        dt = robot.CONTROL_PERIOD
        idle = active is not self._all and not active.all()
        if idle:
            rows = np.repeat(~active, self.n_robots)
            targets[rows] = self._commands[rows]  # ramping to the command keeps it
            kept = self._commands[rows]
        ramp_commands(
            self._commands,
            targets,
            robot.ACCELERATION * dt,
            robot.DECELERATION * dt,
            robot.TURN_ACCELERATION * dt,
        )
        if idle:
            self._commands[rows] = kept
        if self._chipmunk is not None:
            poses = np.empty_like(self._poses)
            step_spaces(self._chipmunk, self._space_addrs, self._substeps, self._body_addrs,
                        self._control_addrs, active, self._commands, dt, self._poses,
                        poses)  # fmt: skip
            return poses
        return self._step_physics_python(active)

    def _step_physics_python(self, active: np.ndarray) -> np.ndarray:
        """`_step_physics`' Chipmunk calls through Pymunk's cffi `lib`, world by world: where
        `chipmunk.SUPPORTED` is False (the same calls as `step_spaces`)."""
        dt = robot.CONTROL_PERIOD
        commands = self._commands.tolist()
        awake = active.tolist()
        previous = self._poses.tolist()
        get_angle, set_velocity = _cp.cpBodyGetAngle, _cp.cpBodySetVelocity
        set_turn, space_step, get_position = (
            _cp.cpBodySetAngularVelocity,
            _cp.cpSpaceStep,
            _cp.cpBodyGetPosition,
        )
        cos, sin, half_dt, tau, remainder = math.cos, math.sin, 0.5 * dt, math.tau, math.remainder
        out = []
        r = 0
        n = self.n_robots
        for k, env in enumerate(self.envs):
            if not awake[k]:
                out += previous[r : r + n]
                r += n
                continue
            ph = env.physics
            bodies = ph._body_ptrs
            for body, control in zip(bodies, ph._control_ptrs, strict=True):
                v, w = commands[r]
                r += 1
                a = get_angle(body) + half_dt * w
                set_velocity(control, (v * cos(a), v * sin(a)))
                set_turn(control, w)
            h = dt / ph.substeps
            space = ph._space_ptr
            for _ in range(ph.substeps):
                space_step(space, h)
            for body in bodies:
                p = get_position(body)
                out.append((p.x, p.y, remainder(get_angle(body), tau)))
        return np.array(out, dtype=np.float64)

    def _draw(self, active: np.ndarray) -> None:
        """Each active world's draws from its own RNG, in the single env's order (odometry
        normals, sonar normals, dropout uniforms)."""
        n = self.n_robots
        odom, sonar, drop = self._odom_noisy, self._sonar_noisy, self._sonar_dropout
        if not (odom or sonar or drop):
            return
        if not drop:  # normals only: drawn in blocks of DRAW_BLOCK steps (`_block`)
            if self._refill_due:
                self._refill(np.flatnonzero(self._block_used >= DRAW_BLOCK).tolist())
            self._refill_due = take_draws(
                self._block, self._block_used, active, n, odom, self._noise, self._sonar_noise
            )
            return
        noise, sonar_noise, drops = self._noise, self._sonar_noise, self._drop
        awake = active.tolist()
        for k, env in enumerate(self.envs):
            if not awake[k]:
                continue
            rng = env._rng
            rows = slice(k * n, (k + 1) * n)
            if odom:
                noise[rows] = rng.standard_normal((n, 3))
            if sonar:
                sonar_noise[rows] = rng.standard_normal((n, 16))
            drops[rows] = rng.random((n, 16))

    def _refill(self, worlds: list[int]) -> None:
        """Draw the next DRAW_BLOCK steps of normals of `worlds` (one call each: the same
        stream as step by step); keep each RNG's state before it, for `_rewind`."""
        for k in worlds:
            rng = self.envs[k]._rng
            self._block_state[k] = rng.bit_generator.state
            rng.standard_normal(out=self._block[k])  # the same draws as of its shape
            self._block_used[k] = 0

    def _rewind(self, k: int) -> None:
        """Put world k's RNG where a single env's would be: before its block, plus the
        draws its steps used."""
        state = self._block_state[k]
        if state is None:
            return
        rng = self.envs[k]._rng
        rng.bit_generator.state = state
        used = int(self._block_used[k])
        if used:
            rng.standard_normal((used, self._block.shape[2]))
        self._block_state[k] = None
        self._block_used[k] = DRAW_BLOCK
        self._refill_due = True

    def _grow_histories(self) -> None:
        for k in np.flatnonzero(self._steps >= self._hist_cap).tolist():
            mp = self.envs[k].mapper
            mp._hist_pose = np.concatenate([mp._hist_pose, np.zeros_like(mp._hist_pose)], 1)
            mp._hist_ranges = np.concatenate([mp._hist_ranges, np.zeros_like(mp._hist_ranges)], 1)
            self._hist_pose[k] = mp._hist_pose
            self._hist_ranges[k] = mp._hist_ranges
            self._hist_cap[k] = mp._hist_pose.shape[1]

    def _autoreset(self, done: list[int], obs: np.ndarray, infos: dict[str, Any]) -> None:
        m = self.num_envs
        final_obs = np.full(m, None, dtype=object)
        final_info = np.full(m, None, dtype=object)
        mask = np.zeros(m, dtype=bool)
        for k in done:
            env = self.sync(k)
            if env.merger is not None:
                env._run_merger()
            episode = env.episode_metrics()
            last = self.agent_infos(infos, k)
            for info in last.values():
                info[EPISODE_INFO] = dict(episode)
            final_obs[k] = obs[k].copy()
            final_info[k] = last
            mask[k] = True
            r_obs, r_infos = self._reset_world(k, None, None)
            self._coverage_hist[k] = 0.0
            obs[k] = np.stack([r_obs[a] for a in self.possible_agents])
            self._write_infos(infos, k, r_infos)
        infos["final_obs"], infos["_final_obs"] = final_obs, mask
        infos["final_info"], infos["_final_info"] = final_info, mask.copy()

    # ----------------------------------------------------------------- outputs
    def _observations(self) -> np.ndarray:
        obs = _pack_observations(
            self._ranges, self._estimate, self._velocity, self._obs_low, self._obs_high
        )
        return obs.reshape(self.num_envs, self.n_robots, -1)

    def _infos(self) -> dict[str, Any]:
        n = self.n_robots
        coverage, area, explored, false_free, team, step, collisions, walls, distance = step_infos(
            self._counts,
            self._n_free,
            self._explored_free,
            self._wall,
            self._robot,
            self._distance,
            self._steps,
            n,
            self._res2,
        )
        # the single env's NumPy sum: NumPy reduces each row of the C-contiguous (M, N)
        # array with its 1-D pairwise sum, the same rounding (tests/test_vector_env.py, N=9)
        team_distance = distance.sum(1)
        infos: dict[str, Any] = {
            "coverage": coverage,
            "coverage_area": area,
            "explored": explored,
            "false_free": false_free,
            "team_collisions": team,
            "team_distance": team_distance,
            "step": step,
            "collisions": collisions,
            "wall_collisions": walls,
            "distance": distance,
        }
        if self.share_start_poses:
            infos["start_pose"] = np.array(
                [[e._start_pose_in_team_frame(i) for i in range(n)] for e in self.envs]
            )
        return infos

    def _write_infos(self, infos: dict[str, Any], k: int, agent_infos: dict[str, dict]) -> None:
        """Write world k's per-agent info dicts (a reset's) into the info arrays."""
        first = agent_infos[self.possible_agents[0]]
        for key in TEAM_KEYS:
            infos[key][k] = first[key]
        for key in ROBOT_KEYS:
            infos[key][k] = [agent_infos[a][key] for a in self.possible_agents]
        if self.share_start_poses:
            infos["start_pose"][k] = [agent_infos[a]["start_pose"] for a in self.possible_agents]

    def agent_infos(self, infos: dict[str, Any], k: int) -> dict[str, dict]:
        """World k's infos as the single env's per-agent dicts ({agent: {key: value}})."""
        team = {key: infos[key][k].item() for key in TEAM_KEYS}
        out = {}
        for i, agent in enumerate(self.possible_agents):
            info = dict(team)
            for key in ROBOT_KEYS:
                info[key] = infos[key][k, i].item()
            if self.share_start_poses:
                info["start_pose"] = tuple(infos["start_pose"][k, i].tolist())
            out[agent] = info
        return out

    def close(self) -> None:
        """Close every world."""
        for pool in self._pool:
            for env in pool.values():
                env.close()


class _GymFace(VectorEnv):
    """Shared parts of the Gymnasium faces (same-step autoreset)."""

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP, "render_modes": []}

    def __init__(self, num_envs: int, **kwargs: Any) -> None:
        kwargs.pop("max_episode_steps", None)
        self.core = CogMapVectorEnv(num_envs=num_envs, **kwargs)
        self.num_envs = self.core.num_envs
        self.render_mode = None

    def close_extras(self, **kwargs: Any) -> None:
        self.core.close()

    def _final(self, infos: dict[str, Any], final_obs: Any) -> dict[str, Any]:
        if "final_obs" in infos:
            obs = infos["final_obs"]
            for k in np.flatnonzero(infos["_final_obs"]).tolist():
                obs[k] = final_obs(obs[k])
            info = infos["final_info"]
            for k in np.flatnonzero(infos["_final_info"]).tolist():
                info[k] = self._single_info(info[k])
        return infos


class CogMapGymVectorEnv(_GymFace):
    """M one-robot worlds: the vector form of ``cogmap_env/CogMap-v0`` (`CogMapGymEnv`).

    | space | shape | dtype | meaning |
    |---|---|---|---|
    | observation | (M, 21) | float32 | sonar (m), odometry pose (m, rad), speeds |
    | action | (M, 2) | float32 | speed, turn rate fractions in [-1, 1] |

    (Per world the observation and action of `cogmap_env.gym_env.CogMapGymEnv`: 16 sonar
    ranges (m), odometry x, y (m), heading (rad), speed (m/s), turn rate (rad/s); forward
    speed and turn rate as fractions of 0.5 m/s and 100 deg/s.)

    Rewards (M,), terminations and truncations (M,). Infos: the single env's keys as (M,)
    arrays (Gymnasium's vector info layout, with ``_key`` masks); autoreset same-step with
    ``final_obs`` (M,) objects and ``final_info`` (M,) objects, world k's last observation
    (21,) and info dict (with ``"cogmap_episode"``). ``reset(seed=s)`` resets world k with
    seed ``s + k``. Arguments are `CogMapEnv`'s (``n_robots`` fixed to 1).
    """

    def __init__(self, num_envs: int = 1, **kwargs: Any) -> None:
        if kwargs.get("n_robots", 1) != 1:
            raise ValueError("CogMap-v0 has one robot; use CogMapTeam-v0 for several")
        kwargs["n_robots"] = 1
        super().__init__(num_envs, **kwargs)
        one = self.core.single_observation_space
        self.single_observation_space = one
        self.single_action_space = self.core.single_action_space
        self.observation_space = gymnasium.vector.utils.batch_space(one, self.num_envs)
        self.action_space = gymnasium.vector.utils.batch_space(
            self.single_action_space, self.num_envs
        )

    def _infos(self, infos: dict[str, Any]) -> dict[str, Any]:
        out = {}
        mask = np.ones(self.num_envs, dtype=bool)
        for key in TEAM_KEYS:
            out[key], out["_" + key] = infos[key], mask
        for key in ROBOT_KEYS:
            out[key], out["_" + key] = infos[key][:, 0], mask
        if "start_pose" in infos:
            out["start_pose"], out["_start_pose"] = infos["start_pose"][:, 0], mask
        for key in ("final_obs", "_final_obs", "final_info", "_final_info"):
            if key in infos:
                out[key] = infos[key]
        return self._final(out, lambda o: o[0])

    @staticmethod
    def _single_info(agent_infos: dict[str, dict]) -> dict:
        return agent_infos["robot_0"]

    def reset(
        self, *, seed: int | list[int] | None = None, options: dict | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset every world (world k with seed ``seed + k``); observations (M, 21)."""
        obs, infos = self.core.reset(seed=seed, options=options)
        return obs[:, 0], self._infos(infos)

    def step(
        self, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Step every world with actions (M, 2); same-step autoreset."""
        a = np.asarray(actions)
        if a.shape != (self.num_envs, 2):
            raise ValueError(f"actions must have shape ({self.num_envs}, 2), got {a.shape}")
        obs, rewards, term, trunc, infos = self.core.step(a[:, None])
        return obs[:, 0], rewards[:, 0], term, trunc, self._infos(infos)


class CogMapTeamGymVectorEnv(_GymFace):
    """M teams of N robots: the vector form of ``cogmap_env/CogMapTeam-v0``.

    | space | shape | dtype | meaning |
    |---|---|---|---|
    | observation | (M, N, 21) | float32 | each robot's 21 values (see `CogMapGymVectorEnv`) |
    | action | (M, N, 2) | float32 | each robot's speed and turn fractions in [-1, 1] |

    Rewards (M,) are team rewards (the sum of the robots' rewards, as `CogMapTeamGymEnv`);
    infos as `CogMapGymVectorEnv`'s with robot 0's robot keys, plus ``robots``: {agent:
    {key: (M,) array}}; ``final_info[k]`` is the team env's info (robot_0's, with
    ``robots``). Arguments are `CogMapEnv`'s.
    """

    def __init__(self, num_envs: int = 1, **kwargs: Any) -> None:
        super().__init__(num_envs, **kwargs)
        n = self.core.n_robots
        one = self.core.single_observation_space
        self.single_observation_space = spaces.Box(
            np.tile(one.low, (n, 1)), np.tile(one.high, (n, 1)), dtype=np.float32
        )
        self.single_action_space = spaces.Box(-1.0, 1.0, shape=(n, 2), dtype=np.float32)
        self.observation_space = gymnasium.vector.utils.batch_space(
            self.single_observation_space, self.num_envs
        )
        self.action_space = gymnasium.vector.utils.batch_space(
            self.single_action_space, self.num_envs
        )

    def _infos(self, infos: dict[str, Any]) -> dict[str, Any]:
        out: dict[str, Any] = {}
        mask = np.ones(self.num_envs, dtype=bool)
        for key in TEAM_KEYS:
            out[key], out["_" + key] = infos[key], mask
        for key in ROBOT_KEYS:
            out[key], out["_" + key] = infos[key][:, 0], mask
        robots = {}
        for i, agent in enumerate(self.core.possible_agents):
            r: dict[str, Any] = {}
            for key in TEAM_KEYS:
                r[key], r["_" + key] = infos[key], mask
            for key in ROBOT_KEYS:
                r[key], r["_" + key] = infos[key][:, i], mask
            robots[agent] = r
        out["robots"], out["_robots"] = robots, mask
        for key in ("final_obs", "_final_obs", "final_info", "_final_info"):
            if key in infos:
                out[key] = infos[key]
        return self._final(out, lambda o: o)

    @staticmethod
    def _single_info(agent_infos: dict[str, dict]) -> dict:
        info = dict(agent_infos["robot_0"])
        info["robots"] = agent_infos
        return info

    def reset(
        self, *, seed: int | list[int] | None = None, options: dict | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset every world (world k with seed ``seed + k``); observations (M, N, 21)."""
        obs, infos = self.core.reset(seed=seed, options=options)
        return obs, self._infos(infos)

    def step(
        self, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Step every team with joint actions (M, N, 2); same-step autoreset."""
        a = np.asarray(actions)
        shape = (self.num_envs, self.core.n_robots, 2)
        if a.shape != shape:
            raise ValueError(f"actions must have shape {shape}, got {a.shape}")
        obs, rewards, term, trunc, infos = self.core.step(a)
        team = rewards[:, 0].copy()
        for i in range(1, rewards.shape[1]):  # robot by robot, as Python's sum
            team += rewards[:, i]
        return obs, team, term, trunc, self._infos(infos)
