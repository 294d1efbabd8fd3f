"""PPO explorer for cogmap_env (`cogmap train`), one policy shared by every robot.

Every robot of every env copy is one stable-baselines3 env index, so the robots share the
policy's parameters. The copies run batched in this process
(`cogmap_env.harness.sb3_batched.BatchedSB3VecEnv` on `cogmap_env.vector_env`) unless
``--subprocesses`` or ``--shield`` ask for the SuperSuit stack
(``pettingzoo_env_to_vec_env_v1`` + ``concat_vec_envs_v1``, one copy per worker process
with ``--subprocesses``); both give the same episodes. The reward is the env's: merged-map
coverage gain (m^2) minus collision penalty and time cost. Both vec envs make the run
reproducible from ``--seed`` and let SB3 bootstrap ``max_cycles`` truncations.

Unit of ``--total-timesteps`` and ``--checkpoint-freq``: decisions (SB3 timesteps), one
action of one robot, held for ``--action-repeat`` env steps of 100 ms; robot steps =
decisions x action repeat. Training stops after exactly that many decisions (rounded up to
a whole step of every robot of every copy); PPO updates once per full rollout of
``--n-steps`` x robots x copies decisions, so decisions after the last full rollout are
collected but not trained on.

The defaults are the fast recipe: 32 worlds of 2 robots batched in this process (64 SB3
env indices), rollouts of 64 decisions per robot (4,096 per update), minibatches of 1,024,
one torch thread: at ``--action-repeat 4`` 8,300-11,100 robot steps/s on a quiet 2-core
machine (robot steps per CPU-second: as many), the env taking 60-70 % of the time and PPO's
updates a quarter (``benchmarks/training_speed.py`` splits it); a second torch thread makes
the updates 1.25x faster for 2x their CPU time, and is far slower on a busy machine.

    cogmap train --total-timesteps 2000000 --seed 0 --out runs/ppo0
    tensorboard --logdir runs/ppo0/tb

Writes to ``--out``: ``policy.json`` + ``policy.npz`` (the safe format, no pickle: evaluate
as agent ``ppo:runs/ppo0/policy.json``), ``policy.zip`` (SB3's, to resume training),
``checkpoints/ppo_<decisions>_steps.zip``, ``tb/`` (TensorBoard) and ``config.json``
(arguments, worlds, versions, speed). Needs the ``train`` extra
(``pip install cogmap-env[train]``); this module imports it only when training starts.
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import sys
import time
from pathlib import Path
from typing import Any

#: Worlds of ``--worlds auto``: the generated families, or the built-in world without them.
GENERATED = ("generated:rooms", "generated:obstacles", "generated:maze")
FALLBACK = ("paper_two_robots",)
#: Default ``--n-envs``: worlds of the batched in-process vec env (enough that the per-step
#: Python work of SB3 and the env is spread over 64 robots), or worker processes.
BATCHED_COPIES = 32
SUBPROCESS_COPIES = 2


def _positive(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """The arguments of `cogmap train` (exit status 2 with one line for bad input)."""
    from cogmap_env.harness.arguments import Parser

    p = Parser(
        prog="cogmap train",
        description=__doc__.split("\n\n")[0],
        epilog="Counts are decisions: one action of one robot, held for --action-repeat "
        "steps of 100 ms (robot steps = decisions x action repeat).",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--out", type=Path, default=Path("runs/ppo"), help="output directory")
    p.add_argument("--seed", type=int, default=0, help="seeds torch, numpy and every env copy")
    p.add_argument(
        "--total-timesteps",
        type=_positive,
        default=1_000_000,
        help="decisions to train for (all robots of all copies together); the run stops there",
    )
    p.add_argument(
        "--n-envs",
        type=_positive,
        default=None,
        help="env copies (worlds): default 32, batched in this process; 2 with "
        "--subprocesses (one worker process each)",
    )
    p.add_argument(
        "--subprocesses",
        action="store_true",
        help="run each copy in its own worker process (SuperSuit) instead of the batched "
        "in-process vector env (the default; same episodes)",
    )
    p.add_argument(
        "--no-subprocesses",
        action="store_true",
        help="run copies in-process (the default; kept for old command lines)",
    )
    p.add_argument(
        "--worlds",
        default="auto",
        help="comma-separated world specs, e.g. generated:rooms,generated:maze; 'auto' = "
        "all generated families if available, else paper_two_robots",
    )
    p.add_argument(
        "--shield",
        action="store_true",
        help="train (and later evaluate) behind the collision shield: every action passes "
        "the SafetyFilter the random walk uses",
    )
    p.add_argument(
        "--action-repeat",
        type=_positive,
        default=1,
        help="apply each decision for this many 100 ms env steps (saved with the policy, "
        "which then holds its actions as long when evaluated); --max-cycles counts env steps",
    )
    p.add_argument(
        "--obs-mode",
        choices=("vector", "dict"),
        default="vector",
        help="vector: sonar + odometry (MLP); dict: plus the robot's egocentric map crop "
        "(a small CNN, MapAndVector)",
    )
    p.add_argument("--n-robots", type=_positive, default=2, help="robots per env copy")
    p.add_argument(
        "--max-cycles", type=_positive, default=1000, help="episode length (100 ms env steps)"
    )
    p.add_argument(
        "--env-kwarg",
        action="append",
        default=[],
        metavar="KEY=YAML",
        help="extra CogMapEnv argument, e.g. sonar=ideal or 'reward={collision: 1.0}'",
    )
    # PPO hyperparameters (n_steps per SB3 env, i.e. per robot of each copy).
    p.add_argument("--n-steps", type=_positive, default=64, help="decisions per robot per rollout")
    p.add_argument("--batch-size", type=_positive, default=1024, help="minibatch (decisions)")
    p.add_argument("--n-epochs", type=_positive, default=10, help="epochs per rollout")
    p.add_argument("--learning-rate", type=float, default=3e-4, help="Adam learning rate")
    p.add_argument("--gamma", type=float, default=0.99, help="discount per decision")
    p.add_argument("--gae-lambda", type=float, default=0.95, help="GAE lambda")
    p.add_argument("--clip-range", type=float, default=0.2, help="PPO clip range")
    p.add_argument("--ent-coef", type=float, default=0.0, help="entropy bonus coefficient")
    p.add_argument("--net-arch", default="128,128", help="hidden layer sizes")
    p.add_argument(
        "--log-std-init", type=float, default=0.0, help="initial log std of the Gaussian policy"
    )
    p.add_argument("--no-norm-reward", action="store_true", help="keep raw reward scale")
    p.add_argument(
        "--checkpoint-freq", type=_positive, default=100_000, help="decisions between checkpoints"
    )
    p.add_argument("--torch-threads", type=_positive, default=1, help="torch CPU threads")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--quiet", action="store_true", help="no SB3 log table on stdout")
    args = p.parse_args(argv)
    if args.n_envs is None:
        args.n_envs = SUBPROCESS_COPIES if args.subprocesses else BATCHED_COPIES
    try:
        [int(n) for n in args.net_arch.split(",")]
    except ValueError:
        p.error(f"--net-arch must be comma-separated whole numbers, got {args.net_arch!r}")
    return args


def resolve_worlds(spec: str) -> list[str]:
    """World specs from ``--worlds``; 'auto' falls back to built-in worlds without generators."""
    from cogmap_env.worlds.catalog import load_world
    from cogmap_env.worlds.world import WorldError

    if spec != "auto":
        worlds = [w.strip() for w in spec.split(",") if w.strip()]
        if not worlds:
            raise ValueError("--worlds is empty")
        for world in worlds:
            load_world(world, seed=0)  # a bad name or file fails before training
        return worlds
    try:
        for world in GENERATED:
            load_world(world, seed=0)
    except WorldError:
        print(f"world generators unavailable: training on {list(FALLBACK)}", file=sys.stderr)
        return list(FALLBACK)
    return list(GENERATED)


def env_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    """CogMapEnv arguments: robots, episode length, random starts, and ``--env-kwarg``s."""
    import yaml

    kwargs: dict[str, Any] = {
        "n_robots": args.n_robots,
        "max_cycles": args.max_cycles,
        "random_starts": True,
        "obs_mode": args.obs_mode,
    }
    for item in args.env_kwarg:
        key, sep, value = item.partition("=")
        if not sep:
            raise ValueError(f"--env-kwarg needs KEY=VALUE, got {item!r}")
        kwargs[key.strip()] = yaml.safe_load(value)
    return kwargs


def exact_total(total: int, n_sb3_envs: int) -> int:
    """`total` decisions rounded up to a whole vector step (`n_sb3_envs` decisions)."""
    return int(math.ceil(total / n_sb3_envs) * n_sb3_envs)


def make_env(args: argparse.Namespace, worlds: list[str]) -> Any:
    """SB3 vec env: copies x robots, episode stats (VecMonitor), optional reward scaling."""
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from cogmap_env.harness.sb3_vec_env import make_sb3_vec_env

    venv = make_sb3_vec_env(
        args.n_envs,
        worlds,
        subprocesses=args.subprocesses and not args.no_subprocesses,
        shield=args.shield,
        action_repeat=args.action_repeat,
        **env_kwargs(args),
    )
    venv = VecMonitor(venv)
    if not args.no_norm_reward:
        venv = VecNormalize(venv, norm_obs=False, norm_reward=True, gamma=args.gamma)
    return venv


def train(args: argparse.Namespace) -> Path:
    """Train PPO per `args`; write policy.zip, checkpoints, TensorBoard logs and config.json.

    Stops after exactly ``args.total_timesteps`` decisions (rounded up to a whole vector
    step); returns the path of policy.zip.
    """
    import numpy as np
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback, CallbackList, CheckpointCallback

    import cogmap_env
    from cogmap_env.agents.ppo import REPEAT_ATTRIBUTE, SHIELD_ATTRIBUTE
    from cogmap_env.agents.ppo_features import MapAndVector, ScaledObservation
    from cogmap_env.harness.training_callbacks import EpisodeMetrics, ProgressBar, StopAt

    torch.set_num_threads(args.torch_threads)
    worlds = resolve_worlds(args.worlds)
    kwargs = env_kwargs(args)
    args.out.mkdir(parents=True, exist_ok=True)
    env = make_env(args, worlds)
    try:
        n_sb3_envs = env.num_envs
        total = exact_total(args.total_timesteps, n_sb3_envs)
        rollout = args.n_steps * n_sb3_envs
        if total % rollout and not args.quiet:
            print(
                f"note: PPO updates every {rollout:,} decisions (--n-steps x robots x copies); "
                f"the last {total % rollout:,} of {total:,} are collected but not trained on",
                file=sys.stderr,
            )
        dict_obs = args.obs_mode == "dict"
        model = PPO(
            "MultiInputPolicy" if dict_obs else "MlpPolicy",
            env,
            n_steps=args.n_steps,
            batch_size=args.batch_size,
            n_epochs=args.n_epochs,
            learning_rate=args.learning_rate,
            gamma=args.gamma,
            gae_lambda=args.gae_lambda,
            clip_range=args.clip_range,
            ent_coef=args.ent_coef,
            policy_kwargs={
                "net_arch": [int(n) for n in args.net_arch.split(",")],
                "log_std_init": args.log_std_init,
                "features_extractor_class": MapAndVector if dict_obs else ScaledObservation,
            },
            tensorboard_log=str(args.out / "tb"),
            seed=args.seed,  # seeds torch/numpy and, through SuperSuitFix, every env copy
            device="cpu",
            verbose=0 if args.quiet else 1,
        )
        setattr(model, SHIELD_ATTRIBUTE, args.shield)  # saved in policy.zip and checkpoints
        setattr(model, REPEAT_ATTRIBUTE, args.action_repeat)
        callbacks: list[BaseCallback] = [
            StopAt(total),
            CheckpointCallback(
                save_freq=max(args.checkpoint_freq // n_sb3_envs, 1),
                save_path=str(args.out / "checkpoints"),
                name_prefix="ppo",
            ),
            EpisodeMetrics(),
        ]
        if not args.no_progress:
            callbacks.append(ProgressBar(total))
        inner = env.unwrapped  # BatchedSB3VecEnv counts its own time
        env_start = getattr(inner, "env_seconds", None), getattr(inner, "env_cpu_seconds", None)
        start, cpu_start = time.perf_counter(), time.process_time()
        model.learn(total, callback=CallbackList(callbacks), tb_log_name="ppo")
        seconds = time.perf_counter() - start
        cpu_seconds = time.process_time() - cpu_start
        env_spent = [
            None if s0 is None else getattr(inner, key) - s0
            for s0, key in zip(env_start, ("env_seconds", "env_cpu_seconds"), strict=True)
        ]
        policy_path = args.out / "policy.zip"
        model.save(policy_path)
        from cogmap_env.agents.ppo_format import save_policy

        save_policy(model, args.out / "policy")  # policy.json + .npz: loads without pickle
    finally:
        env.close()
    decisions = int(model.num_timesteps)
    robot_steps = decisions * args.action_repeat
    speed = {
        "seconds": round(seconds, 2),
        "decisions": decisions,
        "robot_steps": robot_steps,
        "decisions_per_s": round(decisions / seconds, 1),
        "robot_steps_per_s": round(robot_steps / seconds, 1),
        "env_steps_per_s": round(robot_steps / args.n_robots / seconds, 1),
        # process CPU time (all threads): steadier than wall time on a shared machine
        "cpu_seconds": round(cpu_seconds, 2),
        "robot_steps_per_cpu_s": round(robot_steps / max(cpu_seconds, 1e-9), 1),
    }
    if env_spent[0] is not None:  # the batched vec env: its reset + step_wait time
        speed["env_seconds"] = round(env_spent[0], 2)
        speed["env_share_of_wall"] = round(env_spent[0] / seconds, 3)
        speed["env_share_of_cpu"] = round(env_spent[1] / max(cpu_seconds, 1e-9), 3)
    config = {
        "args": {k: str(v) if isinstance(v, Path) else v for k, v in vars(args).items()},
        "worlds": worlds,
        "env_kwargs": kwargs,
        "speed": speed,
        "versions": {
            "cogmap_env": cogmap_env.__version__,
            "python": platform.python_version(),
            "torch": torch.__version__,
            "numpy": np.__version__,
            "stable_baselines3": _version("stable_baselines3"),
            "supersuit": _version("supersuit"),
        },
    }
    (args.out / "config.json").write_text(json.dumps(config, indent=2, default=str))
    print(
        f"saved {policy_path}: {decisions:,} decisions = {robot_steps:,} robot steps "
        f"(action repeat {args.action_repeat}) in {seconds:.0f} s "
        f"({speed['decisions_per_s']:,.0f} decisions/s, "
        f"{speed['env_steps_per_s']:,.0f} env steps/s; "
        f"{speed['robot_steps_per_s']:,.0f} robot steps/s, "
        f"{speed['robot_steps_per_cpu_s']:,.0f} per CPU-second"
        + (
            f"; env {100 * speed['env_share_of_wall']:.0f} % of wall time)"
            if "env_share_of_wall" in speed
            else ")"
        )
    )
    return policy_path


def _version(module: str) -> str:
    return __import__(module).__version__


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point (``cogmap train ...``); returns the exit status.

    Bad input (arguments, worlds, ``--env-kwarg``, missing ``train`` extra) is one line on
    stderr and status 2.
    """
    args = parse_args(argv)
    try:
        import stable_baselines3  # noqa: F401
        import supersuit  # noqa: F401
        import torch  # noqa: F401
    except ImportError as exc:
        print(
            f"cogmap train: error: training needs the train extra ({exc.name} is missing): "
            "pip install cogmap-env[train]",
            file=sys.stderr,
        )
        return 2
    try:
        resolve_worlds(args.worlds)
        from cogmap_env.env import CogMapEnv

        CogMapEnv(world=FALLBACK[0], **env_kwargs(args))  # bad --env-kwarg fails here
    except (ValueError, TypeError, OSError) as exc:
        print(f"cogmap train: error: {exc}", file=sys.stderr)
        return 2
    train(args)
    return 0


train_command = main


if __name__ == "__main__":
    raise SystemExit(main())
