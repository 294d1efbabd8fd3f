"""Multi-agent PPO on Ray RLlib: one policy shared by every robot, on one machine or a cluster.

The env is the PettingZoo parallel env behind RLlib's ``ParallelPettingZooEnv``, on a mix of
worlds drawn at every reset (`WorldFamilyEnv`: generated rooms, obstacles and maze by default),
each action held for ``--action-repeat`` env steps. Every robot maps to the one policy
``"shared"`` (parameter sharing), trained by RLlib's PPO on its current API stack (RLModule,
Learner, EnvRunner). The env's end-of-episode metrics (``info["cogmap_episode"]``: coverage,
obstacle recall, false-free share, collisions, distance) are logged to RLlib's results as
``result["env_runners"]["cogmap/<name>"]`` (means over the recent episodes). Checkpoints
(RLlib's own format) go to ``--out/checkpoint``; the trained actor is exported to
``--out/policy.json`` + ``policy.npz`` (the safe MLP format, `cogmap_env.agents.mlp_policy`), which
``cogmap eval --policy rllib:OUT`` evaluates without Ray.

Cluster: ``ray start --head`` on one machine, ``ray start --address=HEAD:6379`` on the others,
then this script with ``--address auto`` on any of them. Needs the ``ray`` extra
(``pip install cogmap-env[ray]``).

    python baselines/train_rllib.py --iterations 50 --num-env-runners 2 --out runs/rllib
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium.vector import VectorEnv

from cogmap_env.info_keys import EPISODE_INFO

#: The episode metrics logged to RLlib's results (``env_runners/cogmap/<name>``).
LOGGED_METRICS = (
    "coverage",
    "obstacle_recall",
    "false_free",
    "map_coverage",
    "collisions",
    "wall_collisions",
    "distance",
    "stalled",
)
#: Name the env is registered under in Ray's registry.
ENV_NAME = "cogmap_env_parallel"
#: Name of the batched one-robot-per-world env (`make_rllib_vector_env`).
VECTOR_ENV_NAME = "cogmap_env_vector"
POLICY_ID = "shared"
DEFAULT_WORLDS = "generated:rooms,generated:obstacles,generated:maze"


def _import_ray() -> Any:
    try:
        import ray
        from ray.rllib.algorithms.ppo import PPOConfig  # noqa: F401
    except ImportError as exc:
        raise ImportError(
            "RLlib training needs the ray extra: pip install 'cogmap-env[ray]'"
        ) from exc
    return ray


def make_rllib_env(config: dict[str, Any]) -> Any:
    """The env one RLlib env runner steps: `WorldFamilyEnv` behind ``ParallelPettingZooEnv``.

    `config` (RLlib's ``env_config``): ``worlds`` (list of specs), ``action_repeat``,
    ``shield`` and any other ``CogMapEnv`` argument.
    """
    from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv

    from cogmap_env.wrappers import WorldFamilyEnv

    worlds, kwargs = _worlds_and_kwargs(config)
    return ParallelPettingZooEnv(WorldFamilyEnv(worlds, **kwargs))


def _worlds_and_kwargs(config: dict[str, Any]) -> tuple[list[str], dict[str, Any]]:
    """RLlib's ``env_config`` split into the world specs and the other env arguments."""
    kwargs = dict(config)
    return list(kwargs.pop("worlds", DEFAULT_WORLDS.split(","))), kwargs


class NextStepVectorEnv(VectorEnv):
    """One-robot worlds of a `CogMapVectorEnv` as the Gymnasium vector env RLlib's single-agent
    env runner steps: next-step autoreset (RLlib's convention) and action repeat.

    | space | shape | dtype | meaning |
    |---|---|---|---|
    | observation | (M, 21) | float32 | one robot's `CogMapEnv` observation per world |
    | action | (M, 2) | float32 | speed, turn rate fractions in [-1, 1] |

    `step` holds each action for `action_repeat` env steps (100 ms each) and sums the rewards.
    A world whose episode ends returns that episode's last observation, summed reward,
    termination / truncation and, in its infos, ``"cogmap_episode"``; the next `step` returns
    its new episode's first observation with reward 0 and ignores its action (Gymnasium's
    ``AutoresetMode.NEXT_STEP``), the world standing still meanwhile (`CogMapVectorEnv.step`'s
    ``active`` mask). Worlds are drawn per reset from `worlds` as `WorldFamilyEnv` does.
    """

    def __init__(
        self,
        num_envs: int,
        worlds: list[str],
        action_repeat: int = 1,
        **env_kwargs: Any,
    ) -> None:
        import gymnasium
        from gymnasium.vector import AutoresetMode

        from cogmap_env.vector_env import CogMapVectorEnv

        env_kwargs.pop("n_robots", None)
        self.core = CogMapVectorEnv(
            num_envs=num_envs, world=list(worlds), n_robots=1, draw_worlds=True, **env_kwargs
        )
        self.num_envs = self.core.num_envs
        self.action_repeat = int(action_repeat)
        self.metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}
        self.render_mode = None
        self.single_observation_space = self.core.single_observation_space
        self.single_action_space = self.core.single_action_space
        batch = gymnasium.vector.utils.batch_space
        self.observation_space = batch(self.single_observation_space, self.num_envs)
        self.action_space = batch(self.single_action_space, self.num_envs)
        self._fresh = np.zeros(self.num_envs, dtype=bool)

    def reset(
        self, *, seed: int | None = None, options: dict | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset every world (world k with seed ``seed + k``); observations (M, 21)."""
        obs, _ = self.core.reset(seed=seed, options=options)
        self._fresh[:] = False
        return obs[:, 0], {}

    def step(
        self, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Apply actions (M, 2) for `action_repeat` steps; next-step autoreset (above)."""
        a = np.asarray(actions, dtype=np.float32).reshape(self.num_envs, 1, 2)
        m = self.num_envs
        active = ~self._fresh
        rewards = np.zeros(m)
        term, trunc = np.zeros(m, dtype=bool), np.zeros(m, dtype=bool)
        episode = np.full(m, None, dtype=object)
        last: dict[int, np.ndarray] = {}
        for _ in range(self.action_repeat):
            obs, rew, te, tr, infos = self.core.step(a, active)
            rewards += rew[:, 0]
            for k in np.flatnonzero((te | tr) & active).tolist():
                term[k], trunc[k] = te[k], tr[k]
                last[k] = infos["final_obs"][k][0]
                episode[k] = infos["final_info"][k]["robot_0"][EPISODE_INFO]
                active[k] = False
            if not active.any():
                break
        out = obs[:, 0].copy()
        for k, o in last.items():
            out[k] = o
        self._fresh = term | trunc
        info = {EPISODE_INFO: episode, f"_{EPISODE_INFO}": self._fresh.copy()}
        return out, rewards, term, trunc, info

    def close_extras(self, **kwargs: Any) -> None:
        """Close every world (`VectorEnv.close` calls it once)."""
        self.core.close()


def make_rllib_vector_env(config: dict[str, Any]) -> Any:
    """The env of an RLlib single-agent env runner: `NextStepVectorEnv` of
    ``config["num_envs"]`` one-robot worlds (RLlib passes it with ``vector_entry_point``)."""
    worlds, kwargs = _worlds_and_kwargs(config)
    return NextStepVectorEnv(kwargs.pop("num_envs", 1), worlds, **kwargs)


def metrics_callback() -> type:
    """RLlib callback class that logs the env's episode metrics (`LOGGED_METRICS`)."""
    from ray.rllib.callbacks.callbacks import RLlibCallback

    class CogMapMetrics(RLlibCallback):
        """Logs ``info["cogmap_episode"]`` of an episode's last step (team figures)."""

        def on_episode_end(self, *, episode: Any, metrics_logger: Any = None, **_: Any) -> None:
            if metrics_logger is None:
                return
            infos = episode.get_infos(-1)
            if isinstance(infos, dict) and EPISODE_INFO in infos:
                infos = {"agent": infos}  # a single-agent episode's info dict
            for info in infos.values():
                summary = info.get(EPISODE_INFO) if isinstance(info, dict) else None
                if summary:
                    for name in LOGGED_METRICS:
                        if name in summary:
                            metrics_logger.log_value(f"cogmap/{name}", float(summary[name]))
                    return

    return CogMapMetrics


def build_config(args: argparse.Namespace) -> Any:
    """RLlib's ``PPOConfig`` for `args` (see `parser`)."""
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig

    env_config = {
        "worlds": [w.strip() for w in args.worlds.split(",") if w.strip()],
        "action_repeat": args.action_repeat,
        "n_robots": args.n_robots,
        "max_cycles": args.max_cycles,
        **args.env_kwargs,
    }
    hidden = [int(h) for h in args.net_arch.split(",")]
    config = PPOConfig()
    if args.vector_envs:
        # One robot per world; each env runner steps one batched CogMapVectorEnv.
        env_config.pop("n_robots")
        config = config.environment(VECTOR_ENV_NAME, env_config=env_config).env_runners(
            num_env_runners=args.num_env_runners,
            num_envs_per_env_runner=args.vector_envs,
            gym_env_vectorize_mode="vector_entry_point",
            rollout_fragment_length="auto",
        )
    else:
        config = (
            config.environment(ENV_NAME, env_config=env_config)
            .env_runners(
                num_env_runners=args.num_env_runners,
                num_envs_per_env_runner=1,
                rollout_fragment_length="auto",
            )
            .multi_agent(
                policies={POLICY_ID}, policy_mapping_fn=lambda agent_id, *a, **k: POLICY_ID
            )
        )
    return (
        config.rl_module(
            model_config=DefaultModelConfig(
                fcnet_hiddens=hidden, fcnet_activation="tanh", vf_share_layers=False
            )
        )
        .training(
            train_batch_size_per_learner=args.train_batch_size,
            minibatch_size=args.minibatch_size,
            num_epochs=args.num_epochs,
            lr=args.learning_rate,
            gamma=args.gamma,
            entropy_coeff=args.entropy_coeff,
        )
        .callbacks(metrics_callback())
        .debugging(seed=args.seed)
    )


def export_policy(module: Any, out: Path, action_repeat: int, source: str) -> Path:
    """Write the actor of RLlib's default PPO module to the safe MLP format in `out`.

    The actor is the module's ``encoder.actor_encoder`` MLP followed by its ``pi`` head; the
    head's first outputs are the Gaussian's mean. Returns the written ``policy.json``.
    """
    import torch

    from cogmap_env.agents.mlp_policy import MLPPolicy

    nn = torch.nn
    names = {nn.Tanh: "tanh", nn.ReLU: "relu", nn.ELU: "elu", nn.SiLU: "silu"}
    layers: list[tuple[np.ndarray, np.ndarray]] = []
    activations: list[str] = []
    for part in (module.encoder.actor_encoder.net.mlp, module.pi.net.mlp):
        for layer in part:
            if isinstance(layer, torch.nn.Linear):
                w = layer.weight.detach().cpu().numpy()
                b = layer.bias.detach().cpu().numpy()
                layers.append((w, b))
                activations.append("linear")
            elif type(layer) in names:
                activations[-1] = names[type(layer)]
            else:
                raise ValueError(f"cannot export layer {layer!r} of the RLlib module")
    action_dim = int(module.action_space.shape[0])
    policy = MLPPolicy(layers, activations, action_dim=action_dim, action_repeat=action_repeat)
    return policy.save(out, source=source)


def decisions_of(result: dict[str, Any]) -> int:
    """Decisions (robot actions) sampled so far by the policy, from RLlib's result."""
    lifetime = result.get("env_runners", {}).get("num_module_steps_sampled_lifetime", {})
    return int(sum(lifetime.values())) if isinstance(lifetime, dict) else 0


def module_id(args: argparse.Namespace) -> str:
    """The RLModule that is trained: the shared policy, or RLlib's single-agent default."""
    return "default_policy" if args.vector_envs else POLICY_ID


def result_line(it: int, result: dict[str, Any], seconds: float) -> str:
    """One progress line of training iteration `it`."""
    runners = result.get("env_runners", {})
    parts = [f"iter {it}", f"{decisions_of(result):,} decisions", f"{seconds:.0f} s"]
    for name in ("coverage", "obstacle_recall", "false_free", "collisions"):
        value = runners.get(f"cogmap/{name}")
        if value is not None:
            parts.append(f"{name} {float(value):.3f}")
    ret = runners.get("episode_return_mean")
    if ret is not None and np.isfinite(ret):
        parts.append(f"return {float(ret):.2f}")
    return ", ".join(parts)


def train(args: argparse.Namespace) -> dict[str, Any]:
    """Run `args.iterations` PPO iterations; checkpoint, export; return a summary dict."""
    ray = _import_ray()
    from ray.tune.registry import register_env

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    init_kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": not args.quiet}
    if args.address:
        init_kwargs["address"] = args.address
    elif args.num_cpus:
        init_kwargs["num_cpus"] = args.num_cpus
    ray.init(**init_kwargs)
    register_env(ENV_NAME, make_rllib_env)
    register_env(VECTOR_ENV_NAME, make_rllib_vector_env)
    algo = build_config(args).build_algo()
    start = time.perf_counter()
    history = []
    try:
        for it in range(1, args.iterations + 1):
            result = algo.train()
            line = result_line(it, result, time.perf_counter() - start)
            history.append(line)
            print(line, flush=True)
            if args.checkpoint_every and it % args.checkpoint_every == 0:
                algo.save_to_path(str((out / "checkpoint").resolve()))
        algo.save_to_path(str((out / "checkpoint").resolve()))
        module = algo.get_module(module_id(args))
        decisions = decisions_of(result)
        source = f"RLlib PPO, {args.iterations} iterations, seed {args.seed}"
        path = export_policy(module, out, args.action_repeat, source)
    finally:
        algo.stop()
        ray.shutdown()
    seconds = time.perf_counter() - start
    summary = {
        "iterations": args.iterations,
        "seconds": seconds,
        "decisions": decisions,
        "robot_steps": decisions * args.action_repeat,
        "robot_steps_per_second": decisions * args.action_repeat / seconds,
        "policy": str(path),
        "history": history,
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    print(f"saved {path} ({seconds:.0f} s); evaluate: cogmap eval --policy rllib:{out}")
    return summary


def parser() -> argparse.ArgumentParser:
    """The command-line options of `main`."""
    p = argparse.ArgumentParser(
        prog="train_rllib.py",
        description="Multi-agent PPO for cogmap_env on Ray RLlib (one shared policy).",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--address", default=None, help="Ray cluster address ('auto'); none: local")
    p.add_argument("--num-cpus", type=int, default=None, help="CPUs of a local Ray instance")
    p.add_argument("--iterations", type=int, default=50, help="PPO training iterations")
    p.add_argument("--num-env-runners", type=int, default=2, help="RLlib env runners (actors)")
    p.add_argument("--out", default="runs/rllib", help="output folder")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--worlds",
        default=DEFAULT_WORLDS,
        help="world specs drawn at every reset",
    )
    p.add_argument("--n-robots", type=int, default=2)
    p.add_argument(
        "--vector-envs",
        type=int,
        default=0,
        help="M > 0: each env runner steps one CogMapVectorEnv of M one-robot worlds "
        "(single-agent PPO); 0: the multi-agent parallel env with --n-robots",
    )
    p.add_argument("--max-cycles", type=int, default=1000, help="episode length (env steps)")
    p.add_argument("--action-repeat", type=int, default=4, help="env steps per decision")
    p.add_argument("--train-batch-size", type=int, default=4000, help="decisions per iteration")
    p.add_argument("--minibatch-size", type=int, default=256)
    p.add_argument("--num-epochs", type=int, default=10)
    p.add_argument("--learning-rate", type=float, default=3e-4)
    p.add_argument("--gamma", type=float, default=0.99)
    p.add_argument("--entropy-coeff", type=float, default=0.01)
    p.add_argument("--net-arch", default="128,128", help="hidden layer sizes")
    p.add_argument("--checkpoint-every", type=int, default=10, help="iterations (0: at the end)")
    p.add_argument(
        "--env-kwarg",
        action="append",
        default=[],
        metavar="KEY=YAML",
        help="extra CogMapEnv argument, e.g. 'reward={collision: 1.0}'",
    )
    p.add_argument("--quiet", action="store_true", help="no logs from Ray's workers")
    return p


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """Parsed and checked options; raises ValueError naming a bad one."""
    from cogmap_env import safe_io

    args = parser().parse_args(argv)
    for name in ("iterations", "train_batch_size", "minibatch_size", "num_epochs", "n_robots"):
        if getattr(args, name) < 1:
            raise ValueError(f"--{name.replace('_', '-')} must be >= 1")
    if args.num_env_runners < 0 or args.action_repeat < 1 or args.vector_envs < 0:
        raise ValueError(
            "--num-env-runners and --vector-envs must be >= 0 and --action-repeat >= 1"
        )
    args.env_kwargs = {}
    for item in args.env_kwarg:
        key, sep, text = item.partition("=")
        if not sep or not key.isidentifier():
            raise ValueError(f"--env-kwarg {item!r}: use KEY=YAML")
        args.env_kwargs[key] = safe_io.parse_document(text, False, ValueError, f"--env-kwarg {key}")
    return args


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point; returns the exit status (2 for bad input)."""
    try:
        args = parse_args(argv)
        _import_ray()
    except (ValueError, ImportError) as exc:
        print(f"train_rllib: {exc}", file=sys.stderr)
        return 2
    train(args)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
