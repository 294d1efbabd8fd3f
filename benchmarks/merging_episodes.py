"""Robot maps from real env episodes for the merging benchmark, cached on disk (npz + json).

Each episode runs the paper agent (2-3 robots, sampled start poses) and keeps per robot:
its cognitive map as a merge input (corner graph, edge points, trail), the env's grid
rebuilt for merging (``robot_map_model.MergingConeModel``: occupied / free cell centres) and
the metric mapper's own grid (``MetricMapper.robot_maps()``, BeamModel), with the true start
poses. ``episode_specs()`` lists the worlds: built-in, generated rooms / obstacles / maze,
bundled maps, and the hard worlds (symmetric rooms, shared outer walls);
``calibration_specs()`` other worlds, for calibrating thresholds. A cached episode's name
carries a fingerprint of the mapping team and of the code that makes the episode (the
package outside ``merging/``), so a changed agent or env is run again, not read stale.

    .venv/bin/python benchmarks/merging_episodes.py [--cache DIR] [--workers 1] [--calibration]
"""

from __future__ import annotations

import argparse
import hashlib
import json
import multiprocessing
import time
from pathlib import Path

import networkx as nx
import numpy as np

import cogmap_env
from cogmap_env.agents import make_policy
from cogmap_env.merging.hard_worlds import random_interior, same_outer_walls, symmetric_room
from cogmap_env.merging.inputs import MergeInput, cognitive_map_merge_input
from cogmap_env.metric.robot_map_model import mapper_robot_maps

CACHE = Path("/tmp/cogmap_merging_cache")
#: The team that maps (``make_policy`` spec); another one needs its own cache directory.
POLICY = "paper"
#: The 8-robot episode of the merge_all timing.
EIGHT_ROBOTS = ("generated:rooms", 7, 8, 2000)


def episode_specs() -> list[tuple[str, int, int, int]]:
    """(world spec, world seed, robots, steps) of the benchmark episodes."""
    n = lambda s: 2 if s % 3 == 2 else 3  # noqa: E731
    out = [("paper_two_robots", s, n(s), 3000) for s in range(4)]
    out += [("paper_single", s, 2, 2000) for s in range(2)]
    out += [("ros_turtlebot3_world", s, n(s), 2000) for s in range(2)]
    for fam, seeds in (("rooms", 6), ("obstacles", 6), ("maze", 4)):
        out += [(f"generated:{fam}", s, n(s), 3000) for s in range(seeds)]
    out += [("aws_small_house", s, 3, 3000) for s in range(2)]
    out += [("aws_bookstore", s, 3, 3000) for s in range(2)]
    out += [(f"hard:sym2:{s}", s, n(s), 3000) for s in range(4)]
    out += [(f"hard:sym4:{s}", s, n(s), 3000) for s in range(4)]
    out += [(f"hard:outer:{v}", v, 3, 3000) for v in range(4)]
    return out


def calibration_specs() -> list[tuple[str, int, int, int]]:
    """Episodes of other worlds (other seeds, random interiors of the shared outer walls, the
    bundled maps the benchmark does not use) for calibrating the merge thresholds, so that
    the benchmark's worlds only measure them."""
    n = lambda s: 2 if s % 3 == 2 else 3  # noqa: E731
    out = [(f"hard:sym2:{s}", s, n(s), 3000) for s in range(10, 18)]
    out += [(f"hard:sym4:{s}", s, n(s), 3000) for s in range(10, 18)]
    out += [(f"hard:random:{s}", s, n(s), 3000) for s in range(10, 18)]
    for fam in ("obstacles", "rooms", "maze"):
        out += [(f"generated:{fam}", s, n(s), 3000) for s in range(10, 20)]
    out += [(name, s, 3, 3000) for name in ("nav2_depot", "nav2_warehouse") for s in (0, 1)]
    return out


def make_world(spec: str):
    """A world spec of the catalogue, or hard:sym2:S, hard:sym4:S, hard:outer:V,
    hard:random:S (``hard_worlds.random_interior``)."""
    if spec.startswith("hard:"):
        _, kind, k = spec.split(":")
        if kind == "outer":
            return same_outer_walls(int(k))
        if kind == "random":
            return random_interior(int(k))
        return symmetric_room(int(kind[-1]), int(k))
    return spec


def _graph_dict(g: nx.Graph) -> dict:
    return {
        "theta": g.graph.get("theta"),
        "nodes": [[int(n), *d["pos"], d["kind"], d.get("obstacle")] for n, d in g.nodes(data=True)],
        "edges": [[int(u), int(v), d.get("length")] for u, v, d in g.edges(data=True)],
    }


def _graph(d: dict) -> nx.Graph:
    g = nx.Graph() if d["theta"] is None else nx.Graph(theta=d["theta"])
    for n, x, y, kind, obstacle in d["nodes"]:
        g.add_node(n, pos=(x, y), kind=kind, obstacle=obstacle)
    for u, v, length in d["edges"]:
        g.add_edge(u, v, length=length)
    return g


_FINGERPRINTS: dict[str, str] = {}


def _fingerprint() -> str:
    """8 hex digits of the team spec and of the package's sources outside ``merging/``."""
    if POLICY not in _FINGERPRINTS:
        root = Path(cogmap_env.__file__).resolve().parent
        digest = hashlib.sha1(POLICY.encode())
        for path in sorted(root.rglob("*.py")):
            if "merging" not in path.relative_to(root).parts:
                digest.update(path.read_bytes())
        _FINGERPRINTS[POLICY] = digest.hexdigest()[:8]
    return _FINGERPRINTS[POLICY]


def _name(spec: tuple) -> str:
    return "_".join(str(v) for v in spec).replace(":", "-") + "_" + _fingerprint()


def run_episode(spec: tuple, cache: Path = CACHE) -> Path:
    """Run one episode and write its maps to ``cache``; returns the json path."""
    world, seed, n, steps = spec
    path = cache / f"{_name(spec)}.json"
    if path.exists():
        return path
    t0 = time.perf_counter()
    env = cogmap_env.parallel_env(
        world=make_world(world), world_seed=seed, n_robots=n, max_cycles=steps, random_starts=True
    )
    team = make_policy(POLICY)
    obs, infos = env.reset(seed=100 + seed)
    team.reset(seed)
    u = env.unwrapped
    arrays, snaps = {}, []
    while env.agents:
        obs, _, _, _, infos = env.step(team.act(obs, infos))
        if u.num_cycles in (steps // 2, steps):
            grids = mapper_robot_maps(u.mapper)
            beams = u.mapper.robot_maps()
            robots = []
            for i, cmap in enumerate(team.maps().values()):
                m, k = cognitive_map_merge_input(cmap), f"{len(snaps)}_{i}"
                arrays[f"c{k}_occ"], arrays[f"c{k}_free"] = m.occupied, m.free
                arrays[f"c{k}_trail"] = m.trail
                arrays[f"g{k}_occ"] = grids[i].occupied_points()
                arrays[f"g{k}_free"] = grids[i].free_points()
                arrays[f"b{k}_occ"] = beams[i].occupied_points()
                arrays[f"b{k}_free"] = beams[i].free_points()
                robots.append({"graph": _graph_dict(m.corner_graph), "res": m.resolution,
                               "grid_res": grids[i].resolution,
                               "beam_res": beams[i].resolution})  # fmt: skip
            snaps.append({"step": u.num_cycles, "robots": robots})
    np.savez_compressed(cache / f"{_name(spec)}.npz", **arrays)
    meta = {
        "spec": list(spec),
        "starts": u.start_poses.tolist(),
        "snapshots": snaps,
        "coverage": float(u.mapper.coverage),
        "seconds": time.perf_counter() - t0,
    }
    path.write_text(json.dumps(meta))
    return path


def load_episode(path: Path) -> list[dict]:
    """An episode's snapshots: ``cmaps`` (MergeInput per robot), ``grids`` ((occupied, free,
    resolution) per robot, corner graphs to be built), ``beam_grids`` (the same for the
    mapper's BeamModel grids; empty in older caches), ``starts``, ``world``, ``step``."""
    meta = json.loads(path.read_text())
    arr = np.load(path.with_suffix(".npz"), allow_pickle=False)
    out = []
    for j, snap in enumerate(meta["snapshots"]):
        cmaps, grids, beams = [], [], []
        for i, r in enumerate(snap["robots"]):
            k = f"{j}_{i}"
            g = _graph(r["graph"])
            occ, free = arr[f"c{k}_occ"], arr[f"c{k}_free"]
            trail = arr.get(f"c{k}_trail", None)
            cmaps.append(MergeInput(g, occ, free, r["res"], "cognitive_map", trail))
            grids.append((arr[f"g{k}_occ"], arr[f"g{k}_free"], r["grid_res"]))
            if f"b{k}_occ" in arr:
                beams.append((arr[f"b{k}_occ"], arr[f"b{k}_free"], r["beam_res"]))
        out.append(
            {
                "spec": meta["spec"],
                "world": meta["spec"][0],
                "step": snap["step"],
                "starts": np.array(meta["starts"]),
                "cmaps": cmaps,
                "grids": grids,
                "beam_grids": beams,
            }
        )
    return out


def set_policy(spec: str) -> None:
    """Map with the team ``spec`` (``make_policy``) from now on, in worker processes too."""
    global POLICY
    POLICY = spec


def _run(spec: tuple) -> str:
    return str(run_episode(tuple(spec)))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cache", type=Path, default=CACHE)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--calibration", action="store_true", help="the calibration episodes")
    ap.add_argument("--policy", default=POLICY, help="e.g. paper?sensor_model=network")
    args = ap.parse_args()
    set_policy(args.policy)
    args.cache.mkdir(parents=True, exist_ok=True)
    specs = calibration_specs() if args.calibration else episode_specs()
    if args.workers > 1:
        with multiprocessing.Pool(args.workers, set_policy, (args.policy,)) as pool:
            for p in pool.imap_unordered(_run, specs):
                print(p, flush=True)
    else:
        for s in specs:
            print(run_episode(s, args.cache), flush=True)


if __name__ == "__main__":
    main()


def wall_points(world_spec: str, seed: int, step: float = 0.05) -> np.ndarray:
    """Points every ``step`` m along the world's solid boundaries (world frame)."""
    from cogmap_env.worlds.catalog import load_world

    w = load_world(make_world(world_spec), seed)
    out = []
    for x0, y0, x1, y1 in w.segments:
        n = max(2, int(np.ceil(np.hypot(x1 - x0, y1 - y0) / step)) + 1)
        t = np.linspace(0.0, 1.0, n)[:, None]
        out.append(np.column_stack([x0 + t[:, 0] * (x1 - x0), y0 + t[:, 0] * (y1 - y0)]))
    return np.vstack(out)


def map_in_world(occupied: np.ndarray, start_pose, walls: np.ndarray):
    """Where a robot's map really lies in the world: its start pose refined by ICP of its
    walls onto the true walls (odometry drift and the first heading estimate turn a map's
    frame a few degrees off the start pose; merges are judged against this placement)."""
    from cogmap_env.merging.icp import IcpTarget, icp

    start = tuple(float(v) for v in start_pose)
    if len(occupied) < 10:
        return start
    placed = icp(IcpTarget(walls), occupied[:: max(1, len(occupied) // 1500)], start, 0.8, 0.15)
    return placed.transform
