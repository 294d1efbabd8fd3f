"""Pictures of a merge: both corner graphs with matched corners numbered alike (as in the
paper's figures 8-9) and the merged map. matplotlib (Agg) is imported only when drawing."""

from __future__ import annotations

from pathlib import Path

import networkx as nx
import numpy as np

from cogmap_env.merging.geometry import apply
from cogmap_env.merging.inputs import MergeResult, as_merge_input


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _draw_graph(
    ax, graph: nx.Graph, occupied: np.ndarray, transform=None, colour="k", free=None
) -> dict:
    """Draw free cells (if given), occupied cells, boundaries and corners; returns node ->
    drawn position."""
    t = transform or (0.0, 0.0, 0.0)
    if free is not None and len(free):
        pts = apply(t, free)
        ax.plot(pts[:, 0], pts[:, 1], ",", color="0.9" if colour == "k" else "#cfe0f0")
    if len(occupied):
        pts = apply(t, occupied)
        ax.plot(pts[:, 0], pts[:, 1], ".", color="0.35", ms=1.5)
    pos = {n: apply(t, np.array([d["pos"]]))[0] for n, d in graph.nodes(data=True)}
    for u, v in graph.edges:
        ax.plot([pos[u][0], pos[v][0]], [pos[u][1], pos[v][1]], "-", color=colour, lw=1)
    for n, d in graph.nodes(data=True):
        marker = "o" if d.get("kind") == "convex" else "s"
        ax.plot(*pos[n], marker, color=colour, ms=3, mfc="none")
    ax.set_aspect("equal")
    return pos


def draw_match(map_a: object, map_b: object, result: MergeResult, path: str | Path) -> Path:
    """Save a PNG: map A, map B (matched corners numbered 1..k in both) and B laid onto A."""
    plt = _pyplot()
    a, b = as_merge_input(map_a), as_merge_input(map_b)
    fig, axes = plt.subplots(1, 3, figsize=(15, 5))
    pos_a = _draw_graph(axes[0], a.corner_graph, a.occupied, free=a.free)
    pos_b = _draw_graph(axes[1], b.corner_graph, b.occupied, colour="tab:blue", free=b.free)
    for k, (na, nb) in enumerate(result.matches, start=1):
        axes[0].annotate(str(k), pos_a[na], color="tab:red", fontsize=8)
        axes[1].annotate(str(k), pos_b[nb], color="tab:red", fontsize=8)
    axes[0].set_title("map A")
    axes[1].set_title("map B")
    _draw_graph(axes[2], a.corner_graph, a.occupied, free=a.free)
    if result.transform is not None:
        _draw_graph(
            axes[2], b.corner_graph, b.occupied, result.transform, colour="tab:blue", free=b.free
        )
    x, y, th = result.transform or (0.0, 0.0, 0.0)
    axes[2].set_title(
        f"{'merged' if result.accepted else 'NOT merged'}: ({x:.2f}, {y:.2f}, "
        f"{np.rad2deg(th):.1f} deg), {len(result.matches)} matches\n{result.reason}",
        fontsize=9,
    )
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def draw_fused(fused, path: str | Path) -> Path:
    """Save a PNG of a :class:`~cogmap_env.merging.merge.FusedMap`: cells and merged corners."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 7))
    if len(fused.free):
        ax.plot(fused.free[:, 0], fused.free[:, 1], ",", color="0.85")
    _draw_graph(ax, fused.corner_graph, fused.occupied)
    for _, d in fused.corner_graph.nodes(data=True):
        if len(d.get("members", ())) > 1:
            ax.plot(*d["pos"], "x", color="tab:red", ms=5)
    ax.set_title("merged map (x: corners seen by several robots)")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def save_merge_figure(result: MergeResult, map_a: object, map_b: object, path: str | Path) -> Path:
    """Save the PNG of a two-map merge (:func:`draw_match`): map A, map B with their matched
    corners numbered 1..k alike (the paper's figures 8-9) and B laid onto A. Maps are anything
    :func:`~cogmap_env.merging.inputs.as_merge_input` takes, e.g. two robots' grids."""
    return draw_match(map_a, map_b, result, path)
