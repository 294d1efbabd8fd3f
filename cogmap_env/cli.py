"""The `cogmap` command: demo, eval, train, worlds, render."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def _demo(args: argparse.Namespace) -> None:
    import cogmap_env
    from cogmap_env.agents import make_policy, obs_mode_of, run_episode
    from cogmap_env.recording import save_gif, save_map_png

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    policy = make_policy(args.policy)
    env = cogmap_env.parallel_env(
        world=args.world,
        n_robots=args.robots,
        max_cycles=args.steps,
        render_mode="rgb_array",
        obs_mode=obs_mode_of(policy),
    )
    result = run_episode(env, policy, seed=args.seed, record=True, record_every=args.frame_every)
    metrics = {k: v for k, v in result.metrics.items() if not isinstance(v, list | dict)}
    print(f"{args.policy} on {args.world}, {args.robots} robots, {result.steps} steps:")
    for key, value in metrics.items():
        print(f"  {key:>22}: {value:.4g}" if isinstance(value, float) else f"  {key:>22}: {value}")
    save_map_png(env.unwrapped.merged_map(), out / "merged_map.png")
    save_gif(result.frames, out / "episode.gif", fps=10)
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2, default=str))
    print(f"wrote {out / 'merged_map.png'}, {out / 'episode.gif'}, {out / 'metrics.json'}")


def _eval(args: argparse.Namespace) -> None:
    from cogmap_env.evaluation import evaluate, markdown_table

    rows = evaluate(
        [p.strip() for p in args.policy.split(",")],
        suite_name=args.suite,
        episodes=args.episodes,
        max_cycles=args.steps,
        workers=args.workers,
        out_dir=args.out,
        merge=args.merge,
    )
    print(markdown_table(rows))
    print(f"wrote {args.out}/results.csv, results.md, coverage.png")


def _render(args: argparse.Namespace) -> None:
    import cogmap_env
    from cogmap_env.agents import make_policy, obs_mode_of

    policy = make_policy(args.policy)
    env = cogmap_env.parallel_env(
        world=args.world,
        n_robots=args.robots,
        max_cycles=args.steps,
        render_mode="human",
        obs_mode=obs_mode_of(policy),
    )
    obs, infos = env.reset(seed=args.seed)
    policy.reset(args.seed)
    while env.agents:
        obs, _, _, _, infos = env.step(policy.act(obs, infos))
        env.render()
    env.close()


def _train(argv: list[str]) -> None:
    from cogmap_env.training import main as train_main

    train_main(argv)


def main(argv: list[str] | None = None) -> None:
    """Entry point of the `cogmap` command."""
    argv = sys.argv[1:] if argv is None else argv
    if argv and argv[0] == "train":
        _train(argv[1:])
        return
    if argv and argv[0] == "worlds":
        from cogmap_env.world_catalog import worlds_command

        sys.exit(worlds_command(argv[1:]))
    parser = argparse.ArgumentParser(prog="cogmap", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    def episode_args(p: argparse.ArgumentParser, policy: str, robots: int, steps: int) -> None:
        p.add_argument("--world", default="paper_two_robots")
        p.add_argument("--robots", type=int, default=robots)
        p.add_argument("--policy", default=policy)
        p.add_argument("--steps", type=int, default=steps)
        p.add_argument("--seed", type=int, default=0)

    demo = sub.add_parser("demo", help="two robots with the paper agent; metrics, map, GIF")
    episode_args(demo, "paper", 2, 3000)
    demo.add_argument("--out", default="demo_out")
    demo.add_argument("--frame-every", type=int, default=10)
    ev = sub.add_parser("eval", help="run policies on a benchmark suite")
    ev.add_argument("--policy", default="paper,frontier,random")
    ev.add_argument("--suite", default="default")
    ev.add_argument("--episodes", type=int, default=5)
    ev.add_argument("--steps", type=int, default=3000)
    ev.add_argument("--workers", type=int, default=None)
    ev.add_argument("--merge", default="known_poses")
    ev.add_argument("--out", default="eval_out")
    sub.add_parser("worlds", help="list the built-in worlds (see `cogmap worlds --help`)")
    sub.add_parser("train", help="train a PPO explorer (see `cogmap train --help`)")
    rd = sub.add_parser("render", help="watch an episode in a window")
    episode_args(rd, "paper", 2, 3000)
    args = parser.parse_args(argv)
    {"demo": _demo, "eval": _eval, "render": _render}[args.command](args)


if __name__ == "__main__":
    main()
