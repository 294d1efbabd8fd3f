"""The `cogmap` command: demo, eval, train, worlds, render, compile."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any, NoReturn

from cogmap_env.harness.arguments import Parser

#: Errors of bad input (names, options, files): one line on stderr and exit status 2.
INPUT_ERRORS = (ValueError, FileNotFoundError, ImportError, OSError)

POLICY_HELP = (
    "policies: random | wall[?side=left|right&distance=M] | frontier[?coordinate=1&...] "
    "(coordinate: share goals across robots; any FrontierConfig field) | "
    "paper[?share_maps=off|merge|start_poses&...] (any PaperConfig field) | "
    "ppo:PATH[?sample=1&shield=0|1] | rllib:DIR (an exported RLlib policy); "
    "several options join with '&' "
    "(quote the spec in a shell)"
)


def fail(command: str, exc: BaseException) -> NoReturn:
    """Report bad input as one line on stderr and exit with status 2."""
    message = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
    print(f"cogmap {command}: error: {message}", file=sys.stderr)
    raise SystemExit(2)


def positive_int(text: str) -> int:
    """An argparse type: a whole number >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value


def _episode_setup(command: str, args: argparse.Namespace, render_mode: str) -> tuple[Any, Any]:
    """(policy, env) of a demo or render command; bad input exits with status 2."""
    import cogmap_env
    from cogmap_env.agents import make_policy, needs_start_poses, obs_mode_of

    try:
        policy = make_policy(args.policy)
        env = cogmap_env.parallel_env(
            world=args.world,
            n_robots=args.robots,
            max_cycles=args.steps,
            render_mode=render_mode,
            obs_mode=obs_mode_of(policy),
            share_start_poses=needs_start_poses(policy),
        )
    except INPUT_ERRORS as exc:
        fail(command, exc)
    return policy, env


def _demo(args: argparse.Namespace) -> None:
    from cogmap_env.agents import run_episode
    from cogmap_env.map_figure import save_map_figure
    from cogmap_env.recording import save_gif, save_map_png

    policy, env = _episode_setup("demo", args, "rgb_array")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    print(
        f"{args.policy} on {args.world}, {args.robots} robots, {args.steps} steps "
        f"({args.steps / 10:.0f} s of robot time)...",
        file=sys.stderr,
        flush=True,
    )
    result = run_episode(env, policy, seed=args.seed, record=True, record_every=args.frame_every)
    metrics = {k: v for k, v in result.metrics.items() if not isinstance(v, list | dict)}
    print(f"{args.policy} on {args.world}, {args.robots} robots, {result.steps} steps:")
    for key, value in metrics.items():
        print(f"  {key:>22}: {value:.4g}" if isinstance(value, float) else f"  {key:>22}: {value}")
    title = f"{args.policy} on {args.world}, {args.robots} robots, {result.steps} steps"
    written = [
        save_map_figure(env, out / "merged_map.png", result.metrics, title=title),
        save_map_png(env.unwrapped.merged_map(), out / "merged_map_raw.png"),
        save_gif(result.frames, out / "episode.gif", fps=10),
        out / "metrics.json",
    ]
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2, default=str))
    print("wrote " + ", ".join(str(p) for p in written))


def _eval(args: argparse.Namespace) -> None:
    from cogmap_env.env import make_merger
    from cogmap_env.harness.evaluation import (
        check_policies,
        markdown_table,
        plan,
        run_evaluation,
        world_scenarios,
    )

    policies = [p.strip() for p in args.policy.split(",") if p.strip()]
    try:
        scenarios = None
        if args.world:
            robots = [positive_int(n) for n in args.robots.split(",")]
            scenarios = world_scenarios([w.strip() for w in args.world.split(",")], robots)
        elif args.robots:
            raise ValueError("--robots goes with --world (a suite fixes its robot counts)")
        jobs = plan(
            policies, args.suite, args.episodes, args.steps, merge=args.merge, scenarios=scenarios
        )
        make_merger(args.merge)
        check_policies(policies)
        if args.backend == "ray":
            from cogmap_env.harness.ray_evaluation import import_ray

            import_ray()
        elif args.address:
            raise ValueError("--address goes with --backend ray")
    except (*INPUT_ERRORS, argparse.ArgumentTypeError) as exc:
        fail("eval", exc)
    import multiprocessing

    workers = args.workers or multiprocessing.cpu_count()
    where = f"{min(workers, len(jobs))} worker(s)"
    if args.backend == "ray":
        where = f"Ray ({args.address or f'a local instance of {workers} CPUs'})"
    n_scenarios = len({j.scenario for j in jobs})
    source = f"--world {args.world}" if args.world else f"suite {args.suite!r}"
    print(
        f"cogmap eval: {len(policies)} policies x {n_scenarios} scenarios ({source}) x "
        f"{args.episodes} episodes = {len(jobs):,} episodes of {args.steps:,} steps "
        f"({args.steps / 10:,.0f} s of robot time each) on {where}; "
        f"rows go to {args.out}/results.csv as episodes finish (Ctrl-C keeps them)",
        file=sys.stderr,
        flush=True,
    )
    try:
        report = run_evaluation(
            policies,
            suite_name=args.suite,
            episodes=args.episodes,
            max_cycles=args.steps,
            workers=args.workers,
            out_dir=args.out,
            merge=args.merge,
            scenarios=scenarios,
            backend=args.backend,
            address=args.address,
        )
    except KeyboardInterrupt:
        print(f"interrupted: finished episodes are in {args.out}/results.csv", file=sys.stderr)
        raise SystemExit(130) from None
    print(markdown_table(report.rows))
    print("wrote " + ", ".join(str(p) for p in report.files))


def _render(args: argparse.Namespace) -> None:
    policy, env = _episode_setup("render", args, "human")
    obs, infos = env.reset(seed=args.seed)
    policy.reset(args.seed)
    try:
        env.render()
        while env.agents:
            obs, _, _, _, infos = env.step(policy.act(obs, infos))
            env.render()
            renderer = getattr(env.unwrapped, "_renderer", None)
            if renderer is not None and renderer.closed:  # the window's close button
                break
    except KeyboardInterrupt:
        pass
    finally:
        env.close()


def _compile(args: argparse.Namespace) -> None:
    import time

    from cogmap_env.harness.warm_up import warm_up

    start = time.perf_counter()
    print("compiling (or loading) the numba kernels of the env and the agents...", flush=True)
    warm_up(lambda line: print(f"  {line}", flush=True))
    print(f"done in {time.perf_counter() - start:.0f} s; later runs load them from the cache")


def _train(argv: list[str]) -> int:
    from cogmap_env.harness.training import main as train_main

    return train_main(argv)


def build_parser() -> Parser:
    """The `cogmap` argument parser (`train` and `worlds` parse their own arguments)."""
    from cogmap_env.harness.evaluation import SUITES

    formatter = argparse.ArgumentDefaultsHelpFormatter
    parser = Parser(prog="cogmap", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)

    def episode_args(p: argparse.ArgumentParser, policy: str, robots: int, steps: int) -> None:
        p.add_argument(
            "--world",
            default="paper_two_robots",
            help="world name (see `cogmap worlds`), generated:rooms|obstacles|maze, a YAML "
            "or JSON world file, a map_server YAML, or bitmap:PLAN.png?resolution=M",
        )
        p.add_argument("--robots", type=positive_int, default=robots, help="number of robots")
        p.add_argument("--policy", default=policy, help=POLICY_HELP)
        p.add_argument(
            "--steps", type=positive_int, default=steps, help="episode length (100 ms steps)"
        )
        p.add_argument("--seed", type=int, default=0, help="episode seed (start poses, noise)")

    demo = sub.add_parser(
        "demo",
        help="one episode (paper agent, 2 robots): metrics, merged map figure, GIF",
        description="Run one episode and write merged_map.png (the map over the true walls, "
        "with paths, legend, scale bar and metrics), merged_map_raw.png (one pixel per cell: "
        "0 occupied, 127 unknown, 255 free, north up), episode.gif, metrics.json.",
        formatter_class=formatter,
    )
    episode_args(demo, "paper", 2, 3000)
    demo.add_argument("--out", default="demo_out", help="output folder")
    demo.add_argument(
        "--frame-every", type=positive_int, default=10, help="steps between GIF frames"
    )
    suites = "; ".join(f"{name}: {text}" for name, text in SUITES.items())
    ev = sub.add_parser(
        "eval",
        help="run policies on a benchmark suite; CSV, Markdown table, plots",
        description="Run every policy on every scenario of a suite (or of --world) for "
        "--episodes seeds; the same seeds for every policy. Prints the plan before it starts.",
        epilog=f"suites: {suites}. {POLICY_HELP}.",
        formatter_class=formatter,
    )
    ev.add_argument(
        "--policy", default="paper,frontier,random", help="comma-separated policies (below)"
    )
    ev.add_argument("--suite", default="default", choices=sorted(SUITES), help="scenario suite")
    ev.add_argument(
        "--world",
        default=None,
        help="comma-separated worlds instead of the suite (NAME, generated:rooms#SEED, files)",
    )
    ev.add_argument(
        "--robots", default=None, help="comma-separated robot counts with --world (default 2)"
    )
    ev.add_argument(
        "--episodes", type=positive_int, default=5, help="episodes (seeds) per scenario"
    )
    ev.add_argument(
        "--steps", type=positive_int, default=3000, help="episode length (100 ms steps)"
    )
    ev.add_argument(
        "--workers", type=positive_int, default=None, help="parallel processes (default: CPUs)"
    )
    ev.add_argument(
        "--backend",
        default="local",
        choices=["local", "ray"],
        help="local: worker processes here; ray: one Ray task per episode (ray extra)",
    )
    ev.add_argument(
        "--address",
        default=None,
        help="with --backend ray: the cluster ('auto' or HOST:PORT); none: a local instance",
    )
    ev.add_argument(
        "--merge",
        default="known_poses",
        choices=["known_poses", "topological"],
        help="how the env merges the robots' maps",
    )
    ev.add_argument("--out", default="eval_out", help="output folder")
    sub.add_parser("worlds", help="list the worlds (see `cogmap worlds --help`)")
    sub.add_parser("train", help="train a PPO explorer (see `cogmap train --help`)")
    rd = sub.add_parser(
        "render",
        help="watch an episode in a window (pygame, render extra)",
        description="Watch one episode in real time (10 frames/s); close the window to stop.",
        formatter_class=formatter,
    )
    episode_args(rd, "paper", 2, 3000)
    sub.add_parser(
        "compile",
        help="compile the numba kernels now (first run only, ~40 s), e.g. after installing",
        description="Compile (or load) every numba kernel the env and the agents use.",
    )
    return parser


def main(argv: list[str] | None = None) -> None:
    """Entry point of the `cogmap` command."""
    argv = sys.argv[1:] if argv is None else argv
    if argv and argv[0] == "train":
        sys.exit(_train(argv[1:]))
    if argv and argv[0] == "worlds":
        from cogmap_env.worlds.catalog import worlds_command

        sys.exit(worlds_command(argv[1:]))
    args = build_parser().parse_args(argv)
    if args.command == "eval" and args.world and not args.robots:
        args.robots = "2"
    {"demo": _demo, "eval": _eval, "render": _render, "compile": _compile}[args.command](args)


if __name__ == "__main__":
    main()
