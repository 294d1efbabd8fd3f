"""PPO end to end on the batched SB3 vec env: robot steps/s and where the time goes.

Trains SB3 PPO as `cogmap train` does (`cogmap_env.harness.training.make_env` and its PPO
settings: MlpPolicy 128x128, VecMonitor + VecNormalize of rewards, the README recipe's
reward) on `cogmap_env.harness.sb3_batched.BatchedSB3VecEnv` with M worlds of N = 2 robots
on the generated families for `--total` decisions (robot steps = decisions x
`--action-repeat`), once per value of ``--worlds`` (M), and prints for each run:

- robot steps/s of the run (rollouts and updates, the first reset of every world
  included), wall clock and CPU time (the process's, all threads; on a busy machine robot
  steps per CPU-second is the steadier figure);
- the share of wall time (and of CPU time) in the env's ``reset`` and ``step_wait`` (the
  batched env alone, new worlds at episode ends included; "of which resets": the worlds'
  resets, a new world drawn and built at each), in SB3's wrappers (VecMonitor +
  VecNormalize, around it), in the policy's forward pass during rollouts, in the rest of
  the rollout loop (buffer, callbacks, bookkeeping) and in PPO's updates (with the cost of
  one minibatch: forward, backward and Adam step, ms).

Run: ``python benchmarks/training_speed.py [--worlds 1,8,32,64] [--total 65536]
[--action-repeat 4] [--n-steps 64] [--batch-size 1024] [--n-epochs 10] [--torch-threads 1]``.
The first run of a fresh checkout compiles the numba kernels (cached afterwards): run once
to warm up.
"""

from __future__ import annotations

import argparse
import math
import time
from collections.abc import Callable
from typing import Any

import torch
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

from cogmap_env.agents.ppo_features import ScaledObservation
from cogmap_env.harness import training
from cogmap_env.harness.sb3_batched import BatchedSB3VecEnv
from cogmap_env.vector_env import CogMapVectorEnv

#: Timed parts: name -> [wall seconds, CPU seconds].
Clock = dict[str, list[float]]


def _timed(clock: Clock, name: str, fn: Callable[..., Any]) -> Callable[..., Any]:
    """`fn` that adds its wall and process CPU time (s) to ``clock[name]``."""

    def wrapper(*args: Any, **kwargs: Any) -> Any:
        w0, c0 = time.perf_counter(), time.process_time()
        try:
            return fn(*args, **kwargs)
        finally:
            spent = clock.setdefault(name, [0.0, 0.0])
            spent[0] += time.perf_counter() - w0
            spent[1] += time.process_time() - c0

    return wrapper


def run(worlds: int, args: argparse.Namespace) -> dict[str, Any]:
    """One timed training run of `worlds` worlds; returns the figures it prints."""
    argv = [
        "--n-envs",
        str(worlds),
        "--action-repeat",
        str(args.action_repeat),
        "--n-steps",
        str(args.n_steps),
        "--batch-size",
        str(args.batch_size),
        "--n-epochs",
        str(args.n_epochs),
        "--torch-threads",
        str(args.torch_threads),
        "--env-kwarg",
        "reward={collision: 1.0, shared: false}",
    ]
    targs = training.parse_args(argv)
    torch.set_num_threads(targs.torch_threads)
    env = training.make_env(targs, training.resolve_worlds(targs.worlds))
    clock: Clock = {}
    saved = {cls: cls.step_wait for cls in (BatchedSB3VecEnv, VecMonitor, VecNormalize)}
    reset_world = CogMapVectorEnv._reset_world
    CogMapVectorEnv._reset_world = _timed(clock, "resets", reset_world)  # type: ignore[method-assign]
    BatchedSB3VecEnv.step_wait = _timed(clock, "env", saved[BatchedSB3VecEnv])  # type: ignore[method-assign]
    env.unwrapped.reset = _timed(clock, "reset", env.unwrapped.reset)  # the first reset
    VecMonitor.step_wait = _timed(clock, "monitor", saved[VecMonitor])  # type: ignore[method-assign]
    VecNormalize.step_wait = _timed(clock, "normalize", saved[VecNormalize])  # type: ignore[method-assign]
    try:
        model = PPO(
            "MlpPolicy",
            env,
            n_steps=targs.n_steps,
            batch_size=targs.batch_size,
            n_epochs=targs.n_epochs,
            ent_coef=0.01,
            seed=0,
            device="cpu",
            verbose=0,
            policy_kwargs={
                "net_arch": [128, 128],
                "log_std_init": -0.5,
                "features_extractor_class": ScaledObservation,
            },
        )
        model.policy.forward = _timed(clock, "forward", model.policy.forward)  # type: ignore[method-assign]
        model.collect_rollouts = _timed(clock, "rollout", model.collect_rollouts)  # type: ignore[method-assign]
        model.train = _timed(clock, "update", model.train)  # type: ignore[method-assign]
        w0, c0 = time.perf_counter(), time.process_time()
        model.learn(args.total)
        wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    finally:
        for cls, fn in saved.items():
            cls.step_wait = fn  # type: ignore[method-assign]
        CogMapVectorEnv._reset_world = reset_world  # type: ignore[method-assign]
        env.close()
    zero = [0.0, 0.0]
    parts = {
        "env": [clock.get("env", zero)[i] + clock.get("reset", zero)[i] for i in range(2)],
        "of which resets": clock.get("resets", zero),
        "wrappers": [clock.get("normalize", zero)[i] - clock.get("env", zero)[i] for i in range(2)],
        "forward": clock.get("forward", zero),
        "rollout rest": [
            clock.get("rollout", zero)[i]
            - clock.get("normalize", zero)[i]
            - clock.get("forward", zero)[i]
            for i in range(2)
        ],
        "update": clock.get("update", zero),
    }
    n_sb3 = worlds * 2
    rollouts = model.num_timesteps // (targs.n_steps * n_sb3)
    minibatches = rollouts * targs.n_epochs * math.ceil(targs.n_steps * n_sb3 / targs.batch_size)
    steps = model.num_timesteps * args.action_repeat
    return {
        "worlds": worlds,
        "robot_steps": steps,
        "wall": wall,
        "cpu": cpu,
        "parts": parts,
        "minibatch_ms": 1000 * parts["update"][0] / max(minibatches, 1),
        "minibatch_cpu_ms": 1000 * parts["update"][1] / max(minibatches, 1),
        "updates": rollouts,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--worlds", default="32", help="comma-separated M (worlds per vec env)")
    parser.add_argument("--total", type=int, default=65_536, help="decisions per run")
    parser.add_argument("--action-repeat", type=int, default=4)
    parser.add_argument("--n-steps", type=int, default=64, help="decisions per robot per rollout")
    parser.add_argument("--batch-size", type=int, default=1024, help="minibatch (decisions)")
    parser.add_argument("--n-epochs", type=int, default=10)
    parser.add_argument("--torch-threads", type=int, default=1)
    args = parser.parse_args()
    print(
        f"action repeat {args.action_repeat}, n_steps {args.n_steps}, batch {args.batch_size}, "
        f"{args.n_epochs} epochs, {args.torch_threads} torch thread(s), {args.total:,} "
        "decisions per run; shares of wall (CPU) time"
    )
    for m in [int(w) for w in args.worlds.split(",")]:
        r = run(m, args)
        shares = ", ".join(
            f"{name} {100 * w / r['wall']:.0f} ({100 * c / max(r['cpu'], 1e-9):.0f}) %"
            for name, (w, c) in r["parts"].items()
        )
        print(
            f"M={m:3d} x 2 robots: {r['robot_steps']:,} robot steps in {r['wall']:.1f} s wall "
            f"= {r['robot_steps'] / r['wall']:,.0f} robot steps/s; {r['cpu']:.1f} s CPU = "
            f"{r['robot_steps'] / r['cpu']:,.0f} per CPU-s; {r['updates']} updates, "
            f"{r['minibatch_ms']:.2f} ms ({r['minibatch_cpu_ms']:.2f} CPU) per minibatch; "
            f"{shares}",
            flush=True,
        )


if __name__ == "__main__":
    main()
