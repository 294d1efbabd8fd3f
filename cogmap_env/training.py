"""`cogmap train`: runs the PPO training script ``baselines/train_ppo.py`` (see its --help).

The script lives in the source tree next to the package; it needs the ``train`` extra
(``pip install cogmap-env[train]``).
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[1] / "baselines" / "train_ppo.py"


def main(argv: list[str] | None = None) -> int:
    """Run ``baselines/train_ppo.py`` with `argv`; returns its exit status."""
    if not SCRIPT.is_file():
        raise FileNotFoundError(
            f"{SCRIPT} not found: `cogmap train` runs from a source checkout of cogmap_env"
        )
    try:
        import stable_baselines3  # noqa: F401
        import supersuit  # noqa: F401
    except ImportError as exc:
        raise ImportError("training needs the train extra: pip install cogmap-env[train]") from exc
    spec = importlib.util.spec_from_file_location("cogmap_train_ppo", SCRIPT)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return int(module.main(argv))


train_command = main
