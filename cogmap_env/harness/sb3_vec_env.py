"""Stable-Baselines3 vector environments over the parallel env, with parameter sharing.

`make_sb3_vec_env` builds the SuperSuit 3.11 stack (``pettingzoo_env_to_vec_env_v1`` +
``concat_vec_envs_v1(base_class="stable_baselines3")``): one SB3 env index per
(env copy, robot), copy-major, so one policy drives every robot. `SuperSuitFix` wraps that
stack and repairs what SuperSuit gets wrong for SB3 (checked against SuperSuit 3.11.0 and
SB3 2.9.2):

- ``VecEnv.seed`` raised ``AttributeError`` (so did ``PPO(seed=...)``), and ``reset()``
  ignored seeds: `SuperSuitFix.seed` stores the seed and the next ``reset()`` seeds copy
  ``k`` with ``seed * SEED_STRIDE + k`` (SuperSuit adds the copy index).
- a ``max_cycles`` truncation reached SB3 as a plain ``done`` without
  ``TimeLimit.truncated``, so SB3 never bootstrapped it: the flag is now set (the
  ``terminal_observation`` SuperSuit stores is kept) and SB3 adds ``gamma * V(s_T)``.
- the env's end-of-episode metrics are info `EPISODE_INFO` ("cogmap_episode"), so SB3's
  "episode" info (return ``r``, length ``l``, written by VecMonitor) does not touch them.
- with several copies per worker process, SuperSuit seeds copies with overlapping seeds
  (worker ``i``, copy ``j`` gets ``seed + i + j``), so some copies replay identical
  episodes: `make_sb3_vec_env` runs one copy per process, and `SuperSuitFix` refuses a stack
  that holds several copies in one process.

The copies are `cogmap_env.wrappers.WorldFamilyEnv` (re-exported here), which draws a new
world (spec and, for a family, generator seed) at every reset, so that copies train on a
mix of generated worlds.

`make_sb3_vec_env` gives, by default, the batched in-process
`cogmap_env.harness.sb3_batched.BatchedSB3VecEnv` (the same episodes, no SuperSuit, no
workers); the SuperSuit stack serves subprocess workers, the shield and action repeat.

Needs the ``train`` extra (``pip install cogmap-env[train]``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from cogmap_env.harness.sb3_batched import SEED_STRIDE, BatchedSB3VecEnv
from cogmap_env.info_keys import EPISODE_INFO  # noqa: F401 - re-exported
from cogmap_env.wrappers import WorldFamilyEnv  # noqa: F401 - re-exported

try:
    import supersuit
    from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper
    from supersuit.vector.multiproc_vec import ProcConcatVec
except ImportError as exc:  # pragma: no cover - depends on the installed extras
    raise ImportError(
        "cogmap_env.harness.sb3_vec_env needs stable-baselines3 and supersuit: "
        "pip install cogmap-env[train]"
    ) from exc


class SuperSuitFix(VecEnvWrapper):
    """Seeding and truncation bootstrapping for SuperSuit's SB3 vector env (module docstring).

    `venv` is what ``supersuit.concat_vec_envs_v1(..., base_class="stable_baselines3")``
    returns and `n_agents` the number of robots per copy. The gymnasium vector env inside it
    (its ``venv``) is stepped directly, because SuperSuit's SB3 wrapper merges terminations
    and truncations into ``dones``.
    """

    def __init__(self, venv: VecEnv, n_agents: int) -> None:
        inner = getattr(venv, "venv", None)
        if inner is None or not hasattr(inner, "step_wait"):
            raise TypeError("SuperSuitFix wraps concat_vec_envs_v1(base_class='stable_baselines3')")
        if isinstance(inner, ProcConcatVec) and np.diff(inner.idx_starts).max() > n_agents:
            raise ValueError(
                "SuperSuit seeds several env copies in one worker process with overlapping "
                "seeds: use num_cpus equal to the number of copies (or 0)"
            )
        self._inner = inner
        self._n_agents = int(n_agents)
        self._seed: int | None = None
        super().__init__(venv)

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        """Attributes of the copies; ``render_mode`` is the parallel env's, for every index."""
        if attr_name == "render_mode":
            return [getattr(self._inner, "render_mode", None)] * self.num_envs
        return self.venv.get_attr(attr_name, indices)

    def seed(self, seed: int | None = None) -> list[int | None]:
        """Seed the next ``reset()``: copy k gets ``seed * SEED_STRIDE + k``.

        Returns the reset seed of each SB3 index (the robots of a copy share it).
        """
        self._seed = None if seed is None else int(seed)
        if seed is None:
            return [None] * self.num_envs
        base = self._seed * SEED_STRIDE
        return [base + i // self._n_agents for i in range(self.num_envs)]

    def reset(self) -> np.ndarray:
        """Reset every copy (seeded once after `seed`); infos go to ``reset_infos``."""
        if self._seed is not None:
            obs, infos = self._inner.reset(seed=self._seed * SEED_STRIDE)
            self._seed = None
        else:
            obs, infos = self._inner.reset()
        self.reset_infos = [dict(i) for i in infos]
        return obs

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict]]:
        """SB3 step: ``dones = terminated | truncated``; truncations flagged for bootstrapping."""
        obs, rewards, terms, truncs, infos = self._inner.step_wait()
        terms = np.asarray(terms, dtype=bool)
        truncs = np.asarray(truncs, dtype=bool)
        # SuperSuit's worker infos may alias one dict across indices: copy before writing.
        infos = [dict(info) for info in infos]
        for i in np.flatnonzero(terms | truncs):
            infos[i]["TimeLimit.truncated"] = bool(truncs[i] and not terms[i])
        return obs, np.asarray(rewards, dtype=np.float32), terms | truncs, infos


def make_sb3_vec_env(
    n_envs: int = 1,
    worlds: Sequence[str] = ("paper_two_robots",),
    subprocesses: bool = False,
    shield: bool = False,
    action_repeat: int = 1,
    batched: bool | None = None,
    **env_kwargs: Any,
) -> VecEnv:
    """An SB3 VecEnv of `n_envs` copies of `WorldFamilyEnv`, one index per (copy, robot).

    Index ``k * n_robots + r`` is robot ``r`` of copy ``k``. By default (`batched` None) it
    is `cogmap_env.harness.sb3_batched.BatchedSB3VecEnv`, all copies in this process in one
    batched `cogmap_env.vector_env.CogMapVectorEnv`, giving the same episodes as the
    SuperSuit stack; `subprocesses` (each copy its own worker process: close the env to stop
    them), `shield`, ``obs_mode="dict"``, a custom ``sensor_model`` or ``batched=False``
    build the SuperSuit stack (`SuperSuitFix`) instead. Seed with
    ``env.seed(s)`` (or ``PPO(seed=s)``) before the first ``reset()``.
    """
    if n_envs < 1:
        raise ValueError(f"n_envs must be >= 1, got {n_envs}")
    if batched is None:
        batched = not (
            subprocesses
            or shield
            or env_kwargs.get("obs_mode", "vector") != "vector"
            or env_kwargs.get("sensor_model") is not None
            or env_kwargs.get("render_mode") is not None
        )
    if batched:
        if subprocesses or shield:
            raise ValueError(
                "the batched vec env runs in-process without the shield: pass batched=False "
                "for those"
            )
        return BatchedSB3VecEnv(n_envs, worlds, action_repeat=action_repeat, **env_kwargs)
    par_env = WorldFamilyEnv(worlds, shield=shield, action_repeat=action_repeat, **env_kwargs)
    n_agents = len(par_env.possible_agents)
    markov = supersuit.pettingzoo_env_to_vec_env_v1(par_env)
    num_cpus = n_envs if subprocesses and n_envs > 1 else 0
    venv = supersuit.concat_vec_envs_v1(
        markov, n_envs, num_cpus=num_cpus, base_class="stable_baselines3"
    )
    try:
        return SuperSuitFix(venv, n_agents)
    except BaseException:
        venv.close()
        raise
