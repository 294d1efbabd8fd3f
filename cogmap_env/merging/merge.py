"""Map merging front end: two maps (:func:`merge`), N robots (:func:`merge_all`), fusion.

Pipeline for two maps:

1. Proposals: corner-graph hypothesis growing (best supported first, at least
   ``rival_support_ratio`` of the best support, ``max_corner_candidates`` at most) and, unless
   ``correlation="never"``, image correlation (:mod:`cogmap_env.merging.grid_correlation`:
   the best shifts of every quarter turn between the maps' dominant orientations, so that a
   symmetric twin is always among the proposals): "always" with the corners, "fallback" (the
   default for corner-rich maps) only when no corner proposal passes.
2. Screening: each proposal's ``fit`` (agreeing wall cells less ``clash_weight`` x
   disagreeing cells, :mod:`verification`) on a sample of B's cells; the best of each quarter
   turn and the next best, ``max_verify`` distinct ones, go on.
3. ICP on occupied cells, then verification on the overlap; the best fit is the pick.
4. The pick is accepted only when it passes every check (acceptance index, wall agreement,
   overlap, ``min_wall_agree``), explains at least ``min_fit`` wall cells, and no clearly
   different transform fits nearly as well: a rival with enough overlap to be checked at all,
   ``rival_fraction`` of its fit, an acceptance index within ``rival_acceptance_drop`` and a
   wall agreement of at least ``rival_min_occupied``, or (``rival_max_deep`` >= 0)
   ``rival_floor_fraction`` of its fit and at most ``max(rival_max_deep, rival_deep_ratio x
   the pick's)`` of its walls across the other map's floor (``verification``'s deep
   clashes), makes the merge "ambiguous" (symmetric rooms: the reason names the twin), since
   a wrong merge is worse than none.

Two grids (``MergeInput.source == "grid"``) use ``GRID_OPTIONS`` and two cognitive maps
(``"cognitive_map"``) ``COGNITIVE_MAP_OPTIONS``, both calibrated on env episodes
(benchmarks/merging.py), unless the caller overrides them.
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
from cogmap_env.merging.verification import (
    Raster,
    Verification,
    VerifyOptions,
    trail_clash,
    verify,
)


@dataclass
class MergeOptions:
    """Pipeline settings; ``merge(**options)`` also takes any GrowingOptions/VerifyOptions field."""

    min_matches: int = 2
    max_corner_candidates: int = 12
    max_verify: int = 4
    rival_support_ratio: float = 0.5
    min_fit: float = 0.0
    rival_fraction: float = 0.4
    rival_acceptance_drop: float = 0.02
    rival_min_occupied: float = 0.8
    rival_floor_fraction: float = 0.5
    rival_max_deep: float = -1.0
    rival_deep_ratio: float = 0.0
    self_twin_fraction: float = -1.0
    self_twin_max_deep: float = 0.02
    distinct_trans: float = 0.5
    distinct_rot: float = np.deg2rad(5.0)
    use_icp: bool = True
    icp_max_points: int = 300
    icp_iterations: int = 10
    early_refuse: int = 2
    icp_max_dist: float = 0.6
    icp_min_dist: float = 0.15
    correlation: str = "fallback"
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

    def __init__(self, m: MergeInput, max_points: int, band: int = 1) -> None:
        self.map = m
        self.corners = CornerArrays(m.corner_graph)
        self.raster = Raster(m, band)
        self.target = IcpTarget(m.occupied)
        step = max(1, int(np.ceil(len(m.occupied) / max_points)))
        self.sample = m.occupied[::step]
        free = None if m.free is None else m.free[:: max(1, len(m.free) // max_points)]
        self.screen = MergeInput(m.corner_graph, self.sample, free, m.resolution)
        self.self_twin: Tried | None | bool = False  # False: not searched yet


def _distinct(t: Transform, u: Transform, opt: MergeOptions) -> bool:
    return (
        np.hypot(t[0] - u[0], t[1] - u[1]) > opt.distinct_trans
        or abs(wrap(t[2] - u[2])) > opt.distinct_rot
    )


def _screen(
    pa: _Prepared, pb: _Prepared, cands: list[Candidate], opt: MergeOptions
) -> list[Candidate]:
    """Rank candidates by their fit on B's sampled cells (no ICP): the best of each quarter
    turn (so that a symmetric twin is always refined and compared), then the next best, up
    to ``max_verify`` distinct ones in all."""
    # B is sampled here, so deep clashes (counted on A's full walls too) would outweigh
    # its agreement: the screen ranks by agreement and near clashes only.
    loose = replace(
        opt.verify, min_overlap_cells=0, min_overlap=0.0, deep_weight=0.0, max_deep_clash=1.0
    )
    fits = [verify(pa.map, pb.screen, c.transform, loose, pa.raster, pb.raster).fit for c in cands]
    theta_a = pa.map.corner_graph.graph.get("theta")
    theta_b = pb.map.corner_graph.graph.get("theta")
    base = 0.0 if theta_a is None or theta_b is None else float(theta_a) - float(theta_b)
    order = np.argsort(-np.array(fits), kind="stable").tolist()
    quarter = [int(np.round(wrap(c.transform[2] - base) / (np.pi / 2))) % 4 for c in cands]
    first = [next((k for k in order if quarter[k] == q and fits[k] > 0), None) for q in range(4)]
    picked = sorted((k for k in first if k is not None), key=order.index)
    out: list[Candidate] = []
    for k in picked + [k for k in order if k not in picked]:
        c = cands[k]
        if len(out) >= max(opt.max_verify, len(picked)) or (fits[k] <= 0 and out):
            break
        if all(_distinct(c.transform, u.transform, opt) for u in out):
            out.append(c)
    return out


@dataclass(frozen=True, eq=False)
class Tried:
    """A candidate after ICP refinement and verification."""

    transform: Transform  #: refined B -> A transform (m, m, rad)
    candidate: Candidate  #: the hypothesis it came from
    verification: Verification  #: the checks on the overlap under `transform`


def _verify_candidates(
    pa: _Prepared, pb: _Prepared, cands: list[Candidate], opt: MergeOptions
) -> list[Tried]:
    """Refine by ICP and verify candidates; distinct transforms only. When none of the first
    ``early_refuse`` (the best screened) passes, the rest are not tried: nothing would be
    accepted, and rivals only matter for a pick that passes."""
    tried: list[Tried] = []
    for k, cand in enumerate(cands):
        if 0 < opt.early_refuse <= k and not any(
            x.verification.accepted and x.verification.fit >= opt.min_fit for x in tried
        ):
            break
        t = cand.transform
        if opt.use_icp:
            t = icp(
                pa.target,
                pb.sample,
                t,
                opt.icp_max_dist,
                opt.icp_min_dist,
                iterations=opt.icp_iterations,
            ).transform
        if any(not _distinct(t, x.transform, opt) for x in tried):
            continue
        tried.append(Tried(t, cand, verify(pa.map, pb.map, t, opt.verify, pa.raster, pb.raster)))
    return tried


def _rival(v: Verification, pick: Verification, opt: MergeOptions) -> bool:
    """Whether ``v``, a clearly different transform with enough overlap to be checked, fits
    nearly as well as the pick: by the indices (``rival_fraction`` of the pick's fit without
    deep clashes, acceptance within ``rival_acceptance_drop``, wall agreement of at least
    ``rival_min_occupied``), or, unless ``rival_max_deep`` < 0, by the floor
    (``rival_floor_fraction`` of the pick's fit and at most ``max(rival_max_deep,
    rival_deep_ratio x the pick's)`` of its walls across the other map's floor)."""
    if v.overlap_cells < opt.verify.min_overlap_cells or v.overlap < opt.verify.min_overlap:
        return False
    weight = opt.verify.deep_weight
    plain, plain_pick = v.fit + weight * v.deep_clash, pick.fit + weight * pick.deep_clash
    by_index = (
        plain >= opt.rival_fraction * plain_pick
        and v.acceptance_index >= pick.acceptance_index - opt.rival_acceptance_drop
        and v.occupied_index >= opt.rival_min_occupied
    )
    by_floor = (
        opt.rival_max_deep >= 0.0
        and v.fit >= opt.rival_floor_fraction * pick.fit
        and v.deep_clash_share
        <= max(opt.rival_max_deep, opt.rival_deep_ratio * pick.deep_clash_share)
    )
    return by_index or by_floor


#: A map's transform onto itself is a twin, not the identity, when it moves the map's frame
#: 1 m or more or turns it 10 deg or more.
SELF_TWIN_MOVE, SELF_TWIN_TURN = 1.0, np.deg2rad(10.0)


def _self_twin(p: _Prepared, opt: MergeOptions) -> Tried | None:
    """The best transform, other than the identity, that lays map ``p`` onto itself, if it
    fits at least ``self_twin_fraction`` of the identity's fit with at most
    ``self_twin_max_deep`` of its walls across its own floor: the map repeats itself (a
    symmetric room, a row of like rooms), so no other map can be placed on it for sure.
    Searched once per map (cached on ``p``)."""
    if p.self_twin is not False:
        return p.self_twin
    cands = match_corner_graphs(p.corners, p.corners, opt.growing)
    cands = [c for c in cands if c.support >= opt.min_matches][: opt.max_corner_candidates]
    cands += _image_candidates(p, p, opt)

    def moved(t: Transform) -> bool:
        return np.hypot(t[0], t[1]) >= SELF_TWIN_MOVE or abs(wrap(t[2])) >= SELF_TWIN_TURN

    cands = [c for c in cands if moved(c.transform)]
    all_tried = replace(opt, early_refuse=0)
    tried = _verify_candidates(p, p, _screen(p, p, cands, all_tried), all_tried) if cands else []
    tried = [x for x in tried if moved(x.transform)]
    ident = verify(p.map, p.map, (0.0, 0.0, 0.0), opt.verify, p.raster, p.raster).fit
    best = max(tried, key=lambda x: x.verification.fit, default=None)
    p.self_twin = (
        best
        if best is not None
        and best.verification.fit >= opt.self_twin_fraction * ident
        and best.verification.deep_clash_share <= opt.self_twin_max_deep
        else None
    )
    return p.self_twin


def _image_candidates(pa: _Prepared, pb: _Prepared, opt: MergeOptions) -> list[Candidate]:
    """Hypotheses B -> A from the maps' image correlation (no corner matches)."""
    theta_a = pa.map.corner_graph.graph.get("theta")
    theta_b = pb.map.corner_graph.graph.get("theta")
    found = correlation_candidates(pa.map, pb.map, theta_a, theta_b, opt.image)
    return [Candidate(t, [], 0, 0, residual=score) for t, score in found]


def _merge_prepared(pa: _Prepared, pb: _Prepared, opt: MergeOptions) -> MergeResult:
    """Propose (corners, images), rank, refine and verify; pick the best fit; refuse when
    it fails a threshold or when a clearly different transform fits nearly as well."""
    candidates = match_corner_graphs(pa.corners, pb.corners, opt.growing)
    candidates = [c for c in candidates if c.support >= opt.min_matches]
    if candidates:
        floor = opt.rival_support_ratio * candidates[0].support
        candidates = [c for c in candidates if c.support >= floor][: opt.max_corner_candidates]
    n_corner = len(candidates)
    if opt.correlation == "always":
        candidates += _image_candidates(pa, pb, opt)
    tried = _verify_candidates(pa, pb, _screen(pa, pb, candidates, opt), opt) if candidates else []
    passed = any(x.verification.accepted and x.verification.fit >= opt.min_fit for x in tried)
    if opt.correlation == "fallback" and not passed:
        more = _image_candidates(pa, pb, opt)
        candidates += more
        if more:
            new = _verify_candidates(pa, pb, _screen(pa, pb, more, opt), opt)
            tried += [
                x for x in new if all(_distinct(x.transform, u.transform, opt) for u in tried)
            ]
    if not tried:
        return MergeResult(
            None,
            reason=f"no corner hypothesis with >= {opt.min_matches} matches"
            + ("" if opt.correlation == "never" else " and no image match"),
        )
    key = lambda x: x.verification.fit  # noqa: E731
    pick = max(tried, key=key)
    t, cand, ver = pick.transform, pick.candidate, pick.verification
    reason, ok = ver.reason, ver.accepted
    best = key(pick)
    others = [x for x in tried if x is not pick]
    rival_fit = max((key(x) for x in others), default=-np.inf)
    rivals = [x for x in others if _rival(x.verification, ver, opt)]
    if ok and (best < max(opt.min_fit, 1e-9) or rivals):
        ok = False
        if rivals:
            r = max(rivals, key=key)
            dist = float(np.hypot(r.transform[0] - t[0], r.transform[1] - t[1]))
            reason = (
                f"ambiguous: a second transform ({dist:.1f} m, "
                f"{np.rad2deg(abs(wrap(r.transform[2] - t[2]))):.0f} deg away) fits nearly as "
                f"well (acceptance {r.verification.acceptance_index:.3f} vs "
                f"{ver.acceptance_index:.3f}, fit {key(r):.0f} vs {best:.0f}, walls across "
                f"floor {r.verification.deep_clash_share:.1%} vs {ver.deep_clash_share:.1%})"
            )
        else:
            reason = f"fit {best:.0f} < {opt.min_fit:.0f}: too little wall agrees"
    if ok and opt.self_twin_fraction > 0:
        for name, p in (("A", pa), ("B", pb)):
            twin = _self_twin(p, opt)
            if twin is not None:
                ok, (x, y, th) = False, twin.transform
                reason = (
                    f"ambiguous: map {name} matches itself {np.hypot(x, y):.1f} m and "
                    f"{np.rad2deg(abs(wrap(th))):.0f} deg away (fit {twin.verification.fit:.0f}, "
                    f"walls across floor {twin.verification.deep_clash_share:.1%}): it repeats "
                    "itself, so its place in the other map is not unique"
                )
                break
    matches = corner_matches(pa.corners, pb.corners, t, opt.growing.match_dist)
    return MergeResult(
        transform=t,
        matches=matches,
        score=float(max(ver.wall_agree * ver.occupied_index, 0.0)),
        accepted=ok,
        reason=reason,
        overlap=ver.overlap,
        acceptance_index=ver.acceptance_index,
        details={
            "occupied_index": ver.occupied_index,
            "fit": ver.fit,
            "deep_clash": ver.deep_clash,
            "deep_clash_share": ver.deep_clash_share,
            "trail_clash": trail_clash(pa.map, pb.map, t),
            "rival_fit": float(rival_fit),
            "checks_passed": ver.accepted,
            "support": cand.support,
            "hypotheses": cand.hypotheses,
            "source": "corners" if cand.hypotheses else "image",
            "candidates": len(candidates),
            "corner_candidates": n_corner,
            "verified": len(tried),
            "overlap_cells": ver.overlap_cells,
            "rivals": [
                (
                    x.transform,
                    x.verification.acceptance_index,
                    x.verification.occupied_index,
                    x.verification.fit,
                )
                for x in tried
                if x is not pick
            ],
        },
    )


#: Verification thresholds for two sonar occupancy grids, calibrated on real env maps of the
#: default Pioneer sonar (see benchmarks/merging.py). On grids built for merging
#: (``robot_map_model.NarrowClearingModel``) correct transforms of well-explored pairs score
#: acceptance 0.94-0.98, wall agreement 0.78-0.91 and 1000-1800 agreeing wall cells; wrong
#: ones (other worlds, wrong poses, maps bent by odometry drift) reach acceptance 0.943 at
#: wall agreement 0.72, or 1395 wall cells at acceptance 0.932, and in symmetric rooms the
#: twin passes every check (acceptance 0.956-0.960) while the right transform scores within
#: 0.005-0.02 of it at wall agreement 0.73-0.78; in 4-fold rooms a twin the search finds
#: alone passes at acceptance 0.943-0.945 with fits of 550-630. So acceptance >= 0.955, a fit
#: of 600, all three checks, and a second transform within 0.04 of acceptance (wall
#: agreement >= 0.65, 30 % of the fit) refuses the merge as ambiguous. The margins are a
#: hundredth of acceptance: refuse rather than loosen. On the larger calibration set (58
#: episodes) those checks accepted two twins (a 4-fold room's 90 deg one, and a 173 deg one in
#: a room of random boxes) at fits of 605 and 762, so the fit must reach 800 (a right merge of
#: drift-free maps scores 988). The cognitive maps' floor check does not carry over: these
#: grids' right merges put up to 6 % of their walls across the other's floor.
#: ``merge(**options)`` overrides.
GRID_OPTIONS: dict[str, object] = {
    "min_acceptance": 0.955,
    "min_occupied_index": 0.78,
    "min_wall_agree": 1000,
    "min_fit": 800.0,
    "correlation": "always",
    "rival_fraction": 0.3,
    "rival_acceptance_drop": 0.04,
    "rival_min_occupied": 0.65,
}


#: Thresholds for two of the paper agent's cognitive maps (``cognitive_map_merge_input``:
#: edge points, and the floor its local grid and sonar axes saw), calibrated on episodes of
#: worlds of their own (``benchmarks/merging_episodes.py --calibration``: other seeds of the
#: symmetric rooms and generated worlds, random interiors of the shared outer walls; 96 pairs
#: and 120 cross-world pairs) and measured on benchmarks/merging.py's episodes. Right
#: transforms of these sonar maps score acceptance 0.93-0.99 only: their walls are thick and
#: a cell or two off, so clashes next to the walls are the rule; but they put almost no wall
#: across the other map's floor more than 0.5 m from its walls (deep clashes: median 0.5 %,
#: at most 3 % where the merge is clear), while a twin or another world's map puts 4-20 % of
#: its walls there. So: a fit of 700 (agreeing wall cells less twice the clashes and five
#: times the deep clashes; the wrong picks that pass the other checks reach 670 on those
#: worlds, 4-fold rooms' 90 deg twins of small overlaps), acceptance >= 0.94, wall agreement
#: >= 0.8, deep clashes <= 3 %; and a merge is ambiguous when another transform has an
#: acceptance within 0.03 (wall agreement >= 0.85, 30 % of the fit, as before) or 50 % of the
#: fit with walls across the floor on no more than 2 % or 6 x the pick's share (a symmetric
#: room's twin). The maps are rectified (their orientations known within a few degrees): the
#: images are matched at the four quarter turns only and ICP takes the rest. Maps bent by
#: odometry drift can make a 4-fold room's 90 deg twin fit far better than the right
#: transform, which then never shows up as a rival (a larger calibration set, 58 episodes:
#: fit 809, acceptance 0.979, 2.2 m and 93 deg off): so a pick that passes is refused too
#: when either map matches itself under another transform with 40 % of the identity's fit
#: and at most 2 % of its walls across its own floor (``_self_twin``; the symmetric rooms'
#: maps reach 45-90 %, the asymmetric worlds' mostly below 40 %).
COGNITIVE_MAP_OPTIONS: dict[str, object] = {
    "min_acceptance": 0.96,
    "min_occupied_index": 0.8,
    "min_fit": 700.0,
    "deep_weight": 5.0,
    "clash_depth": 0.5,
    "max_deep_clash": 0.03,
    "rival_fraction": 0.3,
    "rival_acceptance_drop": 0.03,
    "rival_min_occupied": 0.85,
    "rival_floor_fraction": 0.5,
    "rival_max_deep": 0.02,
    "rival_deep_ratio": 6.0,
    "max_verify": 6,
    "fine_span": 0.0,
    "correlation": "always",
    "self_twin_fraction": 0.4,
    "self_twin_max_deep": 0.02,
}


def _options(inputs: list[MergeInput], options: dict) -> MergeOptions:
    if inputs and all(m.source == "grid" for m in inputs):
        options = {**GRID_OPTIONS, **options}
    elif inputs and all(m.source == "cognitive_map" for m in inputs):
        options = {**COGNITIVE_MAP_OPTIONS, **options}
    return MergeOptions.from_kwargs(**options)


def merge(map_a: object, map_b: object, **options: object) -> MergeResult:
    """Merge ``map_b`` into ``map_a``; the result's transform takes B's frame into A's.

    Maps are anything :func:`as_merge_input` adapts; options are :class:`MergeOptions`,
    :class:`GrowingOptions` or :class:`VerifyOptions` fields by name.
    """
    a, b = as_merge_input(map_a), as_merge_input(map_b)
    opt = _options([a, b], options)
    band = opt.verify.wall_band
    return _merge_prepared(
        _Prepared(a, opt.icp_max_points, band), _Prepared(b, opt.icp_max_points, band), opt
    )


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
    prepared = [_Prepared(m, opt.icp_max_points, opt.verify.wall_band) for m in inputs]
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
