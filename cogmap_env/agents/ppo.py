"""A trained PPO explorer (stable-baselines3 .zip) used as a team policy.

``PPOPolicy.load("runs/ppo/policy.zip")`` or ``load_policy_spec("ppo:runs/ppo/policy.zip")``
gives a policy with the shared `Policy` API: every robot is driven by the same network from
its own observation (parameter sharing, as in ``baselines/train_ppo.py``). stable-baselines3
and torch are imported only when a policy is loaded (the ``train`` extra).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

SPEC_PREFIX = "ppo:"
_INSTALL_HINT = "PPO policies need stable-baselines3 and torch: pip install cogmap-env[train]"


def _import_ppo() -> Any:
    try:
        from stable_baselines3 import PPO
    except ImportError as exc:
        raise ImportError(_INSTALL_HINT) from exc
    return PPO


class PPOPolicy:
    """A team policy from a stable-baselines3 PPO model shared by every robot.

    Args:
        model: a ``stable_baselines3.PPO`` whose observation space is the env's ``Box(21,)``
            and action space ``Box(-1, 1, (2,))``.
        deterministic: act with the mean action (True) or sample from the policy.
    """

    def __init__(self, model: Any, deterministic: bool = True) -> None:
        self.model = model
        self.deterministic = deterministic

    @classmethod
    def load(cls, path: str | Path, deterministic: bool = True, device: str = "cpu") -> PPOPolicy:
        """The policy saved at `path` (a .zip written by SB3 ``model.save``)."""
        path = Path(path)
        if not path.is_file() and path.with_suffix(".zip").is_file():
            path = path.with_suffix(".zip")
        if not path.is_file():
            raise FileNotFoundError(f"no PPO policy at {str(path)!r}")
        return cls(_import_ppo().load(path, device=device), deterministic=deterministic)

    def reset(self, seed: int | None = None) -> None:
        """Start an episode; `seed` seeds torch's sampling when the policy is stochastic."""
        if seed is not None and not self.deterministic:
            import torch

            torch.manual_seed(seed)

    def act(
        self, observations: dict[str, np.ndarray], infos: dict[str, dict] | None = None
    ) -> dict[str, np.ndarray]:
        """One action (2,) float32 in [-1, 1] per agent in `observations`."""
        if not observations:
            return {}
        agents = list(observations)
        batch = np.stack([np.asarray(observations[a], dtype=np.float32) for a in agents])
        actions, _ = self.model.predict(batch, deterministic=self.deterministic)
        actions = np.clip(np.asarray(actions, dtype=np.float32), -1.0, 1.0)
        return {a: actions[i] for i, a in enumerate(agents)}

    def maps(self) -> dict[str, Any]:
        """{}: a PPO policy keeps no maps of its own."""
        return {}


def load_policy_spec(spec: str, deterministic: bool = True) -> PPOPolicy:
    """The policy of an agent spec ``"ppo:path/to/policy.zip"``."""
    if not spec.startswith(SPEC_PREFIX) or not spec[len(SPEC_PREFIX) :]:
        raise ValueError(f"a PPO agent spec is 'ppo:PATH.zip', got {spec!r}")
    return PPOPolicy.load(spec[len(SPEC_PREFIX) :], deterministic=deterministic)
