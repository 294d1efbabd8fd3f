"""Topological merging on real env maps: episode report, accepted and refused merges, N robots.

The env-level cases use the "ideal" sonar and no odometry noise: the env's per-robot grids
(plain cone model) of the default Pioneer sonar are too poor to merge. Grids rebuilt for
merging with ``robot_map_model.MergingConeModel`` from the same readings do merge (the
default-sensor cases below; benchmarks/merging.py reports the rates). Whatever the maps, a
merge is right or refused with a reason: a symmetric room's twin makes it ambiguous.
"""

from __future__ import annotations

import numpy as np
import pytest

import cogmap_env
from cogmap_env.agents import make_policy
from cogmap_env.merging import (
    as_merge_input,
    merge,
    save_merge_figure,
    true_relative_transform,
)
from cogmap_env.merging.geometry import transform_error
from cogmap_env.metric.occupancy import ConeModel, OccupancyGrid
from cogmap_env.metric.robot_map_model import mapper_robot_maps
from cogmap_env.metric.topological_merger import TopologicalMerger


def run(world: str, policy: str, n_robots: int, cycles: int, starts=None, **kwargs):  # noqa: ANN001
    """One episode (from `starts`, (N, 3) world poses, if given); returns the env
    (unwrapped) and the last step's episode info."""
    env = cogmap_env.parallel_env(world=world, n_robots=n_robots, max_cycles=cycles, **kwargs)
    team = make_policy(policy)
    obs, infos = env.reset(seed=0, options=None if starts is None else {"start_poses": starts})
    team.reset(0)
    while env.agents:
        obs, _, _, _, infos = env.step(team.act(obs, infos))
    return env.unwrapped, next(iter(infos.values()))["cogmap_episode"]


@pytest.fixture(scope="module")
def paper_episode():
    return run(
        "paper_two_robots", "wall", 2, 2000, odometry="none", sonar="ideal", merge="topological"
    )


@pytest.fixture(scope="module")
def other_world_maps():
    env, _ = run("generated:obstacles", "frontier", 2, 1500, world_seed=0)
    return env.robot_maps()


@pytest.fixture(scope="module")
def pioneer_maps():
    """Default Pioneer sonar, exact odometry, wall follower: grids rebuilt for merging.

    The follower as before issue 17's stall fixes (no stuck recovery, no widening, the old
    re-aim) drives the paths these maps were measured on; with them robot 1 backs off a
    jamb and the pair's acceptance index falls below 0.955: the merge refuses, never errs."""
    starts = [[4.65, 6.25, np.pi / 2], [11.35, 0.65, np.pi / 2]]
    policy = "wall?stuck_steps=0&widen=0&open_aim=0"
    env, _ = run("generated:obstacles", policy, 2, 2000, starts, world_seed=0, odometry="none")
    return env, mapper_robot_maps(env.mapper)


def test_default_sonar_pair_merges_with_merging_model(pioneer_maps) -> None:
    env, (a, b) = pioneer_maps
    res = merge(a, b)
    assert res.accepted, res.reason
    truth = true_relative_transform(env.start_poses[0], env.start_poses[1])
    dist, ang = transform_error(res.transform, truth, b.occupied_points().mean(axis=0))
    assert dist < 0.2 and np.rad2deg(ang) < 3.0


def test_default_sonar_maps_of_different_worlds_are_refused(pioneer_maps) -> None:
    env, _ = run("paper_two_robots", "frontier", 2, 1500, odometry="pioneer", sonar="pioneer")
    other = mapper_robot_maps(env.mapper)
    _, maps = pioneer_maps
    for a, b in ((maps[0], other[1]), (other[0], maps[1])):
        res = merge(a, b)
        assert not res.accepted, res.reason


def test_episode_reports_topological_merge(paper_episode) -> None:
    """The paper's case: robot_1 starts facing pi, so its map is B rotated by 180 deg. The
    wall follower maps the outer walls of a nearly 2-fold symmetric room, so the 180 deg twin
    of that transform explains the maps nearly as well: the merge is right or refused as
    ambiguous, naming the twin, never wrong."""
    env, ep = paper_episode
    for key in ("known_pose_coverage", "merge_coverage", "merge_errors", "merge_seconds"):
        assert key in ep
    merged = env.merger.last_map
    assert isinstance(merged, OccupancyGrid) and merged.shape == env.truth.labels.shape
    for dist, deg in ep["merge_errors"].values():
        assert dist < 0.5 and deg < 5.0
    pair = env.merger.last_result.pairwise[(0, 1)]
    if ep["merge_accepted"] == 1.0:
        assert ep["merge_accepted_robots"] == [0, 1] and ep["merge_unmerged"] == []
        assert abs(abs(ep["merge_transforms"][1][2]) - np.pi) < np.deg2rad(5.0)
        assert abs(ep["merge_coverage"] - ep["known_pose_coverage"]) < 0.08
    else:
        assert ep["merge_accepted_robots"] == [0] and ep["merge_errors"] == {}
        assert pair.reason.startswith("ambiguous") and "180 deg" in pair.reason, pair.reason
        # the best transform itself is the right one: the twin only ties with it
        truth = true_relative_transform(env.start_poses[0], env.start_poses[1])
        b = mapper_robot_maps(env.mapper)[1]
        dist, ang = transform_error(pair.transform, truth, b.occupied_points().mean(axis=0))
        assert dist < 0.5 and np.rad2deg(ang) < 5.0


def test_two_robot_grids_merge_directly(paper_episode, tmp_path) -> None:
    env, _ = paper_episode
    a, b = mapper_robot_maps(env.mapper, ConeModel())  # the plain cone model's grids
    assert as_merge_input(a).source == "grid"
    truth = true_relative_transform(env.start_poses[0], env.start_poses[1])
    for res in (merge(*env.robot_maps()), merge(a, b)):  # BeamModel and cone-model grids
        assert res.reason
        if res.accepted:  # refused or right
            dist, ang = transform_error(res.transform, truth, b.occupied_points().mean(axis=0))
            assert dist < 0.5 and np.rad2deg(ang) < 5.0
    path = save_merge_figure(res, a, b, tmp_path / "merge.png")
    assert path.stat().st_size > 10_000


def test_maps_of_different_worlds_are_refused(paper_episode, other_world_maps) -> None:
    env, _ = paper_episode
    paper = env.robot_maps()
    for a, b in ((paper[0], other_world_maps[1]), (other_world_maps[0], paper[1])):
        res = merge(a, b)
        assert not res.accepted, res.reason


def test_failed_merge_contributes_nothing(paper_episode, other_world_maps) -> None:
    env, _ = paper_episode
    maps = [env.robot_maps()[0], other_world_maps[1]]
    report = TopologicalMerger().evaluate(maps, env.start_poses, env.truth)
    assert report["merge_accepted"] == 0.5 and report["merge_errors"] == {}
    alone = TopologicalMerger().evaluate(maps[:1], env.start_poses[:1], env.truth)
    assert alone["merge_accepted"] == 1.0  # one robot: trivially merged
    assert report["merge_coverage"] == pytest.approx(alone["merge_coverage"])


def test_three_robots_are_never_placed_wrongly() -> None:
    env, ep = run(
        "paper_two_robots", "wall", 3, 2000, odometry="none", sonar="ideal", merge="topological"
    )
    assert 0 in ep["merge_accepted_robots"]
    for i in set(ep["merge_accepted_robots"]) - {0}:
        dist, deg = ep["merge_errors"][i]
        assert dist < 0.5 and deg < 5.0, env.merger.last_result.pairwise
    for pair in env.merger.last_result.pairwise.values():
        assert pair.reason
