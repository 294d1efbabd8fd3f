"""A Stable-Baselines3 `VecEnv` on the batched `cogmap_env.vector_env.CogMapVectorEnv`.

One SB3 index per robot (parameter sharing): index ``k * N + i`` is robot i of world k,
copy-major as `cogmap_env.harness.sb3_vec_env.make_sb3_vec_env`'s SuperSuit stack, with
neither SuperSuit nor worker processes. World k is a
`cogmap_env.harness.sb3_vec_env.WorldFamilyEnv` (a world spec drawn at every reset) and
``seed(s)`` makes the next ``reset()`` seed world k with ``s * SEED_STRIDE + k``, as
`SuperSuitFix` does, so both give the same episodes.

Per step, SB3 gets observations (M * N, 21) float32, rewards (M * N,) float32 (each
robot's own reward), dones (M * N,) (a world's robots end together) and one info dict per
index: empty during an episode; at its end ``terminal_observation`` (21,),
``TimeLimit.truncated`` (True for a ``max_cycles`` truncation, so SB3 bootstraps it) and
the single env's last info of that robot with ``"cogmap_episode"`` (`EPISODE_INFO`).
The whole episode's per-step infos are `CogMapVectorEnv`'s (``venv.core``).
``env_seconds`` and ``env_cpu_seconds`` add up the wall and process CPU time (s) spent in
``reset`` and ``step_wait``, so a trainer can report the env's share of its time.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from cogmap_env.vector_env import CogMapVectorEnv

#: Copy k of a vector env seeded with s is reset with seed s * SEED_STRIDE + k, so runs with
#: consecutive seeds share no copy seed (for fewer than SEED_STRIDE copies); the SuperSuit
#: stack (`cogmap_env.harness.sb3_vec_env.SuperSuitFix`) uses the same.
SEED_STRIDE = 10_000


class BatchedSB3VecEnv(VecEnv):
    """SB3 VecEnv of `n_envs` batched worlds x N robots (module docstring).

    | array | shape | dtype | meaning |
    |---|---|---|---|
    | observation | (n_envs * N, 21) | float32 | one robot's `CogMapEnv` observation |
    | action | (n_envs * N, 2) | float32 | speed and turn fractions in [-1, 1] |

    Args:
        n_envs: worlds M.
        worlds: world specs drawn at every reset (`WorldFamilyEnv`).
        action_repeat: apply each action for this many 100 ms steps, summing each robot's
            rewards; a world whose episode ends inside a repeat waits, reset, for the next
            action (as `cogmap_env.wrappers.ActionRepeat` under SuperSuit).
        **env_kwargs: the other `CogMapVectorEnv` / `CogMapEnv` arguments (n_robots,
            max_cycles, ...).
    """

    def __init__(
        self,
        n_envs: int = 1,
        worlds: Sequence[str] = ("paper_two_robots",),
        action_repeat: int = 1,
        **env_kwargs: Any,
    ) -> None:
        if isinstance(worlds, str) or not list(worlds):
            raise ValueError("worlds must be a non-empty sequence of world specs")
        if int(action_repeat) != action_repeat or action_repeat < 1:
            raise ValueError(f"action repeat must be a whole number >= 1, got {action_repeat!r}")
        self.action_repeat = int(action_repeat)
        self.core = CogMapVectorEnv(
            num_envs=n_envs, world=list(worlds), draw_worlds=True, **env_kwargs
        )
        self.n_robots = self.core.n_robots
        self.render_mode = None
        self._seed: int | None = None
        self._actions: np.ndarray | None = None
        #: Wall and process CPU time (s) spent in `reset` and `step_wait` so far.
        self.env_seconds = 0.0
        self.env_cpu_seconds = 0.0
        super().__init__(
            self.core.num_envs * self.n_robots,
            self.core.single_observation_space,
            self.core.single_action_space,
        )

    def seed(self, seed: int | None = None) -> list[int | None]:
        """Seed the next ``reset()``: world k gets ``seed * SEED_STRIDE + k``; returns each
        index's world seed."""
        self._seed = None if seed is None else int(seed)
        if seed is None:
            return [None] * self.num_envs
        base = self._seed * SEED_STRIDE
        return [base + i // self.n_robots for i in range(self.num_envs)]

    def reset(self) -> np.ndarray:
        """Reset every world (seeded once after `seed`); observations (M * N, 21)."""
        wall, cpu = time.perf_counter(), time.process_time()
        seed = None if self._seed is None else self._seed * SEED_STRIDE
        self._seed = None
        obs, infos = self.core.reset(seed=seed)
        self.reset_infos = [{} for _ in range(self.num_envs)]
        self.env_seconds += time.perf_counter() - wall
        self.env_cpu_seconds += time.process_time() - cpu
        return obs.reshape(self.num_envs, -1)

    def step_async(self, actions: np.ndarray) -> None:
        """Store actions (M * N, 2) for `step_wait`."""
        self._actions = actions

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict]]:
        """Step every world; finished worlds reset in the same step (terminal obs in infos)."""
        if self._actions is None:
            raise RuntimeError("step_wait() without step_async()")
        wall, cpu = time.perf_counter(), time.process_time()
        actions, self._actions = self._actions, None
        actions = np.asarray(actions)
        n = self.n_robots
        out: list[dict] = [{} for _ in range(self.num_envs)]
        agents = self.core.possible_agents
        m = self.core.num_envs
        awake = np.ones(m, dtype=bool)
        ended = np.zeros(m, dtype=bool)
        total = np.zeros((m, n))
        for repeat in range(self.action_repeat):
            obs, rewards, term, trunc, infos = self.core.step(actions, awake if repeat else None)
            total += rewards  # robot by robot from 0.0, as ActionRepeat sums
            done = term | trunc
            if "final_obs" in infos:
                for k in np.flatnonzero(infos["_final_obs"]).tolist():
                    final_obs, final_info = infos["final_obs"][k], infos["final_info"][k]
                    truncated = bool(trunc[k] and not term[k])
                    for i, agent in enumerate(agents):
                        info = out[k * n + i]
                        info.update(final_info[agent])
                        info["terminal_observation"] = final_obs[i]
                        info["TimeLimit.truncated"] = truncated
            ended |= done
            awake &= ~done
            if not awake.any():
                break
        self.env_seconds += time.perf_counter() - wall
        self.env_cpu_seconds += time.process_time() - cpu
        return (
            obs.reshape(self.num_envs, -1),
            total.reshape(-1).astype(np.float32),
            np.repeat(ended, n),
            out,
        )

    def close(self) -> None:
        """Close the worlds."""
        self.core.close()

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        """An attribute of each index's world env (``render_mode``: None)."""
        idx = self._get_indices(indices)
        if attr_name == "render_mode":
            return [None] * len(idx)
        return [getattr(self.core.envs[i // self.n_robots], attr_name) for i in idx]

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        """Refused: the worlds' settings are fixed at construction."""
        raise AttributeError(f"BatchedSB3VecEnv does not set attributes ({attr_name!r})")

    def env_method(
        self, method_name: str, *method_args: Any, indices: Any = None, **method_kwargs: Any
    ) -> list[Any]:
        """Call a method of each index's world env."""
        idx = self._get_indices(indices)
        return [
            getattr(self.core.envs[i // self.n_robots], method_name)(*method_args, **method_kwargs)
            for i in idx
        ]

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        """No index is wrapped in a Gymnasium wrapper."""
        return [False] * len(self._get_indices(indices))
