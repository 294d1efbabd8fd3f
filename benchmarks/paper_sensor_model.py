"""The paper agent with each local-grid sensor model (printed, not asserted).

Per episode (2 robots, same world, seed and start poses for every model; the built-in
worlds with reset seeds 0 .. --env-seeds - 1, the generated ones with reset seed 0): the env's
``coverage`` and ``map_coverage`` at the end, the median error (m) of the final maps' convex
corners to the nearest true corner (maps placed by the true start poses), and the cost (us)
of one local-grid update on the episode's own scans (best of 5 passes over the first 300
scans of robot 0, replayed through a fresh grid, every model in turn on the same scans, so
that the models are timed under the same load). Means per world family and over all.

    .venv/bin/python benchmarks/paper_sensor_model.py [--models cone,network] [--steps 3000]
        [--world-seeds 3] [--json out.jsonl]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

import cogmap_env
from cogmap_env.agents.paper import PaperAgent, PaperConfig, PaperRobot
from cogmap_env.mapping.cognitive_map import CognitiveMap, named_sensor_model
from cogmap_env.mapping.local_grid import LocalGrid
from cogmap_env.mapping.sensor_network import SensorNetwork
from cogmap_env.observation import POSE, SONAR

sys.path.insert(0, str(Path(__file__).resolve().parent))
from paper_agent import _corner_error as corner_error  # noqa: E402  (the same per-episode median)

BUILT_IN = ["paper_single", "paper_two_robots"]
FAMILIES = ["generated:obstacles", "generated:rooms", "generated:maze"]


def sensor_model(name: str):
    """A sensor model by name (`named_sensor_model`) or a network's .npz path."""
    return SensorNetwork.load(name) if name.endswith(".npz") else named_sensor_model(name)


def make_team(model: str) -> PaperAgent:
    """The paper agent whose robots' local grids use sensor model ``model`` (a name or a
    network's .npz path)."""
    if not model.endswith(".npz"):
        return PaperAgent(PaperConfig(sensor_model=model))
    team = PaperAgent(PaperConfig())
    net = SensorNetwork.load(model)
    team._make = lambda agent, rng: PaperRobot(team.config, rng, CognitiveMap(sensor_model=net))
    return team


def update_costs(models: list[str], scans: list[tuple[np.ndarray, np.ndarray]]) -> dict[str, float]:
    """Best mean wall time (us) of one LocalGrid.update over ``scans`` (ranges m, odometry
    pose) per sensor model, the models taking turns (5 passes each)."""
    built = {name: sensor_model(name) for name in models}
    best = dict.fromkeys(models, math.inf)
    for _ in range(5):
        for name, model in built.items():
            grid = LocalGrid(model)
            grid.update(*scans[0])
            t = time.perf_counter()
            for ranges, pose in scans:
                grid.update(ranges, pose)
            best[name] = min(best[name], (time.perf_counter() - t) / len(scans))
    return {name: 1e6 * v for name, v in best.items()}


def episode(
    world: str,
    world_seed: int | None,
    model: str,
    steps: int,
    models: list[str],
    n: int = 2,
    env_seed: int = 0,
) -> dict:
    """One paper-agent episode with the local-grid sensor model ``model``; its update cost
    is timed against the other ``models`` on the same scans."""
    env = cogmap_env.parallel_env(world=world, world_seed=world_seed, n_robots=n, max_cycles=steps)
    team = make_team(model)
    obs, infos = env.reset(seed=env_seed)
    team.reset(env_seed)
    scans: list[tuple[np.ndarray, np.ndarray]] = []
    t0 = time.perf_counter()
    while env.agents:
        if len(scans) < 300 and "robot_0" in obs:
            o = obs["robot_0"]
            scans.append((np.array(o[SONAR], np.float64), np.array(o[POSE], np.float64)))
        obs, _, _, _, infos = env.step(team.act(obs, infos))
    seconds = time.perf_counter() - t0
    m = env.unwrapped.episode_metrics()
    row = {
        "world": world,
        "seed": world_seed,
        "env_seed": env_seed,
        "model": model,
        "coverage": float(m["coverage"]),
        "map_coverage": float(m["map_coverage"]),
        "corner_m": corner_error(env.unwrapped, team),
        "us_all": update_costs(sorted(set(models) | {model}), scans),
        "episode_s": seconds,
    }
    row["us_update"] = row["us_all"][model]
    env.close()
    return row


def family(world: str) -> str:
    """The row label of a world: its family for generated worlds, else its name."""
    return world if world in BUILT_IN else world.split(":")[1]


def summary(rows: list[dict]) -> None:
    """Means per family and over all episodes, per model."""
    models = sorted({r["model"] for r in rows})
    groups = ["built-in"] + [family(f) for f in FAMILIES] + ["all"]
    print(f"{'family':<12}{'model':<9}{'n':>3}{'coverage':>10}{'map_cov':>9}{'corner m':>10}"
          f"{'us/upd':>8}")  # fmt: skip
    for g in groups:
        for model in models:
            sel = [
                r
                for r in rows
                if r["model"] == model
                and (g == "all" or (g == "built-in" and r["world"] in BUILT_IN)
                     or family(r["world"]) == g)
            ]  # fmt: skip
            if not sel:
                continue
            corners = np.array([r["corner_m"] for r in sel], float)
            ok = np.isfinite(corners)
            print(
                f"{g:<12}{model:<9}{len(sel):>3}{np.mean([r['coverage'] for r in sel]):10.3f}"
                f"{np.mean([r['map_coverage'] for r in sel]):9.3f}"
                f"{(corners[ok].mean() if ok.any() else math.nan):10.3f}"
                f"{np.median([r['us_update'] for r in sel]):8.1f}"
            )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--models", default="cone,network")
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--world-seeds", type=int, default=3, help="generated worlds per family")
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--families", default=",".join(["built-in", *FAMILIES]))
    ap.add_argument("--json", default=None, help="also append each row to this file")
    ap.add_argument("--also-time", default="cone", help="models timed, not run, with each")
    ap.add_argument(
        "--env-seeds", type=int, default=1, help="reset seeds 0.. of the built-in worlds"
    )
    args = ap.parse_args()
    fams = args.families.split(",")
    cases: list[tuple[str, int | None, int]] = []
    if "built-in" in fams:
        cases += [(w, None, e) for w in BUILT_IN for e in range(args.env_seeds)]
    for fam in FAMILIES:
        if fam in fams:
            seeds = range(args.first_seed, args.first_seed + args.world_seeds)
            cases += [(fam, s, 0) for s in seeds]
    rows = []
    print(f"{'world':<22}{'ws':>3} {'model':<9}{'coverage':>9}{'map_cov':>9}{'corner m':>9}"
          f"{'us/upd':>8}{'s':>6}")  # fmt: skip
    for world, ws, env_seed in cases:
        for model in args.models.split(","):
            timed = args.models.split(",") + [m for m in args.also_time.split(",") if m]
            r = episode(world, ws, model, args.steps, timed, env_seed=env_seed)
            rows.append(r)
            print(
                f"{world:<22}{env_seed if ws is None else ws:>3} {model:<9}{r['coverage']:9.3f}"
                f"{r['map_coverage']:9.3f}{r['corner_m']:9.3f}{r['us_update']:8.1f}"
                f"{r['episode_s']:6.1f}  timed with: "
                + " ".join(f"{k.split('/')[-1]} {v:.1f}" for k, v in r["us_all"].items()),
                flush=True,
            )
            if args.json:
                with open(args.json, "a") as f:
                    f.write(json.dumps(r) + "\n")
    summary(rows)


if __name__ == "__main__":
    main()
