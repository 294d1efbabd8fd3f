"""PPO end to end on the batched SB3 vec env: robot steps/s and the env's share of wall time.

Trains SB3 PPO (MlpPolicy 128x128, n_steps 64, batch 256, 10 epochs, one torch thread) on
`cogmap_env.harness.sb3_batched.BatchedSB3VecEnv` with M worlds of N = 2 robots on the
generated families for `--total` decisions (robot steps = decisions x `--action-repeat`),
and prints robot steps/s (rollouts and updates)
and the share of wall time spent in the env's ``step_wait``.
Run: `python benchmarks/training_speed.py [--worlds 32] [--total 40960] [--action-repeat 4]`.
"""

from __future__ import annotations

import argparse
import time

import torch
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

from cogmap_env.agents.ppo_features import ScaledObservation
from cogmap_env.harness.sb3_batched import BatchedSB3VecEnv
from cogmap_env.harness.sb3_vec_env import make_sb3_vec_env


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--worlds", type=int, default=32)
    parser.add_argument("--total", type=int, default=40_960, help="decisions")
    parser.add_argument("--action-repeat", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(1)
    spent = [0.0]
    step_wait = BatchedSB3VecEnv.step_wait

    def timed(self: BatchedSB3VecEnv) -> tuple:
        t0 = time.perf_counter()
        out = step_wait(self)
        spent[0] += time.perf_counter() - t0
        return out

    BatchedSB3VecEnv.step_wait = timed  # type: ignore[method-assign]
    worlds = ["generated:rooms", "generated:obstacles", "generated:maze"]
    venv = make_sb3_vec_env(
        args.worlds,
        worlds,
        action_repeat=args.action_repeat,
        n_robots=2,
        max_cycles=1000,
        random_starts=True,
    )
    venv = VecNormalize(VecMonitor(venv), norm_obs=False, norm_reward=True)
    model = PPO(
        "MlpPolicy",
        venv,
        n_steps=64,
        batch_size=256,
        n_epochs=10,
        seed=0,
        device="cpu",
        verbose=0,
        policy_kwargs={"net_arch": [128, 128], "features_extractor_class": ScaledObservation},
    )
    t0 = time.perf_counter()
    model.learn(args.total)
    wall = time.perf_counter() - t0
    venv.close()
    steps = model.num_timesteps * args.action_repeat
    print(
        f"M={args.worlds} worlds x 2 robots, action repeat {args.action_repeat}: "
        f"{steps:,} robot steps in {wall:.1f} s = "
        f"{steps / wall:,.0f} robot steps/s; env step_wait {spent[0]:.1f} s = "
        f"{100 * spent[0] / wall:.0f} % of wall time"
    )


if __name__ == "__main__":
    main()
