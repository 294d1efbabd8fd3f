"""PPO explorer for cogmap_env, with one policy shared by every robot (CleanRL-style, one file).

Every robot of every env copy is one stable-baselines3 env index (SuperSuit
``pettingzoo_env_to_vec_env_v1`` + ``concat_vec_envs_v1``, one copy per worker process), so
the robots share the policy's parameters and each robot step is one SB3 timestep. The reward
is the env's: merged-map coverage gain (m^2) minus collision penalty and time cost.
`cogmap_env.sb3_vec_env.SuperSuitFix` makes the run reproducible from ``--seed`` and lets SB3
bootstrap ``max_cycles`` truncations (SuperSuit alone does neither).

    python baselines/train_ppo.py --total-timesteps 2000000 --n-envs 4 --seed 0 --out runs/ppo0
    tensorboard --logdir runs/ppo0/tb

Writes to ``--out``: ``policy.zip`` (load with ``cogmap_env.agents.ppo.PPOPolicy.load`` or
evaluate as agent ``ppo:runs/ppo0/policy.zip``), ``checkpoints/ppo_<steps>_steps.zip``,
``tb/`` (TensorBoard) and ``config.json`` (arguments, worlds, versions, speed).
"""

from __future__ import annotations

import argparse
import json
import numbers
import platform
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
import yaml
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback, CallbackList, CheckpointCallback
from stable_baselines3.common.vec_env import VecEnv, VecMonitor, VecNormalize
from tqdm import tqdm

import cogmap_env
from cogmap_env.agents.ppo import REPEAT_ATTRIBUTE, SHIELD_ATTRIBUTE
from cogmap_env.agents.ppo_features import MapAndVector, ScaledObservation
from cogmap_env.sb3_vec_env import EPISODE_INFO, make_sb3_vec_env
from cogmap_env.world import WorldError
from cogmap_env.world_catalog import load_world

#: Worlds of ``--worlds auto``: the generated families, or the built-in world without them.
GENERATED = ("generated:rooms", "generated:obstacles", "generated:maze")
FALLBACK = ("paper_two_robots",)
#: End-of-episode metrics logged to TensorBoard (keys of the env's "episode" info).
EPISODE_KEYS = ("coverage", "coverage_area", "accuracy", "collisions", "distance")


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(
        prog="cogmap train",
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--out", type=Path, default=Path("runs/ppo"), help="output directory")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--total-timesteps", type=int, default=1_000_000, help="robot steps")
    p.add_argument("--n-envs", type=int, default=2, help="env copies (one process each)")
    p.add_argument("--no-subprocesses", action="store_true", help="run copies in-process")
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
        type=int,
        default=1,
        help="apply each action for this many 100 ms env steps (saved with the policy, "
        "which then holds its actions as long when evaluated); max-cycles counts env steps",
    )
    p.add_argument(
        "--obs-mode",
        choices=("vector", "dict"),
        default="vector",
        help="vector: sonar + odometry (MLP); dict: plus the robot's egocentric map crop "
        "(a small CNN, MapAndVector)",
    )
    p.add_argument("--n-robots", type=int, default=2)
    p.add_argument("--max-cycles", type=int, default=1000, help="episode length (100 ms steps)")
    p.add_argument(
        "--env-kwarg",
        action="append",
        default=[],
        metavar="KEY=YAML",
        help="extra CogMapEnv argument, e.g. sonar=ideal or 'reward={collision: 1.0}'",
    )
    # PPO hyperparameters (n_steps per SB3 env, i.e. per robot of each copy).
    p.add_argument("--n-steps", type=int, default=1024)
    p.add_argument("--batch-size", type=int, default=256)
    p.add_argument("--n-epochs", type=int, default=10)
    p.add_argument("--learning-rate", type=float, default=3e-4)
    p.add_argument("--gamma", type=float, default=0.99)
    p.add_argument("--gae-lambda", type=float, default=0.95)
    p.add_argument("--clip-range", type=float, default=0.2)
    p.add_argument("--ent-coef", type=float, default=0.0)
    p.add_argument("--net-arch", default="128,128", help="hidden layer sizes")
    p.add_argument(
        "--log-std-init", type=float, default=0.0, help="initial log std of the Gaussian policy"
    )
    p.add_argument("--no-norm-reward", action="store_true", help="keep raw reward scale")
    p.add_argument("--checkpoint-freq", type=int, default=100_000, help="robot steps")
    p.add_argument("--torch-threads", type=int, default=1)
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--quiet", action="store_true", help="no SB3 log table on stdout")
    return p.parse_args(argv)


def resolve_worlds(spec: str) -> list[str]:
    """World specs from ``--worlds``; 'auto' falls back to built-in worlds without generators."""
    if spec != "auto":
        return [w.strip() for w in spec.split(",") if w.strip()]
    try:
        for world in GENERATED:
            load_world(world, seed=0)
    except WorldError:
        print(f"world generators unavailable: training on {list(FALLBACK)}", file=sys.stderr)
        return list(FALLBACK)
    return list(GENERATED)


def env_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    """CogMapEnv arguments: robots, episode length, random starts, and ``--env-kwarg``s."""
    kwargs: dict[str, Any] = {
        "n_robots": args.n_robots,
        "max_cycles": args.max_cycles,
        "random_starts": True,
        "obs_mode": args.obs_mode,
    }
    for item in args.env_kwarg:
        key, sep, value = item.partition("=")
        if not sep:
            raise SystemExit(f"--env-kwarg needs KEY=VALUE, got {item!r}")
        kwargs[key.strip()] = yaml.safe_load(value)
    return kwargs


def make_env(args: argparse.Namespace, worlds: list[str]) -> VecEnv:
    """SB3 vec env: copies x robots, episode stats (VecMonitor), optional reward scaling."""
    venv = make_sb3_vec_env(
        args.n_envs,
        worlds,
        subprocesses=not args.no_subprocesses,
        shield=args.shield,
        action_repeat=args.action_repeat,
        **env_kwargs(args),
    )
    venv = VecMonitor(venv)
    if not args.no_norm_reward:
        venv = VecNormalize(venv, norm_obs=False, norm_reward=True, gamma=args.gamma)
    return venv


class ProgressBar(BaseCallback):
    """A tqdm bar over robot steps (SB3's own bar needs `rich`)."""

    def __init__(self, total: int) -> None:
        super().__init__()
        self.total = total
        self.bar: tqdm | None = None

    def _on_training_start(self) -> None:
        self.bar = tqdm(total=self.total, unit="step", unit_scale=True, smoothing=0.05)

    def _on_step(self) -> bool:
        assert self.bar is not None
        self.bar.update(self.training_env.num_envs)
        return True

    def _on_training_end(self) -> None:
        if self.bar is not None:
            self.bar.close()


class EpisodeMetrics(BaseCallback):
    """Logs the env's end-of-episode metrics (coverage, accuracy...) to TensorBoard."""

    def _on_step(self) -> bool:
        for info in self.locals["infos"]:
            episode = info.get(EPISODE_INFO)
            if isinstance(episode, dict):
                for key in EPISODE_KEYS:
                    if isinstance(episode.get(key), numbers.Real):
                        self.logger.record_mean(f"episode/{key}", float(episode[key]))
        return True


def train(args: argparse.Namespace) -> Path:
    """Train PPO per `args`; write policy.zip, checkpoints, TensorBoard logs and config.json."""
    torch.set_num_threads(args.torch_threads)
    worlds = resolve_worlds(args.worlds)
    args.out.mkdir(parents=True, exist_ok=True)
    env = make_env(args, worlds)
    try:
        n_sb3_envs = env.num_envs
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
            CheckpointCallback(
                save_freq=max(args.checkpoint_freq // n_sb3_envs, 1),
                save_path=str(args.out / "checkpoints"),
                name_prefix="ppo",
            ),
            EpisodeMetrics(),
        ]
        if not args.no_progress:
            callbacks.append(ProgressBar(args.total_timesteps))
        start = time.perf_counter()
        model.learn(args.total_timesteps, callback=CallbackList(callbacks), tb_log_name="ppo")
        seconds = time.perf_counter() - start
        policy_path = args.out / "policy.zip"
        model.save(policy_path)
    finally:
        env.close()
    robot_steps = int(model.num_timesteps)
    speed = {
        "seconds": round(seconds, 2),
        "robot_steps": robot_steps,
        "robot_steps_per_s": round(robot_steps / seconds, 1),
        "env_steps_per_s": round(robot_steps / args.n_robots / seconds, 1),
    }
    config = {
        "args": {k: str(v) if isinstance(v, Path) else v for k, v in vars(args).items()},
        "worlds": worlds,
        "env_kwargs": env_kwargs(args),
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
        f"saved {policy_path}: {robot_steps} robot steps in {seconds:.0f} s "
        f"({speed['env_steps_per_s']:.0f} env steps/s, "
        f"{speed['robot_steps_per_s']:.0f} robot steps/s)"
    )
    return policy_path


def _version(module: str) -> str:
    return __import__(module).__version__


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point (``cogmap train ...``); returns the exit status."""
    train(parse_args(argv))
    return 0


if __name__ == "__main__":
    sys.exit(main())
