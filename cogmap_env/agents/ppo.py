"""A trained PPO explorer (stable-baselines3 .zip) used as a team policy.

``PPOPolicy.load("runs/ppo/policy.zip")`` or ``load_policy_spec("ppo:runs/ppo/policy.zip")``
gives a policy with the shared `Policy` API: every robot is driven by the same network from
its own observation (parameter sharing, as in ``baselines/train_ppo.py``). A policy trained
behind the collision shield (``train_ppo.py --shield``) records it in the saved model
(attribute `SHIELD_ATTRIBUTE`) and is evaluated behind the same shield. stable-baselines3
and torch are imported only when a policy is loaded (the ``train`` extra).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from cogmap_env.agents.shield import Shield

SPEC_PREFIX = "ppo:"
#: Model attributes (saved in the .zip by SB3) set by ``train_ppo.py --shield`` and
#: ``--action-repeat``.
SHIELD_ATTRIBUTE = "cogmap_shield"
REPEAT_ATTRIBUTE = "cogmap_action_repeat"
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
            (``obs_mode="vector"``) or its Dict of vector and map crop (``obs_mode="dict"``,
            recorded in `obs_mode`), and action space ``Box(-1, 1, (2,))``.
        deterministic: act with the mean action (True) or sample from the policy.
        shield: pass actions through the collision shield (`cogmap_env.agents.shield`);
            None: as the model was trained (its `SHIELD_ATTRIBUTE`, default off).
    """

    def __init__(self, model: Any, deterministic: bool = True, shield: bool | None = None) -> None:
        self.model = model
        self.deterministic = deterministic
        if shield is None:
            shield = bool(getattr(model, SHIELD_ATTRIBUTE, False))
        self.shield = Shield() if shield else None
        #: The env observation mode the model was trained on (run_episode's env must match).
        self.obs_mode = "dict" if hasattr(model.observation_space, "spaces") else "vector"
        #: Env steps each network action is held for (as trained, `REPEAT_ATTRIBUTE`).
        self.action_repeat = int(getattr(model, REPEAT_ATTRIBUTE, 1))
        self._held: dict[str, np.ndarray] = {}
        self._steps = 0

    @classmethod
    def load(
        cls,
        path: str | Path,
        deterministic: bool = True,
        device: str = "cpu",
        shield: bool | None = None,
    ) -> PPOPolicy:
        """The policy saved at `path` (a .zip written by SB3 ``model.save``)."""
        path = Path(path)
        if not path.is_file() and path.with_suffix(".zip").is_file():
            path = path.with_suffix(".zip")
        if not path.is_file():
            raise FileNotFoundError(f"no PPO policy at {str(path)!r}")
        model = _import_ppo().load(path, device=device)
        return cls(model, deterministic=deterministic, shield=shield)

    def reset(self, seed: int | None = None) -> None:
        """Start an episode; `seed` seeds torch's sampling when the policy is stochastic."""
        if self.shield is not None:
            self.shield.reset()
        self._held, self._steps = {}, 0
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
        hold = self._steps % self.action_repeat != 0 and set(agents) <= set(self._held)
        self._steps += 1
        out = {a: self._held[a] for a in agents} if hold else self._network(observations)
        self._held = out
        if self.shield is not None:
            out = self.shield.filter(observations, out)
        return out

    def _network(self, observations: dict[str, Any]) -> dict[str, np.ndarray]:
        """The network's actions (clipped to [-1, 1]) for `observations`."""
        agents = list(observations)
        if self.obs_mode == "dict":
            first = observations[agents[0]]
            if not isinstance(first, dict):
                raise ValueError(
                    "this PPO policy was trained on obs_mode='dict' observations: "
                    "create the env with obs_mode='dict'"
                )
            batch = {k: np.stack([observations[a][k] for a in agents]) for k in first}
        else:
            batch = np.stack([np.asarray(observations[a], dtype=np.float32) for a in agents])
        actions, _ = self.model.predict(batch, deterministic=self.deterministic)
        actions = np.clip(np.asarray(actions, dtype=np.float32), -1.0, 1.0)
        return {a: actions[i] for i, a in enumerate(agents)}

    def maps(self) -> dict[str, Any]:
        """{}: a PPO policy keeps no maps of its own."""
        return {}


def load_policy_spec(spec: str, deterministic: bool = True) -> PPOPolicy:
    """The policy of an agent spec ``"ppo:path/to/policy.zip"``, with optional settings
    after ``?``: ``sample=1`` (sample actions instead of the mean), ``shield=0|1`` (override
    the shield the model was trained with), e.g. ``"ppo:runs/ppo/policy.zip?sample=1"``."""
    if not spec.startswith(SPEC_PREFIX) or not spec[len(SPEC_PREFIX) :]:
        raise ValueError(f"a PPO agent spec is 'ppo:PATH.zip[?sample=1&shield=1]', got {spec!r}")
    path, _, query = spec[len(SPEC_PREFIX) :].partition("?")
    settings = {"sample": not deterministic, "shield": None}
    for item in filter(None, query.split("&")):
        key, _, value = item.partition("=")
        if key not in settings or value not in ("0", "1"):
            raise ValueError(
                f"bad PPO spec setting {item!r} in {spec!r}: use sample=0|1 or shield=0|1"
            )
        settings[key] = value == "1"
    return PPOPolicy.load(path, deterministic=not settings["sample"], shield=settings["shield"])
