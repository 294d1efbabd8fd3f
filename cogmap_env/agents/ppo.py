"""A trained PPO explorer used as a team policy; loading a policy file never unpickles.

``PPOPolicy.load("runs/ppo/policy.json")`` or ``make_policy("ppo:runs/ppo/policy.json")``
gives a policy with the shared `Policy` API: every robot is driven by the same network from
its own observation (parameter sharing, as in ``baselines/train_ppo.py``). Policy files are
the safe format of `cogmap_env.agents.ppo_format` (weights .npz + settings .json), or an SB3
``model.save`` .zip read without unpickling (its ``policy.pth`` as plain tensors and plain
JSON values of its ``data``; SB3's ``PPO.load`` is never called): a policy file runs no
code. A policy trained behind the collision shield (``train_ppo.py --shield``) records it
(attribute `SHIELD_ATTRIBUTE`, setting ``shield``) and is evaluated behind the same shield.
stable-baselines3 and torch are imported only when a policy is loaded (the ``train`` extra).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from cogmap_env.agents.base import HeldActions
from cogmap_env.agents.ppo_format import REPEAT_ATTRIBUTE, SHIELD_ATTRIBUTE
from cogmap_env.agents.shield import Shield

SPEC_PREFIX = "ppo:"


class PPOPolicy:
    """A team policy from a stable-baselines3 actor-critic network shared by every robot.

    Args:
        model: a ``stable_baselines3.PPO`` (its ``.policy`` is used) or an SB3
            ``ActorCriticPolicy`` whose observation space is the env's ``Box(21,)``
            (``obs_mode="vector"``) or its Dict of vector and map crop (``obs_mode="dict"``,
            recorded in `obs_mode`), and action space ``Box(-1, 1, (2,))``.
        deterministic: act with the mean action (True) or sample from the policy.
        shield: pass actions through the collision shield (`cogmap_env.agents.shield`);
            None: as the model was trained (its `SHIELD_ATTRIBUTE`, default off).
        action_repeat: env steps each network action is held for; None: the model's
            `REPEAT_ATTRIBUTE` (default 1).
    """

    def __init__(
        self,
        model: Any,
        deterministic: bool = True,
        shield: bool | None = None,
        action_repeat: int | None = None,
    ) -> None:
        #: The SB3 actor-critic network that acts (``model.policy`` for a PPO model).
        self.network = getattr(model, "policy", model)
        self.deterministic = deterministic
        if shield is None:
            shield = bool(getattr(model, SHIELD_ATTRIBUTE, False))
        self.shield = Shield() if shield else None
        #: The env observation mode the model was trained on (run_episode's env must match).
        self.obs_mode = "dict" if hasattr(self.network.observation_space, "spaces") else "vector"
        #: Env steps each network action is held for (as trained, `REPEAT_ATTRIBUTE`).
        if action_repeat is None:
            action_repeat = int(getattr(model, REPEAT_ATTRIBUTE, 1))
        self._hold = HeldActions(action_repeat)

    @property
    def model(self) -> Any:
        """For code written against the former PPO-model attribute: ``.model.policy`` is
        `network` (no PPO model is ever loaded from a file)."""
        from types import SimpleNamespace

        return SimpleNamespace(policy=self.network)

    @classmethod
    def load(
        cls,
        path: str | Path,
        deterministic: bool = True,
        device: str = "cpu",
        shield: bool | None = None,
    ) -> PPOPolicy:
        """The policy saved at `path`: a safe-format ``.json`` (+ ``.npz``, or their common
        stem) or an SB3 ``.zip``, both read without unpickling
        (`cogmap_env.agents.ppo_format.load_any`). `device` must be "cpu".

        Raises `ppo_format.PolicyNotFoundError` (a FileNotFoundError) when nothing is at
        `path` and `ppo_format.PolicyFileError` (a ValueError) for a file it refuses.
        """
        from cogmap_env.agents.ppo_format import PolicyFileError, load_any

        if device != "cpu":
            raise PolicyFileError(f"PPO policies load on device 'cpu', got {device!r}")
        network, settings = load_any(path)
        return cls(
            network,
            deterministic=deterministic,
            shield=settings["shield"] if shield is None else shield,
            action_repeat=settings["action_repeat"],
        )

    def reset(self, seed: int | None = None) -> None:
        """Start an episode; `seed` seeds torch's sampling when the policy is stochastic."""
        if self.shield is not None:
            self.shield.reset()
        self._hold.reset()
        if seed is not None and not self.deterministic:
            import torch

            torch.manual_seed(seed)

    def act(
        self, observations: dict[str, np.ndarray], infos: dict[str, dict] | None = None
    ) -> dict[str, np.ndarray]:
        """One action (2,) float32 in [-1, 1] per agent in `observations`."""
        if not observations:
            return {}
        out = self._hold.act(observations, self._network)
        if self.shield is not None:
            out = self.shield.filter(observations, out)
        return out

    @property
    def action_repeat(self) -> int:
        """Env steps each network action is held for."""
        return self._hold.repeat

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
        actions, _ = self.network.predict(batch, deterministic=self.deterministic)
        actions = np.clip(np.asarray(actions, dtype=np.float32), -1.0, 1.0)
        return {a: actions[i] for i, a in enumerate(agents)}

    def maps(self) -> dict[str, Any]:
        """{}: a PPO policy keeps no maps of its own."""
        return {}


#: ``"ppo:bundled"`` names the PPO explorer shipped with the package (README, Results).
BUNDLED = "bundled"


def bundled_policy_path() -> Path:
    """The shipped PPO explorer's settings file (``cogmap_env/data/ppo_explorer.json``,
    weights in ``ppo_explorer.npz``; the safe format of `cogmap_env.agents.ppo_format`)."""
    return Path(__file__).resolve().parents[1] / "data" / "ppo_explorer.json"


def load_policy_spec(spec: str, deterministic: bool = True) -> PPOPolicy:
    """The policy of an agent spec ``"ppo:path/to/policy.json"`` (or an SB3 ``.zip``, read
    without unpickling; ``"ppo:bundled"``: the shipped explorer, `bundled_policy_path`), with
    optional settings after ``?``: ``sample=1`` (sample actions instead of the mean),
    ``shield=0|1`` (override the shield the model was trained with), e.g.
    ``"ppo:runs/ppo/policy.json?sample=1"``."""
    if not isinstance(spec, str) or not spec.startswith(SPEC_PREFIX) or not spec[4:]:
        raise ValueError(
            f"a PPO agent spec is 'ppo:PATH[.json|.zip][?sample=1&shield=1]', got {spec!r:.80}"
        )
    path, _, query = spec[len(SPEC_PREFIX) :].partition("?")
    if path == BUNDLED:
        path = str(bundled_policy_path())
    settings = {"sample": not deterministic, "shield": None}
    for item in filter(None, query.split("&")):
        key, _, value = item.partition("=")
        if key not in settings or value not in ("0", "1"):
            raise ValueError(
                f"bad PPO spec setting {item!r:.60} in {spec!r:.80}: use sample=0|1 or shield=0|1"
            )
        settings[key] = value == "1"
    return PPOPolicy.load(path, deterministic=not settings["sample"], shield=settings["shield"])
