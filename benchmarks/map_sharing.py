"""Paper agent with and without map sharing between its robots (printed, not asserted).

Modes of ``PaperConfig.share_maps``: "off" (the paper: each robot maps alone), "start_poses"
(frames linked by the start poses the env shares) and "merge" (frames linked by merging the
robots' cognitive maps). Per episode: coverage at 1,000 / 2,000 / 3,000 steps, steps to 90 %
coverage, the step the frames were linked and the linked transform's error against the
truth (m, deg), wall collisions and the agent's compute (ms per robot-step).

Run: .venv/bin/python benchmarks/map_sharing.py [--steps 3000] [--world-seeds 5] [--robots 2]
"""

from __future__ import annotations

import argparse
import math

import numpy as np

import cogmap_env
from cogmap_env.agents import run_episode
from cogmap_env.agents.paper import PaperAgent, PaperConfig
from cogmap_env.merging import true_relative_transform
from cogmap_env.merging.geometry import compose, invert

MODES = ("off", "start_poses", "merge")


def link_error(env, agent: PaperAgent) -> tuple[float, float]:
    """Worst error (m, deg) of the linked transforms against the true relative poses."""
    t = agent.sharing.transforms
    if len(t) < 2:
        return math.nan, math.nan
    starts = dict(zip(env.unwrapped.possible_agents, env.unwrapped.start_poses, strict=True))
    ref = min(t)
    worst = (0.0, 0.0)
    for a in t:
        est = compose(invert(t[ref]), t[a])
        true = true_relative_transform(starts[ref], starts[a])
        d = math.hypot(est[0] - true[0], est[1] - true[1])
        r = abs(math.degrees(math.remainder(est[2] - true[2], math.tau)))
        worst = (max(worst[0], d), max(worst[1], r))
    return worst


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--world-seeds", type=int, default=5, help="generated worlds per kind")
    ap.add_argument("--robots", type=int, default=2)
    args = ap.parse_args()
    worlds = [("paper_two_robots", None)] + [
        (kind, s)
        for kind in ("generated:rooms", "generated:obstacles")
        for s in range(args.world_seeds)
    ]
    print(
        f"{'world':<22}{'ws':>3} {'mode':<12}{'c@1000':>7}{'c@2000':>7}{'c@end':>7}"
        f"{'to90':>6}{'linked':>7}{'err m':>7}{'err deg':>8}{'wall':>5}{'ms/rs':>7}"
    )
    rows: dict[str, list[tuple[float, ...]]] = {m: [] for m in MODES}
    for world, ws in worlds:
        for mode in MODES:
            env = cogmap_env.parallel_env(
                world=world,
                world_seed=ws,
                n_robots=args.robots,
                max_cycles=args.steps,
                share_start_poses=mode == "start_poses",
            )
            agent = PaperAgent(PaperConfig(share_maps=mode))
            r = run_episode(env, agent, seed=0)
            cov = r.series["coverage"]
            to90 = next((i + 1 for i, c in enumerate(cov) if c >= 0.9), math.nan)
            linked = agent.sharing.links[0][0] if agent.sharing.links else math.nan
            err = link_error(env, agent)
            ms = 1000.0 * r.agent_seconds / max(1, r.steps * args.robots)
            row = (
                cov[min(999, len(cov) - 1)],
                cov[min(1999, len(cov) - 1)],
                cov[-1],
                to90,
                linked,
                *err,
                r.metrics["wall_collisions"],
                ms,
            )
            rows[mode].append(row)
            print(
                f"{world:<22}{'' if ws is None else ws:>3} {mode:<12}{row[0]:7.3f}{row[1]:7.3f}"
                f"{row[2]:7.3f}{row[3]:6.0f}{row[4]:7.0f}{row[5]:7.2f}{row[6]:8.1f}"
                f"{row[7]:5d}{row[8]:7.3f}",
                flush=True,
            )
    print("mean over worlds (to90: over episodes reaching 90 %)")
    for mode, rs in rows.items():
        a = np.array(rs, dtype=float)
        reached = np.isfinite(a[:, 3])
        to90 = np.nanmean(a[:, 3]) if reached.any() else math.nan
        worst = np.nanmax(a[:, 5]) if np.isfinite(a[:, 5]).any() else math.nan
        print(
            f"  {mode:<12} c@1000 {a[:, 0].mean():.3f}  c@2000 {a[:, 1].mean():.3f}  "
            f"c@end {a[:, 2].mean():.3f}  to90 {to90:.0f} ({reached.sum()}/{len(a)})  "
            f"linked {np.isfinite(a[:, 4]).sum()}/{len(a)}  worst link error {worst:.2f} m  "
            f"wall {a[:, 7].sum():.0f}  ms/rs {a[:, 8].mean():.3f}"
        )


if __name__ == "__main__":
    main()
