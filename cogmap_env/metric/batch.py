"""The metric mapper's step over many worlds in one compiled call (`cogmap_env.vector_env`).

`step_beams_batch` applies `cogmap_env.metric.beam_model.step_beams` (one world's mapper
step; as `step_beams_buffered`, with scratch arrays allocated once per call) to each of M
worlds, whose arrays of differing shapes (merged log-odds, truth, explored bits, ray
stamps, histories) come in numba typed lists and whose small state (label counts, poses,
gains) lies in world-major (M * N, ...) rows. Each world's numbers
are those of its own `MetricMapper.update`.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from cogmap_env.metric.beam_model import (
    SOLID_FREE,
    SOLID_OCCUPIED,
    net_count,
    step_beams_buffered,
    step_scratch,
)


@numba.njit(cache=True)
def step_beams_batch(
    n_robots,
    active,
    grids,
    origins,
    res,
    starts,
    odom,
    true_poses,
    ranges,
    sight,
    sonar_poses,
    p,
    see_half,
    stamps,
    stamp_ids,
    truths,
    explored,
    seen_bits,
    counts,
    est_out,
    gains_out,
    hist_pose,
    hist_ranges,
    steps,
    last_used,
    echo_points,
    first_out,
):
    """One mapper step in each active world of M (see the module docstring).

    active (M,) bool: the worlds to step (the others are left as they are);
    grids, stamps, truths, explored, seen_bits, hist_pose, hist_ranges, echo_points: typed
    lists of M arrays;
    origins (M, 2) merged-grid origins (m); res the cell size (m); starts, odom,
    true_poses, est_out, last_used (M * N, 3); ranges, sight (M * N, 16) (m); stamp_ids
    (M, 1); counts (M, N_COUNTS); gains_out (M * N,) int64 (cells); steps (M,) each
    world's step index t (then advanced by one); first_out (M,) gets the reachable free
    cells each world saw first.
    """
    spans, mates, matched = step_scratch(p, res, n_robots)
    for w in range(origins.shape[0]):
        if not active[w]:
            first_out[w] = 0
            continue
        r0 = w * n_robots
        r1 = r0 + n_robots
        first_out[w] = step_beams_buffered(
            grids[w],
            origins[w, 0],
            origins[w, 1],
            res,
            starts[r0:r1],
            odom[r0:r1],
            true_poses[r0:r1],
            ranges[r0:r1],
            sight[r0:r1],
            sonar_poses,
            p,
            see_half,
            stamps[w],
            stamp_ids[w],
            truths[w],
            explored[w],
            seen_bits[w],
            counts[w],
            est_out[r0:r1],
            gains_out[r0:r1],
            hist_pose[w],
            hist_ranges[w],
            steps[w],
            last_used[r0:r1],
            echo_points[w],
            spans,
            mates,
            matched,
        )
        steps[w] += 1


@numba.njit(cache=True)
def step_rewards(gains, res2, new_collisions, n_robots, coverage, collision, time, shared, out):
    """Unrounded rewards as `RewardConfig.rewards` computes them, for M worlds.

    gains (M * N,) int64 cells; res2 the cell area (m^2); new_collisions (M * N,) int64;
    shared: out (M,) gets coverage * sum(gains) - collision * sum(new) - time per world;
    else out (M * N,) per robot coverage * gain - collision * new - time. Sums run robot
    by robot, as Python's ``sum`` does.
    """
    m = gains.shape[0] // n_robots
    for w in range(m):
        if shared:
            g = 0.0
            c = 0
            for i in range(w * n_robots, (w + 1) * n_robots):
                g += gains[i] * res2
                c += new_collisions[i]
            out[w] = coverage * g - collision * np.float64(c) - time
        else:
            for i in range(w * n_robots, (w + 1) * n_robots):
                out[i] = (
                    coverage * (gains[i] * res2) - collision * np.float64(new_collisions[i]) - time
                )


@numba.njit(cache=True)
def step_infos(counts, n_free, explored_free, walls, robots, distance, steps, n_robots, res2):
    """The per-step infos of M worlds, computed as `MetricMapper`'s properties and
    `CogMapEnv._infos` compute them: coverage, coverage_area (m^2), explored, false_free,
    step (M,); team_collisions (M,) int64; collisions, wall_collisions (M, N) int64;
    distance (M, N) (m). The team distance is left to NumPy (the single env's sum)."""
    m = counts.shape[0]
    coverage = np.empty(m)
    area = np.empty(m)
    explored = np.empty(m)
    false_free = np.empty(m)
    team = np.empty(m, np.int64)
    step = np.empty(m, np.int64)
    collisions = np.empty((m, n_robots), np.int64)
    wall = np.empty((m, n_robots), np.int64)
    dist = np.empty((m, n_robots))
    for w in range(m):
        net = max(net_count(counts[w]), 0)
        free = n_free[w]
        coverage[w] = net / free if free else 0.0
        area[w] = net * res2
        explored[w] = explored_free[w] / free if free else 0.0
        labelled = counts[w, SOLID_FREE] + counts[w, SOLID_OCCUPIED]
        false_free[w] = counts[w, SOLID_FREE] / labelled if labelled else 0.0
        step[w] = steps[w] - 1
        total = 0
        for i in range(n_robots):
            r = w * n_robots + i
            wall[w, i] = walls[r]
            collisions[w, i] = walls[r] + robots[r]
            total += collisions[w, i]
            dist[w, i] = distance[r]
        team[w] = total
    return coverage, area, explored, false_free, team, step, collisions, wall, dist


@numba.njit(cache=True)
def scale_actions(actions, v_max, w_max, out):
    """out (R, 2) = actions (R, 2) clipped to [-1, 1] and scaled by (v_max, w_max) (m/s,
    rad/s); returns the first row holding NaN or inf, or -1."""
    for r in range(actions.shape[0]):
        v = np.float64(actions[r, 0])
        w = np.float64(actions[r, 1])
        if not (math.isfinite(v) and math.isfinite(w)):
            return r
        out[r, 0] = min(max(v, -1.0), 1.0) * v_max
        out[r, 1] = min(max(w, -1.0), 1.0) * w_max
    return -1


@numba.njit(cache=True)
def step_tail(
    active,
    hist,
    stalls,
    stall_run,
    stall_longest,
    stall_eps,
    walls,
    robots,
    seen,
    gains,
    res2,
    n_robots,
    weights,
    shared,
    raw,
    max_cycles,
    goal,
    terminated,
    truncated,
    coverage,
    steps,
):
    """The per-world bookkeeping of `CogMapVectorEnv.step` after the mapper, as its NumPy
    form did it: coverage history, stall counts, new collisions, unrounded rewards, flags.

    active (M,) bool: worlds stepped; hist (M, H) coverage per cycle (column steps - 2
    gets this step's `coverage` (M,)); stalls (M,) best coverage, stall_run and
    stall_longest (M,) int64 the current and longest run without a gain over best +
    stall_eps; walls, robots, seen
    (M * N,) int64 collision counts (seen becomes walls + robots); gains (M * N,) int64
    cells; weights (3,) the reward's coverage, collision and time weights; raw gets the
    unrounded rewards (`step_rewards`); terminated, truncated (M,) bool: coverage >= goal
    (NaN: no goal), cycles (steps - 1) >= max_cycles and not terminated, both False where
    idle."""
    m = active.shape[0]
    new = np.empty(walls.shape[0], np.int64)
    for r in range(walls.shape[0]):
        c = walls[r] + robots[r]
        new[r] = c - seen[r]
        seen[r] = c
    step_rewards(gains, res2, new, n_robots, weights[0], weights[1], weights[2], shared, raw)
    for w in range(m):
        if not active[w]:
            terminated[w] = truncated[w] = False
            continue
        c = coverage[w]
        hist[w, steps[w] - 2] = c
        if c > stalls[w] + stall_eps:
            stalls[w] = c
            stall_run[w] = 0
        else:
            stall_run[w] += 1
        stall_longest[w] = max(stall_longest[w], stall_run[w])
        terminated[w] = c >= goal
        truncated[w] = steps[w] - 1 >= max_cycles and not terminated[w]
