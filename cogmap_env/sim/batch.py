"""Compiled sensor kernels over the robots of many worlds at once (`cogmap_env.vector_env`).

Robots are rows of (M * N, ...) arrays, world-major: rows ``k * N .. k * N + N - 1`` are the
N robots of world k. Each kernel applies the single-world kernel it mirrors to each world's
rows in turn, so every world's numbers are bit-identical to a single env's. They call
`cogmap_env.sim.sonar._read` and `cogmap_env.sim.odometry._integrate` (kernels of the same
folder, `cogmap_env.compiling`).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from cogmap_env import robot
from cogmap_env.sim.chipmunk import call_d_p, call_p_d, call_p_dd, call_v_p, wrap_angle
from cogmap_env.sim.odometry import _integrate
from cogmap_env.sim.raycast import SegmentGrid
from cogmap_env.sim.sonar import SonarRing, _read


class SegmentGrids:
    """The segment grids of M worlds concatenated, with per-world offsets; worlds with the
    same grid (M copies of one world) share one copy, which keeps the sonar's working set
    small.

    Attributes:
        segments: (W, 4) wall segments (m) of the distinct grids, one after another.
        lengths: (W,) their lengths (m).
        cell_start: concatenated CSR starts (local to each grid's items).
        cell_items: concatenated CSR items (indices local to each grid's segments).
        offsets: (M, 6) int64 start of world k's grid in segments, cell_start, cell_items,
            then its stops in the same three.
        geometry: (M, 5) float64 grid origin x, y (m), cell (m), nx, ny.
    """

    def __init__(self, grids: list[SegmentGrid]) -> None:
        distinct: dict[tuple, int] = {}
        kept: list[SegmentGrid] = []
        index = []
        for g in grids:
            key = (g.segments.tobytes(), g.cell_start.tobytes(), g.cell_items.tobytes())
            if key not in distinct:
                distinct[key] = len(kept)
                kept.append(g)
            index.append(distinct[key])
        self.segments = np.ascontiguousarray(np.concatenate([g.segments for g in kept]))
        self.lengths = np.concatenate([g.lengths for g in kept])
        self.cell_start = np.concatenate([g.cell_start for g in kept]).astype(np.int64)
        self.cell_items = np.concatenate([g.cell_items for g in kept]).astype(np.int64)
        sizes = np.array(
            [[len(g.segments), len(g.cell_start), len(g.cell_items)] for g in kept],
            dtype=np.int64,
        )
        bounds = np.zeros((len(kept) + 1, 3), dtype=np.int64)
        np.cumsum(sizes, axis=0, out=bounds[1:])
        rows = np.array(index, dtype=np.int64)
        self.offsets = np.concatenate([bounds[rows], bounds[rows + 1]], axis=1)
        self.geometry = np.array(
            [[g.origin[0], g.origin[1], g.cell, g.shape[0], g.shape[1]] for g in grids],
            dtype=np.float64,
        )

    @classmethod
    def of(cls, rings: list[SonarRing]) -> SegmentGrids:
        """The grids of M worlds' sonar rings."""
        return cls([ring.grid for ring in rings])


@numba.njit(cache=True)
def read_batch(
    poses,
    n_robots,
    active,
    segments,
    lengths,
    cell_start,
    cell_items,
    offsets,
    geometry,
    offsets_ray,
    axes,
    twins,
    params,
    noise,
    drop,
    ranges_out,
    sight_out,
):
    """Sonar readings of every robot of every active world: `_read` on each world's rows.

    active (M,) bool: worlds to read (the others' rows are left as they are); poses
    (M * N, 3) true poses (m, rad); `segments`, `lengths`, `cell_start`, `cell_items`,
    `offsets`, `geometry` the worlds' `SegmentGrids`; `offsets_ray`, `axes`, `twins` and
    `params` a `SonarRing`'s ray offsets, axis directions, twins and 9 parameters (the
    grid's origin and cell are replaced by each world's `geometry` row); `noise` / `drop`
    (M * N, 16) draws or empty (0, 0); fills `ranges_out` and `sight_out` (M * N, 16) (m).
    """
    m = geometry.shape[0]
    noisy = noise.shape[0] > 0
    dropping = drop.shape[0] > 0
    p = params.copy()
    for w in range(m):
        if not active[w]:
            continue
        r0 = w * n_robots
        r1 = r0 + n_robots
        s0, s1 = offsets[w, 0], offsets[w, 3]
        c0, c1 = offsets[w, 1], offsets[w, 4]
        i0, i1 = offsets[w, 2], offsets[w, 5]
        statics = (
            robot.SONAR_POSES,
            offsets_ray,
            robot.FOOTPRINT,
            segments[s0:s1],
            cell_start[c0:c1],
            cell_items[i0:i1],
            lengths[s0:s1],
            axes,
            twins,
        )
        p[2] = geometry[w, 0]
        p[3] = geometry[w, 1]
        p[4] = geometry[w, 2]
        nx = int(geometry[w, 3])
        ny = int(geometry[w, 4])
        nz = noise[r0:r1] if noisy else noise
        dr = drop[r0:r1] if dropping else drop
        out = _read(poses[r0:r1], statics, p, nx, ny, nz, dr, sight_out[r0:r1])
        ranges_out[r0:r1] = out


@numba.njit(cache=True)
def ramp_commands(commands, targets, up, down, turn):
    """Advance commands (R, 2) (m/s, rad/s) toward targets (R, 2) within the acceleration
    steps, as `cogmap_env.sim.physics._ramp` does robot by robot (up: speeding up, down:
    slowing down (m/s per step), turn (rad/s per step))."""
    for r in range(commands.shape[0]):
        for j in range(2):
            current = commands[r, j]
            target = targets[r, j]
            if j == 0:
                step = up if abs(target) > abs(current) and target * current >= 0.0 else down
            else:
                step = turn
            commands[r, j] = current + min(max(target - current, -step), step)


@numba.njit(cache=True)
def integrate_batch(
    n_robots, active, estimate, previous, current, scale, alphas, noise, dt, velocity
):
    """`cogmap_env.sim.odometry._integrate` on the rows of each active world (M * N rows;
    `noise` (M * N, 3) standard normal draws or empty (0, 3)); dt in seconds."""
    noisy = noise.shape[0] > 0
    for w in range(active.shape[0]):
        if not active[w]:
            continue
        r0 = w * n_robots
        r1 = r0 + n_robots
        nz = noise[r0:r1] if noisy else noise
        _integrate(
            estimate[r0:r1],
            previous[r0:r1],
            current[r0:r1],
            scale[r0:r1],
            alphas,
            nz,
            dt,
            velocity[r0:r1],
        )


@numba.njit(cache=True)
def step_spaces(functions, spaces, substeps, bodies, controls, active, commands, dt, previous,
                out):  # fmt: skip
    """`cogmap_env.sim.physics.Physics.step` then `Physics.poses` of every active world: the
    same Chipmunk calls in the same order (`cogmap_env.sim.chipmunk`).

    functions (5,) int64: the addresses of `cogmap_env.sim.chipmunk.FUNCTION_NAMES`;
    spaces (M,) and substeps (M,): each world's ``cpSpace`` address and physics substeps;
    bodies, controls (M * N,): each robot's body and control body addresses; commands
    (M * N, 2) forward speed (m/s) and turn rate (rad/s) after the acceleration limits;
    dt (s) the control period. Fills out (M * N, 3) with the true poses x, y (m), theta
    (rad, wrapped to [-pi, pi]); idle worlds (`active` False) are not stepped and keep
    their `previous` (M * N, 3) poses.
    """
    get_angle, set_velocity, set_turn = functions[0], functions[1], functions[2]
    space_step, get_position = functions[3], functions[4]
    n = bodies.shape[0] // spaces.shape[0]
    half_dt = 0.5 * dt
    for w in range(spaces.shape[0]):
        r0 = w * n
        if not active[w]:
            for r in range(r0, r0 + n):
                out[r, 0] = previous[r, 0]
                out[r, 1] = previous[r, 1]
                out[r, 2] = previous[r, 2]
            continue
        for r in range(r0, r0 + n):
            v = commands[r, 0]
            turn = commands[r, 1]
            a = call_d_p(get_angle, bodies[r]) + half_dt * turn
            call_p_dd(set_velocity, controls[r], v * math.cos(a), v * math.sin(a))
            call_p_d(set_turn, controls[r], turn)
        h = dt / substeps[w]
        for _ in range(substeps[w]):
            call_p_d(space_step, spaces[w], h)
        for r in range(r0, r0 + n):
            x, y = call_v_p(get_position, bodies[r])
            out[r, 0] = x
            out[r, 1] = y
            out[r, 2] = wrap_angle(call_d_p(get_angle, bodies[r]))


@numba.njit(cache=True)
def take_draws(block, used, active, n_robots, odom, noise_out, sonar_out):
    """Each world's next step of drawn normals from its block: world k's row
    ``block[k, used[k]]`` holds 3 N odometry normals (when `odom`) then 16 N sonar normals
    (the rest), copied into noise_out (M * N, 3) and sonar_out (M * N, 16) (those of an
    empty (0, ...) array are skipped); used[k] advances where active (M,) is True. Returns
    whether some world has now used its whole block (`CogMapVectorEnv._refill`)."""
    size = block.shape[1]
    odom_cols = 3 * n_robots if odom else 0
    due = False
    for w in range(block.shape[0]):
        row = block[w, used[w]]
        if noise_out.shape[0] > 0:
            for i in range(n_robots):
                for j in range(3):
                    noise_out[w * n_robots + i, j] = row[3 * i + j]
        if sonar_out.shape[0] > 0:
            for i in range(n_robots):
                for j in range(16):
                    sonar_out[w * n_robots + i, j] = row[odom_cols + 16 * i + j]
        if active[w]:
            used[w] += 1
        due = due or used[w] >= size
    return due
