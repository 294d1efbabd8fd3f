"""The same seed gives the same episode, in this process and in another one."""

from __future__ import annotations

import hashlib
import subprocess
import sys
from pathlib import Path

import numpy as np

import cogmap_env


def episode_digest() -> str:
    env = cogmap_env.parallel_env(world="paper_two_robots", max_cycles=1000)
    env.reset(seed=123)
    rng = np.random.default_rng(99)
    h = hashlib.sha256()
    for _ in range(1000):
        acts = {a: rng.uniform(-1, 1, 2) for a in env.possible_agents}
        obs, *_ = env.step(acts)
        for a in env.possible_agents:
            h.update(obs[a].tobytes())
    return h.hexdigest()


def test_same_seed_same_episode_across_processes():
    here = episode_digest()
    assert here == episode_digest()
    code = "from tests.test_determinism import episode_digest; print(episode_digest())"
    root = Path(__file__).resolve().parents[1]
    other = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=root)
    assert other.returncode == 0, other.stderr
    assert other.stdout.strip() == here


def test_different_seed_different_episode():
    env = cogmap_env.parallel_env(max_cycles=10)
    a = env.reset(seed=1)[0]["robot_0"]
    b = env.reset(seed=2)[0]["robot_0"]
    assert not np.array_equal(a, b)
