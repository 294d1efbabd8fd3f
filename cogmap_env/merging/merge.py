"""Map merging front end: two maps (:func:`merge`), N robots (:func:`merge_all`), fusion.

Pipeline for two maps: corner-graph hypothesis growing proposes transforms (best supported
first); the top ``max_verify`` with at least ``rival_support_ratio`` of the best support are
screened by a loose check on a sample of cells (``screen_*``), and those that pass are refined
by ICP on occupied cells and verified on the overlap. The best accepted one wins, unless
another clearly different transform is accepted with a similar score (``ambiguity_ratio``):
then the merge is refused as ambiguous, since a wrong merge is worse than none.

Sonar occupancy grids give poor corner graphs (walls as arcs, rounded corners), so when no
corner hypothesis is accepted and both maps have free cells, transforms from image
correlation (:mod:`cogmap_env.merging.grid_correlation`) are refined and verified the same
way (``correlation``: "fallback", "always" or "never"; default "never", "fallback" for grids).
Two grids (``MergeInput.source == "grid"``) use ``GRID_OPTIONS`` (image fallback, calibrated
thresholds) unless the caller overrides them.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace

import networkx as nx
import numpy as np
from scipy.spatial import cKDTree

from cogmap_env.merging.geometry import Transform, apply, compose, invert, transform_error, wrap
from cogmap_env.merging.grid_correlation import CorrelationOptions, correlation_candidates
from cogmap_env.merging.hypothesis_growing import (
    Candidate,
    CornerArrays,
    GrowingOptions,
    corner_matches,
    match_corner_graphs,
)
from cogmap_env.merging.icp import IcpTarget, icp
from cogmap_env.merging.inputs import MergeInput, MergeResult, as_merge_input
from cogmap_env.merging.verification import Raster, VerifyOptions, verify


@dataclass
class MergeOptions:
    """Pipeline settings; ``merge(**options)`` also takes any GrowingOptions/VerifyOptions field."""

    min_matches: int = 2
    max_verify: int = 8
    rival_support_ratio: float = 0.5
    ambiguity_ratio: float = 0.8
    distinct_trans: float = 0.5
    distinct_rot: float = np.deg2rad(5.0)
    use_icp: bool = True
    screen_occupied_index: float = 0.5
    screen_acceptance: float = 0.85
    icp_max_points: int = 1500
    icp_max_dist: float = 0.6
    icp_min_dist: float = 0.15
    correlation: str = "never"
    growing: GrowingOptions = field(default_factory=GrowingOptions)
    verify: VerifyOptions = field(default_factory=VerifyOptions)
    image: CorrelationOptions = field(default_factory=CorrelationOptions)

    @classmethod
    def from_kwargs(cls, **options: object) -> MergeOptions:
        """Options from keyword arguments named after any field of the three option classes."""
        own = {f.name for f in fields(cls)} - {"growing", "verify", "image"}
        grow = {f.name for f in fields(GrowingOptions)}
        ver = {f.name for f in fields(VerifyOptions)}
        img = {f.name for f in fields(CorrelationOptions)}
        kw = {k: v for k, v in options.items() if k in own}
        out = cls(**kw)
        for k, v in options.items():
            if k in own:
                continue
            if k in grow:
                setattr(out.growing, k, v)
            elif k in ver:
                setattr(out.verify, k, v)
            elif k in img:
                setattr(out.image, k, v)
            else:
                raise TypeError(f"unknown merge option {k!r}")
        return out


class _Prepared:
    """A map with its raster, ICP target and subsampled points, computed once."""

    def __init__(self, m: MergeInput, max_points: int) -> None:
        self.map = m
        self.corners = CornerArrays(m.corner_graph)
        self.raster = Raster(m)
        self.target = IcpTarget(m.occupied)
        step = max(1, int(np.ceil(len(m.occupied) / max_points)))
        self.sample = m.occupied[::step]
        free = None if m.free is None else m.free[:: max(1, len(m.free) // max_points)]
        self.screen = MergeInput(m.corner_graph, self.sample, free, m.resolution)


def _distinct(t: Transform, u: Transform, opt: MergeOptions) -> bool:
    return (
        np.hypot(t[0] - u[0], t[1] - u[1]) > opt.distinct_trans
        or abs(wrap(t[2] - u[2])) > opt.distinct_rot
    )


def _verify_candidates(
    pa: _Prepared, pb: _Prepared, cands: list[Candidate], opt: MergeOptions, screen: bool
) -> tuple[list, tuple | None]:
    """Screen (optionally), refine by ICP and verify candidates; distinct transforms only.

    Returns the verified (transform, candidate, verification) triples and the first refused at
    screening (None if none)."""
    loose = replace(
        opt.verify,
        min_acceptance=opt.screen_acceptance,
        min_occupied_index=opt.screen_occupied_index,
        min_overlap_cells=0,
        min_overlap=0.0,
    )
    tried: list[tuple[Transform, Candidate, object]] = []
    refused = None
    for cand in cands:
        t = cand.transform
        if screen:
            quick = verify(pa.map, pb.screen, t, loose, pa.raster, pb.raster)
            if not quick.accepted:
                refused = refused or (t, cand, replace(quick, reason=f"{quick.reason} (screen)"))
                continue
        if opt.use_icp:
            t = icp(pa.target, pb.sample, t, opt.icp_max_dist, opt.icp_min_dist).transform
        if any(not _distinct(t, u, opt) for u, _, _ in tried):
            continue
        tried.append((t, cand, verify(pa.map, pb.map, t, opt.verify, pa.raster, pb.raster)))
    return tried, refused


def _merge_prepared(pa: _Prepared, pb: _Prepared, opt: MergeOptions) -> MergeResult:
    candidates = match_corner_graphs(pa.corners, pb.corners, opt.growing)
    candidates = [c for c in candidates if c.support >= opt.min_matches]
    if candidates:
        floor = opt.rival_support_ratio * candidates[0].support
        candidates = [c for c in candidates if c.support >= floor]
    tried, refused = _verify_candidates(pa, pb, candidates[: opt.max_verify], opt, screen=True)
    corner_ok = any(x[2].accepted for x in tried)
    if opt.correlation == "always" or (opt.correlation == "fallback" and not corner_ok):
        images = [
            Candidate(t, [], 0, 0, residual=score)
            for t, score in correlation_candidates(pa.map, pb.map, options=opt.image)
        ]
        more, _ = _verify_candidates(pa, pb, images, opt, screen=False)
        tried += [x for x in more if all(_distinct(x[0], u, opt) for u, _, _ in tried)]
    if not tried and refused is None:
        return MergeResult(
            None,
            reason=f"no corner hypothesis with >= {opt.min_matches} matches"
            + ("" if opt.correlation == "never" else " and no image match"),
        )
    if not tried:
        tried = [refused]
    accepted = [x for x in tried if x[2].accepted]
    key = lambda x: x[2].wall_agree * x[2].occupied_index  # noqa: E731
    pick = max(accepted or tried, key=key)
    t, cand, ver = pick
    score = float(key(pick))
    reason = ver.reason
    ok = ver.accepted
    rivals = [x for x in accepted if x is not pick and key(x) >= opt.ambiguity_ratio * score]
    if ok and rivals:
        ok, reason = False, f"ambiguous: {len(rivals)} other transform(s) fit as well"
    matches = corner_matches(pa.corners, pb.corners, t, opt.growing.match_dist)
    return MergeResult(
        transform=t,
        matches=matches,
        score=score,
        accepted=ok,
        reason=reason,
        overlap=ver.overlap,
        acceptance_index=ver.acceptance_index,
        details={
            "occupied_index": ver.occupied_index,
            "support": cand.support,
            "hypotheses": cand.hypotheses,
            "source": "corners" if cand.hypotheses else "image",
            "candidates": len(candidates),
            "verified": len(tried),
            "overlap_cells": ver.overlap_cells,
            "rivals": [
                (x[0], x[2].acceptance_index, x[2].occupied_index) for x in tried if x is not pick
            ],
        },
    )


#: Verification thresholds for two sonar occupancy grids, calibrated on real env maps of the
#: default Pioneer sonar (see benchmarks/merging.py). On grids built for merging
#: (``robot_map_model.MergingConeModel``; 55 same-world and ~150 cross-world pairs, every
#: verified candidate) correct transforms of well-explored pairs score acceptance 0.946-0.981,
#: wall agreement 0.80-0.91 and 1400-1800 agreeing wall cells; the best wrong ones (other
#: worlds, wrong poses, maps bent by odometry drift) reach acceptance 0.943 at wall agreement
#: 0.72, wall agreement 0.78 at acceptance 0.939 (854 wall cells), or 1395 wall cells at
#: acceptance 0.932. On the env's plain cone-model grids wrong transforms reach acceptance 0.96
#: with wall agreement 0.6-0.97 on few wall cells. So all three must pass; the margins are a
#: few thousandths of acceptance: refuse rather than loosen. ``merge(**options)`` overrides.
GRID_OPTIONS: dict[str, object] = {
    "min_acceptance": 0.94,
    "min_occupied_index": 0.78,
    "min_wall_agree": 1000,
    "correlation": "fallback",
}


def _options(inputs: list[MergeInput], options: dict) -> MergeOptions:
    if inputs and all(m.source == "grid" for m in inputs):
        options = {**GRID_OPTIONS, **options}
    return MergeOptions.from_kwargs(**options)


def merge(map_a: object, map_b: object, **options: object) -> MergeResult:
    """Merge ``map_b`` into ``map_a``; the result's transform takes B's frame into A's.

    Maps are anything :func:`as_merge_input` adapts; options are :class:`MergeOptions`,
    :class:`GrowingOptions` or :class:`VerifyOptions` fields by name.
    """
    a, b = as_merge_input(map_a), as_merge_input(map_b)
    opt = _options([a, b], options)
    return _merge_prepared(_Prepared(a, opt.icp_max_points), _Prepared(b, opt.icp_max_points), opt)


@dataclass
class MultiMergeResult:
    """N robots joined by the most confident spanning tree of accepted pairwise merges.

    ``groups`` are the sets of robots merged together, largest first; ``reference`` is the
    lowest index robot of the largest group; ``transforms[i]`` takes robot i's frame into the
    reference frame (None when i is not in that group); ``group_transforms[g][i]`` takes robot i
    into the frame of ``min(groups[g])``. ``unmerged`` are robots matching nobody.
    ``loop_errors[(i, j)]`` is, for each accepted merge left out of the tree, how far (m at
    robot j's map centroid, rad) its transform disagrees with the tree's: a large value flags
    an inconsistent (probably false) pairwise merge.
    """

    reference: int
    transforms: list[Transform | None]
    groups: list[list[int]]
    group_transforms: list[dict[int, Transform]]
    unmerged: list[int]
    tree_edges: list[tuple[int, int]]
    pairwise: dict[tuple[int, int], MergeResult]
    loop_errors: dict[tuple[int, int], tuple[float, float]]


def merge_all(maps: list, **options: object) -> MultiMergeResult:
    """Merge every pair of ``maps`` and join them into one frame per connected group."""
    inputs = [as_merge_input(m) for m in maps]
    opt = _options(inputs, options)
    prepared = [_Prepared(m, opt.icp_max_points) for m in inputs]
    n = len(prepared)
    pairwise: dict[tuple[int, int], MergeResult] = {}
    graph = nx.Graph()
    graph.add_nodes_from(range(n))
    for i in range(n):
        for j in range(i + 1, n):
            res = _merge_prepared(prepared[i], prepared[j], opt)
            pairwise[(i, j)] = res
            if res.accepted:
                graph.add_edge(i, j, weight=res.score)
    groups = sorted(
        (sorted(c) for c in nx.connected_components(graph)), key=lambda c: (-len(c), c[0])
    )
    group_transforms, tree_edges = [], []
    for comp in groups:
        tree = nx.maximum_spanning_tree(graph.subgraph(comp))
        ref = comp[0]
        into: dict[int, Transform] = {ref: (0.0, 0.0, 0.0)}
        for u, v in nx.bfs_edges(tree, ref):
            t_uv = pairwise[(u, v)].transform if u < v else invert(pairwise[(v, u)].transform)
            into[v] = compose(into[u], t_uv)
            tree_edges.append((min(u, v), max(u, v)))
        group_transforms.append(into)
    loop_errors = {}
    for i, j in graph.edges:
        i, j = min(i, j), max(i, j)
        if (i, j) in tree_edges:
            continue
        into = next(g for g in group_transforms if i in g)
        centre = prepared[j].map.occupied.mean(axis=0) if len(prepared[j].map.occupied) else None
        direct = compose(into[i], pairwise[(i, j)].transform)
        loop_errors[(i, j)] = transform_error(direct, into[j], centre)
    main = group_transforms[0] if groups else {}
    return MultiMergeResult(
        reference=groups[0][0] if groups else 0,
        transforms=[main.get(i) for i in range(n)],
        groups=groups,
        group_transforms=group_transforms,
        unmerged=[c[0] for c in groups if len(c) == 1],
        tree_edges=tree_edges,
        pairwise=pairwise,
        loop_errors=loop_errors,
    )


@dataclass
class FusedMap:
    """Maps joined in one frame: occupied / free cell centres (m) and the merged corner graph.

    Merged corner nodes carry ``members``: the (robot, node) pairs collapsed into them.
    """

    occupied: np.ndarray
    free: np.ndarray
    corner_graph: nx.Graph
    resolution: float


def fuse(maps: list, transforms: list[Transform | None], match_dist: float = 0.3) -> FusedMap:
    """Join ``maps`` through ``transforms`` (robot frame -> common frame; None: left out).

    Cells are snapped to a common grid of the finest resolution; a cell occupied in any map is
    occupied. Corners of different robots of the same type within ``match_dist`` (m) collapse.
    """
    inputs = [as_merge_input(m) for m in maps]
    used = [
        (k, m, t) for k, (m, t) in enumerate(zip(inputs, transforms, strict=True)) if t is not None
    ]
    res = min((m.resolution for _, m, _ in used), default=0.1)

    def snap(pts: list[np.ndarray]) -> set[tuple[int, int]]:
        if not pts:
            return set()
        cells = np.floor(np.vstack(pts) / res).astype(np.int64)
        return set(map(tuple, np.unique(cells, axis=0)))

    occ = snap([apply(t, m.occupied) for _, m, t in used])
    free = snap([apply(t, m.free) for _, m, t in used if m.free is not None]) - occ

    def centres(cells: set) -> np.ndarray:
        return (np.array(sorted(cells), dtype=float).reshape(-1, 2) + 0.5) * res

    keys, pos, kind, obstacle = [], [], [], []
    for k, m, t in used:
        g = m.corner_graph
        for nd, attrs in g.nodes(data=True):
            keys.append((k, nd))
            pos.append(apply(t, np.array([attrs["pos"]]))[0])
            kind.append(attrs.get("kind"))
            obstacle.append((k, attrs.get("obstacle")))
    pos_arr = np.array(pos).reshape(-1, 2)
    parent = list(range(len(keys)))

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    if len(keys) > 1:
        for i, j in cKDTree(pos_arr).query_pairs(match_dist):
            if keys[i][0] != keys[j][0] and kind[i] == kind[j]:
                parent[root(i)] = root(j)
    roots = sorted({root(i) for i in range(len(keys))})
    new_id = {r: n for n, r in enumerate(roots)}
    index = {key: new_id[root(i)] for i, key in enumerate(keys)}
    fused = nx.Graph(theta=(inputs[used[0][0]].corner_graph.graph.get("theta") if used else None))
    obstacle_ids: dict[tuple, int] = {}
    for r in roots:
        members = [i for i in range(len(keys)) if root(i) == r]
        ob = obstacle_ids.setdefault(obstacle[members[0]], len(obstacle_ids))
        p = pos_arr[members].mean(axis=0)
        fused.add_node(
            new_id[r],
            pos=(float(p[0]), float(p[1])),
            kind=kind[members[0]],
            obstacle=ob,
            members=[keys[i] for i in members],
        )
    for k, m, _ in used:
        for u, v in m.corner_graph.edges:
            a, b = index[(k, u)], index[(k, v)]
            if a != b:
                pa, pb = np.array(fused.nodes[a]["pos"]), np.array(fused.nodes[b]["pos"])
                fused.add_edge(a, b, length=float(np.hypot(*(pb - pa))))
    return FusedMap(centres(occ), centres(free), fused, res)
