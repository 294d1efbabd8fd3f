"""Evaluation harness: run policies on a fixed benchmark suite and tabulate the metrics.

A suite is a list of scenarios (world, robot count); each is run for a number of episodes
whose seeds fix the start poses, so every policy sees exactly the same episodes. Results go
to a CSV (one row per episode), a Markdown table (means by policy and robot count) and
plots (coverage over time per policy; per policy, its first episode's merged-map figure
``merged_map_POLICY.png`` (`map_figure`) and the raw map ``merged_map_POLICY_raw.png``, one
pixel per cell: 0 occupied, 128 unknown, 255 free, north up).
"""

from __future__ import annotations

import csv
import multiprocessing
import statistics
import sys
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from cogmap_env.agents import policy_label

#: Steps at which coverage is reported.
COVERAGE_STEPS = (500, 1000, 3000)
COLUMNS = [
    "policy",
    "world",
    "n_robots",
    "episode",
    "seed",
    "steps",
    *[f"coverage_at_{s}" for s in COVERAGE_STEPS],
    "coverage",
    "map_coverage",
    "obstacle_recall",
    "false_free",
    "explored",
    "steps_to_50",
    "steps_to_90",
    "accuracy",
    "acceptance_index",
    "merge_accepted",
    "collisions",
    "distance",
    "stalled",
    "agent_ms_per_step",
]
#: Steps without a coverage gain beyond which an episode counts as stalled (issue 17).
STALL_LIMIT = 1000
#: Columns averaged in the Markdown table.
TABLE_COLUMNS = [
    *[f"coverage_at_{s}" for s in COVERAGE_STEPS],
    "obstacle_recall",
    "false_free",
    "steps_to_50",
    "steps_to_90",
    "accuracy",
    "merge_accepted",
    "collisions",
    "distance",
    "stalled",
    "stalled_over_1000",
]


@dataclass(frozen=True)
class Scenario:
    """One world and robot count of a suite."""

    world: str
    n_robots: int
    world_seed: int | None = None

    @property
    def label(self) -> str:
        """Short name, e.g. "generated:rooms#3"."""
        return self.world if self.world_seed is None else f"{self.world}#{self.world_seed}"


def _bundled_names() -> list[str]:
    from cogmap_env.worlds.bundled import BUNDLED

    return sorted(BUNDLED)


#: Suite names and what they hold (`cogmap eval --suite`).
SUITES = {
    "default": "built-in worlds, 10 generated per family, the bundled maps; 1, 2, 4 robots",
    "builtin": "the two built-in worlds with 1 and 2 robots",
    "generated": "10 held-out generated worlds per family with 2 robots",
    "quick": "paper_single with 1 robot and paper_two_robots with 2 (smoke test)",
}


def suite(name: str) -> list[Scenario]:
    """The scenarios of a named suite.

    - "default": the built-in worlds, 10 generated worlds of each family (seeds 0-9), the
      bundled real maps; 1, 2 and 4 robots each.
    - "builtin": the built-in worlds with 1 and 2 robots.
    - "quick": paper_single with 1 robot and paper_two_robots with 2 (for smoke tests).
    - "generated": 10 generated worlds (seeds 0-9) of each family with 2 robots; the PPO
      training script draws its worlds from the reset seed, so these are held out.
    """
    builtin = ["paper_single", "paper_two_robots"]
    if name == "quick":
        return [Scenario("paper_single", 1), Scenario("paper_two_robots", 2)]
    if name == "builtin":
        return [Scenario(w, n) for w in builtin for n in (1, 2)]
    if name == "generated":
        families = ("rooms", "obstacles", "maze")
        return [Scenario(f"generated:{f}", 2, s) for f in families for s in range(10)]
    if name == "default":
        worlds: list[tuple[str, int | None]] = [(w, None) for w in builtin]
        worlds += [(f"generated:{f}", s) for f in ("rooms", "obstacles", "maze") for s in range(10)]
        worlds += [(w, None) for w in _bundled_names()]
        return [Scenario(w, n, s) for w, s in worlds for n in (1, 2, 4)]
    raise ValueError(f"unknown suite {name!r}; choose from {sorted(SUITES)}")


def world_scenarios(worlds: list[str], robots: list[int]) -> list[Scenario]:
    """Scenarios of explicit world specs (names, "generated:rooms#3", files) x robot counts.

    A "#k" suffix on a family spec is its world seed. Every world is loaded once here, so a
    bad name or file fails before any episode runs (``WorldError``).
    """
    from cogmap_env.worlds.catalog import load_world

    scenarios = []
    for spec in worlds:
        world, _, seed_text = spec.partition("#")
        try:
            seed = int(seed_text) if seed_text else None
        except ValueError:
            raise ValueError(f"bad world seed in {spec!r}: use NAME#INTEGER") from None
        load_world(world, seed=seed if seed is not None else 0)
        scenarios += [Scenario(world, n, seed) for n in robots]
    return scenarios


def check_policies(policies: list[str]) -> None:
    """Build every policy once (a PPO policy is loaded), so that an unknown name, a bad
    option or a missing file fails before the first episode, naming the policy."""
    from cogmap_env.agents import make_policy

    if not policies:
        raise ValueError("no policy given")
    for spec in policies:
        try:
            make_policy(spec)
        except FileNotFoundError as exc:
            raise FileNotFoundError(f"policy {spec!r}: {exc}") from None


@dataclass(frozen=True)
class Job:
    """One episode to run."""

    policy: str
    scenario: Scenario
    episode: int
    max_cycles: int
    sonar: str = "pioneer"
    odometry: str = "pioneer"
    merge: str = "known_poses"

    @property
    def seed(self) -> int:
        """Episode seed: fixes start poses and sensor noise, the same for every policy."""
        return 1000 * self.episode + self.scenario.n_robots


def run_job(job: Job) -> tuple[dict[str, Any], list[float], Any]:
    """Run one episode; return its CSV row, coverage series and the `map_figure.MapFigureParts`
    of its final merged map (labels, truth, walls, paths, poses) with its metrics."""
    import cogmap_env
    from cogmap_env.agents import make_policy, needs_start_poses, obs_mode_of, run_episode

    sc = job.scenario
    policy = make_policy(job.policy)
    env = cogmap_env.parallel_env(
        world=sc.world,
        world_seed=sc.world_seed,
        n_robots=sc.n_robots,
        max_cycles=job.max_cycles,
        sonar=job.sonar,
        odometry=job.odometry,
        random_starts=True,
        merge=job.merge,
        obs_mode=obs_mode_of(policy),
        share_start_poses=needs_start_poses(policy),
    )
    result = run_episode(env, policy, seed=job.seed)
    m = result.metrics
    series = result.series.get("coverage", [])
    row: dict[str, Any] = {
        "policy": job.policy,
        "world": sc.label,
        "n_robots": sc.n_robots,
        "episode": job.episode,
        "seed": job.seed,
        "steps": result.steps,
    }
    for s in COVERAGE_STEPS:  # empty past the episode's end: never a stale value
        row[f"coverage_at_{s}"] = series[s - 1] if s <= len(series) else None
    for key in ("coverage", "map_coverage", "obstacle_recall", "false_free", "explored"):
        row[key] = m.get(key)
    for key in ("steps_to_50", "steps_to_90", "accuracy"):
        row[key] = m.get(key)
    row["acceptance_index"] = m.get("acceptance_index")
    row["merge_accepted"] = m.get("merge_accepted")
    row["collisions"] = m.get("collisions")
    row["distance"] = m.get("distance")
    row["stalled"] = m.get("stalled")
    row["agent_ms_per_step"] = 1000.0 * result.agent_seconds / max(result.steps, 1)
    from cogmap_env.map_figure import MapFigureParts

    parts = MapFigureParts.from_env(env)
    figure = {
        "parts": parts,
        "metrics": {k: m.get(k) for k in ("coverage", "obstacle_recall", "false_free")},
        "title": f"{job.policy} on {sc.label}, {sc.n_robots} robots, episode {job.episode}, "
        f"{result.steps} steps",
    }
    env.close()
    return row, series, figure


def _mean(values: list[Any]) -> str:
    nums = [float(v) for v in values if v is not None and v != ""]
    if not nums:
        return "-"
    if len(nums) < len(values):  # e.g. steps_to_90 never reached in some episodes
        return f"{statistics.fmean(nums):.3g} ({len(nums)}/{len(values)})"
    return f"{statistics.fmean(nums):.3g}"


def _derived(row: dict[str, Any], column: str) -> Any:
    """A table cell's value for one row: a CSV column, or ``stalled_over_1000`` (1.0 when the
    episode's longest stall exceeds `STALL_LIMIT` steps: its mean is the share of episodes)."""
    if column == "stalled_over_1000":
        stalled = row.get("stalled")
        return None if stalled is None or stalled == "" else float(float(stalled) > STALL_LIMIT)
    return row[column]


def markdown_table(rows: list[dict[str, Any]]) -> str:
    """Means per (policy, robots) over all worlds and episodes, as a Markdown table.

    A "(k/n)" suffix means only k of n episodes had a value (e.g. reached 90 % coverage).
    ``stalled`` is the mean longest stall (steps), ``stalled_over_1000`` the share of
    episodes whose longest stall exceeded 1,000 steps.
    """
    groups: dict[tuple[str, int], list[dict]] = defaultdict(list)
    for r in rows:
        groups[r["policy"], int(r["n_robots"])].append(r)
    head = ["policy", "robots", "episodes", *TABLE_COLUMNS]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for (policy, n), rs in sorted(groups.items()):
        means = [_mean([_derived(r, c) for r in rs]) for c in TABLE_COLUMNS]
        cells = [policy, str(n), str(len(rs)), *means]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _plot(series: dict[str, list[list[float]]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    for policy, runs in sorted(series.items()):
        n = max(len(s) for s in runs)
        padded = np.array([s + [s[-1] if s else 0.0] * (n - len(s)) for s in runs])
        ax.plot(np.arange(1, n + 1) * 0.1, padded.mean(0), label=policy)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("merged-map coverage")
    ax.set_ylim(0, 1)
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _save_labels_png(labels: np.ndarray, path: Path) -> None:
    from PIL import Image

    img = np.full(labels.shape, 128, dtype=np.uint8)
    img[labels == 0] = 255
    img[labels == 1] = 0
    Image.fromarray(img[::-1]).save(path)


@dataclass
class EvalReport:
    """What `run_evaluation` did: the CSV rows (job order) and the files it wrote."""

    rows: list[dict[str, Any]]
    files: list[Path]


#: Where `run_evaluation` runs episodes: local worker processes, or Ray tasks.
BACKENDS = ("local", "ray")


def plan(
    policies: list[str],
    suite_name: str = "default",
    episodes: int = 5,
    max_cycles: int = 3000,
    sonar: str = "pioneer",
    odometry: str = "pioneer",
    merge: str = "known_poses",
    scenarios: list[Scenario] | None = None,
) -> list[Job]:
    """The jobs of an evaluation, in order (policy, scenario, episode); `scenarios` replace
    the suite's. Raises ``ValueError`` for a bad suite or count."""
    if episodes < 1 or max_cycles < 1:
        raise ValueError(f"episodes and steps must be >= 1, got {episodes} and {max_cycles}")
    chosen = scenarios if scenarios is not None else suite(suite_name)
    return [
        Job(p, sc, e, max_cycles, sonar, odometry, merge)
        for p in policies
        for sc in chosen
        for e in range(episodes)
    ]


def run_evaluation(
    policies: list[str],
    suite_name: str = "default",
    episodes: int = 5,
    max_cycles: int = 3000,
    workers: int | None = None,
    out_dir: str | Path = "eval_out",
    sonar: str = "pioneer",
    odometry: str = "pioneer",
    merge: str = "known_poses",
    progress: bool = True,
    scenarios: list[Scenario] | None = None,
    backend: str = "local",
    address: str | None = None,
) -> EvalReport:
    """Run every policy on every scenario; write CSV, table and plots (see `evaluate`).

    Every policy and the suite are checked before the first episode. ``results.csv`` gets
    each row as its episode finishes, so an interrupted run (Ctrl-C) keeps what it did; its
    ``results.md`` then tables those rows. At the end the CSV is rewritten in job order.
    `backend` "local" runs `workers` processes here; "ray" runs one Ray task per episode on
    the cluster at `address` (None: a local Ray instance of `workers` CPUs), with the same rows.
    """
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; backends are {list(BACKENDS)}")
    if backend == "ray":
        from cogmap_env.harness.ray_evaluation import import_ray

        import_ray()
    jobs = plan(policies, suite_name, episodes, max_cycles, sonar, odometry, merge, scenarios)
    check_policies(policies)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    workers = workers or multiprocessing.cpu_count()
    done: dict[int, tuple[dict[str, Any], list[float], Any]] = {}
    from tqdm import tqdm

    csv_path = out / "results.csv"
    bar = tqdm(total=len(jobs), desc="eval", unit="episode", disable=not progress)
    try:
        with open(csv_path, "w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=COLUMNS)
            writer.writeheader()
            f.flush()

            def finish(index: int, result: tuple[dict[str, Any], list[float], Any]) -> None:
                done[index] = result
                writer.writerow(result[0])
                f.flush()
                bar.update()

            if backend == "ray":
                from cogmap_env.harness.ray_evaluation import ray_map

                for index, result in ray_map(run_job, jobs, address, workers):
                    finish(index, result)
            elif workers > 1 and len(jobs) > 1:
                ctx = multiprocessing.get_context("spawn")
                with ctx.Pool(min(workers, len(jobs))) as pool:
                    for index, result in pool.imap_unordered(_run_indexed, enumerate(jobs)):
                        finish(index, result)
            else:
                for index, job in enumerate(jobs):
                    finish(index, run_job(job))
    finally:
        bar.close()
        rows = [done[i][0] for i in sorted(done)]
        (out / "results.md").write_text(markdown_table(rows))
    _write_csv(csv_path, rows)
    files = [csv_path, out / "results.md"]
    series: dict[str, list[list[float]]] = defaultdict(list)
    first_map: dict[str, dict[str, Any]] = {}
    for i in sorted(done):
        series[jobs[i].policy].append(list(done[i][1]))
        first_map.setdefault(jobs[i].policy, done[i][2])
    try:
        _plot(series, out / "coverage.png")
        files.append(out / "coverage.png")
    except ImportError:
        print(
            "matplotlib not installed (pip install cogmap-env[render]): no coverage.png",
            file=sys.stderr,
        )
    from cogmap_env.map_figure import save_map_figure

    for policy, fig in first_map.items():
        name = f"merged_map_{policy_label(policy)}"
        path = out / f"{name}.png"
        files.append(save_map_figure(fig["parts"], path, fig["metrics"], title=fig["title"]))
        _save_labels_png(fig["parts"].labels, out / f"{name}_raw.png")
        files.append(out / f"{name}_raw.png")
    return EvalReport(rows, files)


def evaluate(
    policies: list[str],
    suite_name: str = "default",
    episodes: int = 5,
    max_cycles: int = 3000,
    workers: int | None = None,
    out_dir: str | Path = "eval_out",
    sonar: str = "pioneer",
    odometry: str = "pioneer",
    merge: str = "known_poses",
    progress: bool = True,
    scenarios: list[Scenario] | None = None,
    backend: str = "local",
    address: str | None = None,
) -> list[dict[str, Any]]:
    """Run every policy on every scenario of the suite; write CSV, table and plots.

    Returns the CSV rows. `workers` processes run episodes in parallel (default: CPUs).
    Policies and suite are checked first (``ValueError``, ``FileNotFoundError``); rows are
    written as episodes finish (`run_evaluation`). ``coverage_at_S`` is empty (None) for an
    episode shorter than S steps.
    """
    return run_evaluation(
        policies, suite_name, episodes, max_cycles, workers, out_dir, sonar, odometry, merge,
        progress, scenarios, backend, address,
    ).rows  # fmt: skip


def _run_indexed(item: tuple[int, Job]) -> tuple[int, tuple[dict[str, Any], list[float], Any]]:
    index, job = item
    return index, run_job(job)


def _write_csv(path: Path, rows: list[dict[str, Any]]) -> None:
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=COLUMNS)
        writer.writeheader()
        writer.writerows(rows)
