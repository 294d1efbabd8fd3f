"""The paper's 180 deg hypothesis (section 4.3) on a real episode: figures of a merge.

Runs ``paper_two_robots`` (paper agent, 3 robots, random starts, world seed 1: robots 0 and 2
start 168 deg apart) and, from world seed 0 on, the first episode with a robot pair the merge
refuses as ambiguous because of a twin 150 deg or more away; writes the merge figures (map A,
map B with matched corners, B laid onto A) of the accepted merge, and of the refused one's
pick and its twin, with the reasons.

    .venv/bin/python benchmarks/merging_figure.py [--out out/merging_figure]
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import merging_episodes as me  # noqa: E402

from cogmap_env.merging import merge, save_merge_figure, true_relative_transform  # noqa: E402
from cogmap_env.merging.geometry import transform_error, wrap  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("out/merging_figure"))
    ap.add_argument("--cache", type=Path, default=me.CACHE)
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    args.cache.mkdir(parents=True, exist_ok=True)
    e = me.load_episode(me.run_episode(("paper_two_robots", 1, 3, 3000), args.cache))[-1]
    figures(e, 0, 2, merge(e["cmaps"][0], e["cmaps"][2]), "accepted", args.out)
    for seed in range(8):
        e = me.load_episode(me.run_episode(("paper_two_robots", seed, 3, 3000), args.cache))[-1]
        for i, j in ((0, 1), (0, 2), (1, 2)):
            res = merge(e["cmaps"][i], e["cmaps"][j])
            if not res.reason.startswith("ambiguous") or not res.details.get("rivals"):
                continue
            twin = max(res.details["rivals"], key=lambda r: r[3])[0]
            if abs(np.rad2deg(wrap(twin[2] - res.transform[2]))) >= 150.0:
                print(f"world seed {seed}, robots {i} and {j}:")
                figures(e, i, j, res, "ambiguous", args.out)
                return


def figures(e: dict, i: int, j: int, res, name: str, out: Path) -> None:
    """Write and describe the figures of robots ``i`` and ``j``'s merge ``res``."""
    a, b = e["cmaps"][i], e["cmaps"][j]
    truth = true_relative_transform(e["starts"][i], e["starts"][j])
    dist, ang = transform_error(res.transform, truth, b.occupied.mean(axis=0))
    path = save_merge_figure(res, a, b, out / f"{name}_pick.png")
    print(
        f"{name}: {res.reason}; pick {dist:.2f} m / {np.rad2deg(ang):.1f} deg from the "
        f"start poses' truth, B turned {np.rad2deg(res.transform[2]):.0f} deg -> {path}"
    )
    rivals = res.details.get("rivals", [])
    if rivals:
        twin = max(rivals, key=lambda r: r[3])
        dist, ang = transform_error(twin[0], truth, b.occupied.mean(axis=0))
        alt = replace(res, transform=twin[0], accepted=False, reason="the twin")
        path = save_merge_figure(alt, a, b, out / f"{name}_twin.png")
        print(
            f"  best other transform: acceptance {twin[1]:.3f}, fit {twin[3]:.0f}, "
            f"{dist:.2f} m / {np.rad2deg(ang):.1f} deg from the truth -> {path}"
        )


if __name__ == "__main__":
    main()
