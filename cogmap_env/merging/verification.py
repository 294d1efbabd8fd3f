"""Check a transform B -> A by how well the two maps agree where they overlap.

B's occupied and free cell centres are mapped into A's grid. Over the cells both maps know:

* agreement: B occupied on A occupied (A's occupied cells grown by one cell, for the
  discretisation), B free on A free;
* disagreement: B occupied on A free, B free on A occupied (B's free cells next to its own
  walls are skipped, they straddle walls once rotated).

``acceptance_index`` = agr / (agr + dis) (Birk & Carpin 2006). Free cells dominate that count
and agree even for many wrong transforms, so the same index over the cells where at least one
map has a wall, ``occupied_index``, must pass too. ``overlap`` is the share of the smaller
map's known cells that land on known cells of the other. Without free cells (either map) only
walls are compared, both ways: a map's walls inside the other's explored area (the convex hull
of its walls; within ``known_radius`` of them if they have no hull) are in the overlap, and
agree when within 1.5 cells of one of its walls. That check is weaker: give free cells.
A merge that fails any threshold (``min_wall_agree``: agreeing wall cells) is refused.
``fit`` = agreeing wall cells - ``clash_weight`` x disagreeing cells - ``deep_weight`` x deep
clashes: how well a transform explains the maps, to compare rival transforms (a wall landing on
the other map's floor costs more than a wall in its unknown space).

Deep clashes (free-space consistency, Birk & Carpin's disagreement made tolerant of sonar
walls): either map's wall cells that land on the other map's free floor farther than
``clash_depth`` (m) from any of its walls. A right transform of two sonar maps leaves clashes
next to the walls (thick or offset echoes, floor seen a cell past a wall) but almost none deep
in the floor; a wrong one (a twin, another world) puts whole walls across the other's floor.
``deep_clash_share`` is their number over the wall cells of both maps that land on known
cells of the other; a merge with more than ``max_deep_clash`` of it is refused.

Trail clashes (`trail_clash`, reported for a merge's pick, not used to decide): either map's
wall cells within ``clearance`` (m) of the path the other map's robot drove
(``MergeInput.trail``), where no wall can be. Right transforms of drifting maps reach 30-90
of them, as many as a symmetric room's twin, so they do not tell a twin apart
(benchmarks/merging.py prints them).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import binary_dilation, distance_transform_edt
from scipy.spatial import ConvexHull, Delaunay, QhullError, cKDTree

from cogmap_env.merging.geometry import Transform, apply, invert
from cogmap_env.merging.inputs import MergeInput

UNKNOWN, FREE, OCCUPIED = 0, 1, 2


@dataclass
class VerifyOptions:
    """Acceptance thresholds (shares in [0, 1], counts in cells, distances in m)."""

    min_acceptance: float = 0.97
    min_occupied_index: float = 0.8
    min_overlap: float = 0.05
    min_overlap_cells: int = 100
    min_wall_agree: int = 0
    known_radius: float = 1.0
    clash_weight: float = 2.0
    wall_band: int = 1
    clash_depth: float = 0.5
    deep_weight: float = 0.0
    max_deep_clash: float = 1.0


@dataclass
class Verification:
    """Verdict on a transform with the counts it rests on."""

    accepted: bool
    reason: str
    acceptance_index: float
    occupied_index: float
    overlap: float
    wall_agree: int
    agree: int
    disagree: int
    overlap_cells: int
    fit: float = 0.0
    deep_clash: int = 0
    deep_clash_share: float = 0.0


class Raster:
    """A map's cells on its own grid: UNKNOWN / FREE / OCCUPIED, plus walls grown by one cell."""

    def __init__(self, m: MergeInput, band: int = 1) -> None:
        self.band = band
        self.resolution = res = m.resolution
        pts = [m.occupied] + ([m.free] if m.free is not None else [])
        allp = np.vstack(pts) if sum(len(p) for p in pts) else np.zeros((1, 2))
        self.origin = allp.min(axis=0) - res
        shape = (np.floor((allp.max(axis=0) - self.origin) / res).astype(int) + 2)[::-1]
        self.labels = np.zeros(shape, dtype=np.uint8)
        if m.free is not None and len(m.free):
            iy, ix = self.cells(m.free)
            self.labels[iy, ix] = FREE
        if len(m.occupied):
            iy, ix = self.cells(m.occupied)
            self.labels[iy, ix] = OCCUPIED
        grow = np.ones((2 * band + 1, 2 * band + 1), bool)
        self.wall_band = binary_dilation(self.labels == OCCUPIED, grow)
        self.known = int((self.labels != UNKNOWN).sum())
        self._wall_dist: np.ndarray | None = None
        self.tree = cKDTree(m.occupied) if len(m.occupied) else None
        self.has_free = m.free is not None and len(m.free) > 0
        self.hull = None
        if not self.has_free and len(m.occupied) >= 3:
            try:
                self.hull = Delaunay(m.occupied[ConvexHull(m.occupied).vertices])
            except QhullError:  # all walls on one line: no area
                self.hull = None

    def explored(self, points: np.ndarray, radius: float) -> np.ndarray:
        """Without free cells: which points lie in the explored area (hull of the walls, or
        within ``radius`` of a wall when there is no hull)."""
        if self.hull is not None:
            return self.hull.find_simplex(points) >= 0
        return np.isfinite(self.tree.query(points, distance_upper_bound=radius)[0])

    @property
    def wall_dist(self) -> np.ndarray:
        """Distance (m) from each cell to the nearest wall cell (computed once, on demand)."""
        if self._wall_dist is None:
            self._wall_dist = distance_transform_edt(self.labels != OCCUPIED) * self.resolution
        return self._wall_dist

    def deep_free(self, points: np.ndarray, depth: float) -> tuple[int, int]:
        """Of ``points`` (m): how many land on known cells, and how many on free cells
        farther than ``depth`` (m) from every wall of this map."""
        iy, ix = self.cells(points)
        inside = (iy >= 0) & (ix >= 0) & (iy < self.labels.shape[0]) & (ix < self.labels.shape[1])
        iy, ix = iy[inside], ix[inside]
        lab = self.labels[iy, ix]
        deep = (lab == FREE) & (self.wall_dist[iy, ix] > depth)
        return int((lab != UNKNOWN).sum()), int(deep.sum())

    def cells(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """[iy, ix] indices of points (m), unclipped."""
        idx = np.floor((points - self.origin) / self.resolution).astype(np.int64)
        return idx[:, 1], idx[:, 0]

    def lookup(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Labels and wall-band flags of the cells under points (UNKNOWN outside the grid)."""
        iy, ix = self.cells(points)
        inside = (iy >= 0) & (ix >= 0) & (iy < self.labels.shape[0]) & (ix < self.labels.shape[1])
        lab = np.zeros(len(points), dtype=np.uint8)
        band = np.zeros(len(points), dtype=bool)
        lab[inside] = self.labels[iy[inside], ix[inside]]
        band[inside] = self.wall_band[iy[inside], ix[inside]]
        return lab, band


def _interior_free(m: MergeInput, raster: Raster) -> np.ndarray:
    """B's free cells that are not next to one of its own walls."""
    _, band = raster.lookup(m.free)
    return m.free[~band]


def verify(
    map_a: MergeInput,
    map_b: MergeInput,
    transform: Transform,
    options: VerifyOptions | None = None,
    raster_a: Raster | None = None,
    raster_b: Raster | None = None,
) -> Verification:
    """Accept or refuse ``transform`` (B -> A) from the maps' agreement on their overlap."""
    opt = options or VerifyOptions()
    ra = raster_a or Raster(map_a, opt.wall_band)
    rb = raster_b or Raster(map_b, opt.wall_band)
    occ_b = apply(transform, map_b.occupied)
    if ra.has_free and rb.has_free:
        lab_o, band_o = ra.lookup(occ_b)
        free_b = apply(transform, _interior_free(map_b, rb))
        lab_f, _ = ra.lookup(free_b)
        occ_agree = int(band_o.sum())
        occ_dis = int(((lab_o == FREE) & ~band_o).sum()) + int((lab_f == OCCUPIED).sum())
        free_agree = int((lab_f == FREE).sum())
        overlap_cells = int((lab_o != UNKNOWN).sum() + (lab_f != UNKNOWN).sum())
        agree, disagree = occ_agree + free_agree, occ_dis
        smaller = min(ra.known, rb.known)
        deep_clash = deep_known = 0
        if opt.deep_weight or opt.max_deep_clash < 1.0:
            occ_a = apply(invert(transform), map_a.occupied)
            for pts, other in ((occ_b, ra), (occ_a, rb)):
                known, deep = other.deep_free(pts, opt.clash_depth)
                deep_known += known
                deep_clash += deep
    else:
        if ra.tree is None or rb.tree is None:
            return Verification(
                False, "no occupied cells to compare", 0.0, 0.0, 0.0, 0, 0, 0, 0, 0.0
            )
        deep_clash = deep_known = 0
        # Each map's walls inside the other's explored area (hull) must lie on its walls.
        occ_a = apply(invert(transform), map_a.occupied)
        occ_agree = occ_dis = 0
        for pts, other in ((occ_b, ra), (occ_a, rb)):
            seen = other.explored(pts, opt.known_radius)
            near = other.tree.query(pts[seen], distance_upper_bound=1.5 * other.resolution)[0]
            hits = int(np.isfinite(near).sum())
            occ_agree += hits
            occ_dis += int(seen.sum()) - hits
        agree, disagree, overlap_cells = occ_agree, occ_dis, (occ_agree + occ_dis) // 2
        smaller = min(len(map_a.occupied), len(map_b.occupied))
    total = agree + disagree
    acceptance = agree / total if total else 0.0
    occ_total = occ_agree + occ_dis
    occupied_index = occ_agree / occ_total if occ_total else 0.0
    overlap = min(1.0, overlap_cells / smaller) if smaller else 0.0
    deep_share = deep_clash / deep_known if deep_known else 0.0
    reason = "accepted"
    if overlap_cells < opt.min_overlap_cells or overlap < opt.min_overlap:
        reason = f"overlap too small ({overlap:.1%}, {overlap_cells} cells)"
    elif acceptance < opt.min_acceptance:
        reason = f"acceptance index {acceptance:.3f} < {opt.min_acceptance}"
    elif occupied_index < opt.min_occupied_index:
        reason = f"wall agreement {occupied_index:.3f} < {opt.min_occupied_index}"
    elif occ_agree < opt.min_wall_agree:
        reason = f"only {occ_agree} wall cells agree (< {opt.min_wall_agree})"
    elif deep_share > opt.max_deep_clash:
        reason = (
            f"{deep_share:.1%} of the walls ({deep_clash} cells) cross the other map's floor "
            f"(> {opt.max_deep_clash:.1%})"
        )
    return Verification(
        reason == "accepted",
        reason,
        acceptance,
        occupied_index,
        overlap,
        occ_agree,
        agree,
        disagree,
        overlap_cells,
        float(occ_agree - opt.clash_weight * disagree - opt.deep_weight * deep_clash),
        deep_clash,
        deep_share,
    )


def trail_clash(
    map_a: MergeInput, map_b: MergeInput, transform: Transform, clearance: float = 0.15
) -> int:
    """Wall cells of either map within ``clearance`` (m) of the path the other map's robot
    drove, with B laid onto A by ``transform``; 0 for a map without a trail."""
    count = 0
    for walls, path in ((apply(transform, map_b.occupied), map_a.trail),
                        (apply(invert(transform), map_a.occupied), map_b.trail)):  # fmt: skip
        if path is not None and len(path) and len(walls):
            d = cKDTree(path).query(walls, distance_upper_bound=clearance)[0]
            count += int(np.isfinite(d).sum())
    return count
