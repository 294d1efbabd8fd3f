"""Corner-graph matching by hypothesis growing (Huang & Beevers 2005), the paper's section 3.

For each candidate rotation ``phi`` between the two frames:

* seeds are pairs of directed boundary edges (one per map) whose end corners have the same
  type, whose lengths agree (``|la - lb| <= length_abs_tol + length_rel_tol * max(la, lb)``)
  and whose directions agree once B's edge is rotated by ``phi`` (``angle_tol``); a corner at
  the open end of a partly seen boundary (degree <= 1) may be of either type, since it is
  often not a real corner;
* a hypothesis grows breadth-first from its seed along both boundaries while the next edges
  agree in length and direction (so turn directions agree); edges that disagree (a boundary
  seen only partly has shorter end edges) are simply not matched;
* maximal hypotheses are kept (a seed already inside a hypothesis of the same rotation is
  skipped; see :func:`_hypotheses` for the vectorised growth);
* single corner pairs vote for a shift under ``phi`` too, so that isolated corners (a room
  corner between two partly seen walls) can still propose a transform.

Candidate rotations: with both graphs rectified (``graph["theta"]`` set) the four right angles
``theta_a - theta_b + k pi/2``; otherwise the strongest modes of the direction differences of
length-compatible edge pairs (``max_rotations`` at most).

Hypotheses (and vote groups) of one rotation are clustered by the shift that maps their
centroids: peaks of a histogram of those shifts weighted by hypothesis size (bins of
``cluster_trans_tol``, 3 x 3 neighbourhoods), so linear time; the ``max_clusters`` heaviest
clusters are refitted on the union of their matches (largest hypotheses first, each corner
used once) and scored by their support: the corners of B that land within ``match_dist`` of an A
corner of the same type (refitted once on those). Clusters come back best supported first.

Work, for N corners and E edges per map and R rotations: seeding O(R E^2) vectorised, growth
O(R * max_seeds) as sparse connected components, plus O(max_seeds * max_hypothesis_size * d^2)
breadth-first steps (corner degree d <= 2 on boundaries) where partners are ambiguous (a
hypothesis without ambiguity is one-to-one, so at most min(N_a, N_b) pairs), voting
O(R N^2) vectorised, clustering O(H + histogram bins) vectorised for H hypotheses, scoring
O(max_clusters * N log N). ``max_seeds``, ``max_hypothesis_size`` and ``max_clusters`` cap it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import networkx as nx
import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from cogmap_env.merging.geometry import Transform, fit_rigid, fit_shift, rotation, wrap

_KINDS = {"convex": 0, "concave": 1}


@dataclass
class GrowingOptions:
    """Tolerances (m, rad) and work caps of hypothesis growing."""

    length_rel_tol: float = 0.1
    length_abs_tol: float = 0.15
    angle_tol: float = np.deg2rad(6.0)
    match_dist: float = 0.3
    cluster_trans_tol: float = 0.4
    rectified: bool | None = None
    max_rotations: int = 8
    max_seeds: int = 4000
    max_hypothesis_size: int = 200
    max_clusters: int = 12
    votes_per_rotation: int = 6


@dataclass
class Candidate:
    """A cluster of hypotheses: transform B -> A, corner matches (node_a, node_b), support."""

    transform: Transform
    matches: list[tuple[int, int]]
    support: int
    hypotheses: int
    residual: float = 0.0
    grown: list[list[tuple[int, int]]] = field(default_factory=list)


class CornerArrays:
    """Array view of a corner graph: positions, types, degrees and directed edges (each edge
    both ways; ``forward`` marks one direction of each). Build once per map and reuse."""

    def __init__(self, graph: nx.Graph) -> None:
        self.nodes = list(graph.nodes)
        self.index = {n: i for i, n in enumerate(self.nodes)}
        data = graph.nodes
        self.pos = np.array([data[n]["pos"] for n in self.nodes], dtype=float).reshape(-1, 2)
        self.kind = np.array([_KINDS.get(data[n].get("kind"), 2) for n in self.nodes], dtype=int)
        self.degree = np.array([graph.degree[n] for n in self.nodes], dtype=int)
        self.loose = self.degree <= 1
        self.xy = self.pos.tolist()
        self.kind_list, self.loose_list = self.kind.tolist(), self.loose.tolist()
        self.theta = graph.graph.get("theta")
        src, dst, length, forward = [], [], [], []
        for u, v, attrs in graph.edges(data=True):
            iu, iv = self.index[u], self.index[v]
            ell = attrs.get("length")
            if ell is None:
                ell = float(np.hypot(*(self.pos[iv] - self.pos[iu])))
            for a, b, fwd in ((iu, iv, True), (iv, iu, False)):
                src.append(a)
                dst.append(b)
                length.append(ell)
                forward.append(fwd)
        self.src = np.array(src, dtype=int)
        self.dst = np.array(dst, dtype=int)
        self.length = np.array(length, dtype=float)
        self.forward = np.flatnonzero(np.array(forward, dtype=bool))
        vec = self.pos[self.dst] - self.pos[self.src] if len(src) else np.zeros((0, 2))
        self.angle = np.arctan2(vec[:, 1], vec[:, 0])
        self.adj = [[] for _ in self.nodes]
        for u, v, attrs in graph.edges(data=True):
            iu, iv = self.index[u], self.index[v]
            ell = attrs.get("length", float(np.hypot(*(self.pos[iv] - self.pos[iu]))))
            self.adj[iu].append((iv, ell))
            self.adj[iv].append((iu, ell))


def _kinds_agree(ga: CornerArrays, ia: np.ndarray, gb: CornerArrays, ib: np.ndarray) -> np.ndarray:
    return (ga.kind[ia] == gb.kind[ib]) | ga.loose[ia] | gb.loose[ib]


def _lengths_agree(la: np.ndarray, lb: np.ndarray, opt: GrowingOptions) -> np.ndarray:
    return np.abs(la - lb) <= opt.length_abs_tol + opt.length_rel_tol * np.maximum(la, lb)


def _edge_pairs(
    ga: CornerArrays, gb: CornerArrays, opt: GrowingOptions
) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs (edge of A, edge of B) with agreeing end types and lengths."""
    ea, eb = np.meshgrid(np.arange(len(ga.src)), gb.forward, indexing="ij")
    ea, eb = ea.ravel(), eb.ravel()
    ok = (
        _lengths_agree(ga.length[ea], gb.length[eb], opt)
        & _kinds_agree(ga, ga.src[ea], gb, gb.src[eb])
        & _kinds_agree(ga, ga.dst[ea], gb, gb.dst[eb])
    )
    return ea[ok], eb[ok]


def candidate_rotations(
    ga: CornerArrays, gb: CornerArrays, edge_pairs: tuple, opt: GrowingOptions
) -> list[float]:
    """Rotations (rad) B -> A worth trying: right angles between rectified frames, or modes."""
    rectified = opt.rectified
    if rectified is None:
        rectified = ga.theta is not None and gb.theta is not None
    if rectified:
        base = float(ga.theta) - float(gb.theta)
        return [float(wrap(base + k * np.pi / 2.0)) for k in range(4)]
    ea, eb = edge_pairs
    if len(ea) == 0:
        return []
    diffs = wrap(ga.angle[ea] - gb.angle[eb])
    width = opt.angle_tol
    nbins = max(int(np.ceil(2.0 * np.pi / width)), 1)
    bins = ((diffs + np.pi) / (2.0 * np.pi) * nbins).astype(int) % nbins
    counts = np.bincount(bins, minlength=nbins).astype(float)
    smooth = counts + np.roll(counts, 1) + np.roll(counts, -1)
    rotations: list[float] = []
    for b in np.argsort(-smooth, kind="stable"):
        if smooth[b] <= 0 or len(rotations) >= opt.max_rotations:
            break
        centre = -np.pi + (b + 0.5) * 2.0 * np.pi / nbins
        if any(abs(wrap(centre - r)) < 2.0 * width for r in rotations):
            continue
        near = np.abs(wrap(diffs - centre)) < 1.5 * width
        rotations.append(float(np.angle(np.exp(1j * diffs[near]).mean())))
    return rotations


def _grow(
    ga: CornerArrays, gb: CornerArrays, seed: list[tuple[int, int]], phi: float, opt: GrowingOptions
) -> list[tuple[int, int]]:
    """Breadth-first growth of a hypothesis (index pairs) from matched seed pairs."""
    c, s = math.cos(phi), math.sin(phi)
    pa, pb = ga.xy, gb.xy
    ka, kb, lo_a, lo_b = ga.kind_list, gb.kind_list, ga.loose_list, gb.loose_list
    a_of_b = {b: a for a, b in seed}
    b_of_a = {a: b for a, b in seed}
    queue = list(seed)
    head = 0
    while head < len(queue) and len(b_of_a) < opt.max_hypothesis_size:
        xa, xb = queue[head]
        head += 1
        for ya, la in ga.adj[xa]:
            if ya in b_of_a:
                continue
            ang_a = math.atan2(pa[ya][1] - pa[xa][1], pa[ya][0] - pa[xa][0])
            best, best_err = None, math.inf
            for yb, lb in gb.adj[xb]:
                if yb in a_of_b:
                    continue
                err = abs(la - lb)
                if err > opt.length_abs_tol + opt.length_rel_tol * max(la, lb):
                    continue
                if not (ka[ya] == kb[yb] or lo_a[ya] or lo_b[yb]):
                    continue
                dx, dy = pb[yb][0] - pb[xb][0], pb[yb][1] - pb[xb][1]
                ang_b = math.atan2(s * dx + c * dy, c * dx - s * dy)
                dang = abs((ang_a - ang_b + math.pi) % (2.0 * math.pi) - math.pi)
                if dang < opt.angle_tol and err < best_err:
                    best, best_err = yb, err
            if best is not None:
                b_of_a[ya] = best
                a_of_b[best] = ya
                queue.append((ya, best))
    return list(b_of_a.items())


def _hypotheses(
    ga: CornerArrays, gb: CornerArrays, edge_pairs: tuple, phi: float, opt: GrowingOptions
) -> tuple[np.ndarray, np.ndarray, int]:
    """Maximal grown hypotheses under rotation ``phi``: corner index pairs (P, 2), the
    hypothesis each pair belongs to (P,), and the number of hypotheses.

    Growth follows exactly the seed relation (next edges agreeing in type, length and
    direction), so a hypothesis grown from any seed is the connected component of the seeds'
    corner pairs; components are found at once (sparse graph), and only components in which a
    corner has two candidate partners are grown breadth-first seed by seed (longest first).
    """
    ea, eb = edge_pairs
    ok = np.abs(wrap(ga.angle[ea] - gb.angle[eb] - phi)) < opt.angle_tol
    ea, eb = ea[ok], eb[ok]
    order = np.argsort(-ga.length[ea], kind="stable")[: opt.max_seeds]
    ea, eb = ea[order], eb[order]
    if len(ea) == 0:
        return np.zeros((0, 2), dtype=int), np.zeros(0, dtype=int), 0
    nb = len(gb.nodes)
    ends = np.concatenate([ga.src[ea] * nb + gb.src[eb], ga.dst[ea] * nb + gb.dst[eb]])
    ids, inverse = np.unique(ends, return_inverse=True)
    u, v = inverse[: len(ea)], inverse[len(ea) :]
    adj = coo_matrix((np.ones(len(u)), (u, v)), shape=(len(ids), len(ids)))
    n_comp, label = connected_components(adj, directed=False)
    pa, pb = ids // nb, ids % nb
    size = np.bincount(label, minlength=n_comp)
    distinct_a = np.bincount(label[np.unique(label * len(ga.nodes) + pa, return_index=True)[1]],
                             minlength=n_comp)  # fmt: skip
    distinct_b = np.bincount(label[np.unique(label * nb + pb, return_index=True)[1]],
                             minlength=n_comp)  # fmt: skip
    clean = (distinct_a == size) & (distinct_b == size)
    keep = clean[label]
    renumber = np.cumsum(clean) - 1
    pairs = [np.column_stack([pa[keep], pb[keep]])]
    owner = [renumber[label[keep]]]
    n_hyp = int(clean.sum())
    covered: set[tuple[int, int]] = set()
    for k in np.flatnonzero(~clean[label[u]]):
        seed = [(int(ga.src[ea[k]]), int(gb.src[eb[k]])), (int(ga.dst[ea[k]]), int(gb.dst[eb[k]]))]
        if seed[0] in covered and seed[1] in covered:
            continue
        hyp = _grow(ga, gb, seed, phi, opt)
        covered.update(hyp)
        pairs.append(np.array(hyp, dtype=int).reshape(-1, 2))
        owner.append(np.full(len(hyp), n_hyp))
        n_hyp += 1
    return np.concatenate(pairs), np.concatenate(owner), n_hyp


def _vote_pairs(ga: CornerArrays, gb: CornerArrays) -> tuple[np.ndarray, np.ndarray]:
    """Same-type pairs of real (degree >= 2) corners: (ia, ib) index arrays."""
    ia, ib = np.meshgrid(np.flatnonzero(~ga.loose), np.flatnonzero(~gb.loose), indexing="ij")
    ia, ib = ia.ravel(), ib.ravel()
    ok = ga.kind[ia] == gb.kind[ib]
    return ia[ok], ib[ok]


def _votes(
    ga: CornerArrays, gb: CornerArrays, vote_pairs: tuple, phi: float, opt: GrowingOptions
) -> tuple[np.ndarray, np.ndarray, int]:
    """Groups of single same-type corner pairs that agree on the shift under ``phi``, in the
    layout of :func:`_hypotheses`."""
    ia, ib = vote_pairs
    if len(ia) < 2:
        return np.zeros((0, 2), dtype=int), np.zeros(0, dtype=int), 0
    shifts = ga.pos[ia] - gb.pos[ib] @ rotation(phi).T
    cells = np.floor(shifts / opt.cluster_trans_tol).astype(np.int64)
    cells -= cells.min(axis=0)
    inverse = cells[:, 0] * (int(cells[:, 1].max()) + 1) + cells[:, 1]
    counts = np.bincount(inverse)
    top = np.argsort(-counts, kind="stable")[: opt.votes_per_rotation]
    top = top[counts[top] >= 2]
    rank = np.full(len(counts), -1)
    rank[top] = np.arange(len(top))
    sel = rank[inverse] >= 0
    return np.column_stack([ia[sel], ib[sel]]), rank[inverse][sel], len(top)


def _support(
    ga: CornerArrays, gb: CornerArrays, tree: cKDTree, transform: Transform, opt: GrowingOptions
) -> tuple[list[tuple[int, int]], float]:
    """Mutually nearest same-type corner pairs within ``match_dist`` under ``transform``."""
    if len(gb.nodes) == 0 or len(ga.nodes) == 0:
        return [], 0.0
    moved = gb.pos @ rotation(transform[2]).T + transform[:2]
    dist, near = tree.query(moved, distance_upper_bound=opt.match_dist)
    ib = np.flatnonzero(np.isfinite(dist))
    ia = near[ib]
    ok = _kinds_agree(ga, ia, gb, ib)
    ia, ib, d = ia[ok], ib[ok], dist[ib[ok]]
    order = np.argsort(d, kind="stable")
    _, first = np.unique(ia[order], return_index=True)  # nearest B corner per A corner
    keep = order[first]
    residual = float(np.sqrt(np.mean(d[keep] ** 2))) if len(keep) else 0.0
    return list(zip(ia[keep].tolist(), ib[keep].tolist(), strict=True)), residual


def _refit(
    ga: CornerArrays, gb: CornerArrays, pairs: list[tuple[int, int]], phi: float
) -> Transform:
    ia = np.array([p[0] for p in pairs])
    ib = np.array([p[1] for p in pairs])
    if len(pairs) >= 2:
        return fit_rigid(gb.pos[ib], ga.pos[ia])
    return fit_shift(gb.pos[ib], ga.pos[ia], phi)


def _neighbourhood(grid: np.ndarray, op: np.ufunc) -> np.ndarray:
    """``op`` (e.g. np.add) over each cell's 3 x 3 neighbourhood, zero outside."""
    h, w = grid.shape
    padded = np.pad(grid, 1)
    out = padded[:h, :w].copy()
    for dx in range(3):
        for dy in range(3):
            if dx or dy:
                op(out, padded[dx : dx + h, dy : dy + w], out=out)
    return out


def _shift_peaks(
    shifts: np.ndarray, weight: np.ndarray, cell: float, max_peaks: int
) -> list[tuple[np.ndarray, float]]:
    """Cluster hypotheses by shift: peaks of the weighted 2D histogram (bins of ``cell`` m,
    summed over 3 x 3 bins, non-maximum suppression); a peak's members are the hypotheses in
    its 3 x 3 bins."""
    idx = np.floor((shifts - shifts.min(axis=0)) / cell).astype(np.int64) + 1
    shape = tuple(idx.max(axis=0) + 2)
    if shape[0] * shape[1] > 4_000_000:  # absurd spread: coarser bins keep memory bounded
        return _shift_peaks(shifts, weight, cell * 2.0, max_peaks)
    hist = np.zeros(shape)
    np.add.at(hist, (idx[:, 0], idx[:, 1]), weight)
    summed = _neighbourhood(hist, np.add)
    px, py = np.nonzero(hist)
    suppressed = np.zeros(shape, dtype=bool)
    out = []
    for k in np.argsort(-summed[px, py], kind="stable").tolist():
        x, y = int(px[k]), int(py[k])
        if suppressed[x, y]:
            continue
        suppressed[x - 1 : x + 2, y - 1 : y + 2] = True
        members = np.flatnonzero((np.abs(idx[:, 0] - x) <= 1) & (np.abs(idx[:, 1] - y) <= 1))
        out.append((members, float(summed[x, y])))
        if len(out) >= max_peaks:
            break
    return out


def _arrays(graph: nx.Graph | CornerArrays) -> CornerArrays:
    return graph if isinstance(graph, CornerArrays) else CornerArrays(graph)


def match_corner_graphs(
    graph_a: nx.Graph | CornerArrays,
    graph_b: nx.Graph | CornerArrays,
    options: GrowingOptions | None = None,
) -> list[Candidate]:
    """Candidate transforms B -> A from corner-graph matching, best supported first."""
    opt = options or GrowingOptions()
    ga, gb = _arrays(graph_a), _arrays(graph_b)
    if len(ga.nodes) == 0 or len(gb.nodes) == 0:
        return []
    clusters: list[dict] = []
    tt = opt.cluster_trans_tol
    edge_pairs = _edge_pairs(ga, gb, opt)
    vote_pairs = _vote_pairs(ga, gb)
    for phi in candidate_rotations(ga, gb, edge_pairs, opt):
        pairs_h, owner_h, n_h = _hypotheses(ga, gb, edge_pairs, phi, opt)
        pairs_v, owner_v, n_v = _votes(ga, gb, vote_pairs, phi, opt)
        if n_h + n_v == 0:
            continue
        owner = np.concatenate([owner_h, owner_v + n_h])
        order = np.argsort(owner, kind="stable")
        pairs, owner = np.concatenate([pairs_h, pairs_v])[order], owner[order]
        size = np.bincount(owner, minlength=n_h + n_v)
        starts = np.concatenate([[0], np.cumsum(size)])
        block = {"pairs": pairs, "starts": starts, "grown": n_h}
        # Shift under phi that maps each hypothesis' B centroid onto its A centroid.
        ca = np.column_stack([np.bincount(owner, ga.pos[pairs[:, 0], d]) for d in (0, 1)])
        cb = np.column_stack([np.bincount(owner, gb.pos[pairs[:, 1], d]) for d in (0, 1)])
        shifts = (ca - cb @ rotation(phi).T) / size[:, None]
        for members, weight in _shift_peaks(shifts, size, tt, opt.max_clusters):
            members = members[np.argsort(-size[members], kind="stable")]  # largest first
            clusters.append(
                {"phi": phi, "hyps": members.tolist(), "block": block, "weight": weight}
            )
    # Only the heaviest clusters (summed hypothesis sizes) are scored in full.
    clusters.sort(key=lambda c: -c["weight"])
    clusters = clusters[: opt.max_clusters]

    tree = cKDTree(ga.pos)
    out = []
    for c in clusters:
        a_used, b_used, union = set(), set(), []
        block = c["block"]
        hyps = [block["pairs"][block["starts"][k] : block["starts"][k + 1]] for k in c["hyps"]]
        for hyp in hyps:
            for ia, ib in hyp.tolist():
                if ia not in a_used and ib not in b_used:
                    a_used.add(ia)
                    b_used.add(ib)
                    union.append((ia, ib))
        transform = _refit(ga, gb, union, c["phi"])
        pairs, residual = _support(ga, gb, tree, transform, opt)
        if pairs:
            transform = _refit(ga, gb, pairs, c["phi"])
            pairs, residual = _support(ga, gb, tree, transform, opt)
        out.append(
            Candidate(
                transform=transform,
                matches=sorted((ga.nodes[a], gb.nodes[b]) for a, b in pairs),
                support=len(pairs),
                hypotheses=len(c["hyps"]),
                residual=residual,
                grown=[
                    [(ga.nodes[a], gb.nodes[b]) for a, b in h.tolist()]
                    for h, k in zip(hyps, c["hyps"], strict=True)
                    if k < block["grown"]
                ],
            )
        )
    out.sort(key=lambda c: (-c.support, c.residual))
    return out


def corner_matches(
    graph_a: nx.Graph | CornerArrays,
    graph_b: nx.Graph | CornerArrays,
    transform: Transform,
    match_dist: float = 0.3,
) -> list[tuple[int, int]]:
    """Corner pairs (node_a, node_b) of the same type that coincide under ``transform``."""
    ga, gb = _arrays(graph_a), _arrays(graph_b)
    if len(ga.nodes) == 0 or len(gb.nodes) == 0:
        return []
    opt = GrowingOptions(match_dist=match_dist)
    pairs, _ = _support(ga, gb, cKDTree(ga.pos), transform, opt)
    return sorted((ga.nodes[a], gb.nodes[b]) for a, b in pairs)
