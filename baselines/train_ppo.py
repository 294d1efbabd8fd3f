"""PPO explorer for cogmap_env: a thin script over `cogmap_env.harness.training` (= `cogmap train`).

    python baselines/train_ppo.py --total-timesteps 2000000 --seed 0 --out runs/ppo0

See ``cogmap train --help``; ``--total-timesteps`` counts decisions (one action of one robot,
held for ``--action-repeat`` steps of 100 ms).
"""

from __future__ import annotations

import sys

from cogmap_env.harness.training import main

if __name__ == "__main__":
    sys.exit(main())
