"""Multi-agent PPO for cogmap_env on Ray RLlib, one policy shared by every robot.

A thin script over `cogmap_env.harness.rllib_training` (needs ``pip install cogmap-env[ray]``):

    python baselines/train_rllib.py --iterations 50 --num-env-runners 2 --out runs/rllib
    python baselines/train_rllib.py --address auto ...   # on a running Ray cluster
    cogmap eval --policy rllib:runs/rllib --suite generated
"""

from cogmap_env.harness.rllib_training import main

if __name__ == "__main__":
    raise SystemExit(main())
