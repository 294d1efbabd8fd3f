"""The metric maps' inverse sonar model: echo arcs, and free rays that stop at known walls.

The classic sonar cone model (Moravec & Elfes) clears the whole cone up to each reading. With
the Pioneer sonar that clears space through walls: a reading is the nearest *echo* in the
cone, and a wall met at more than 22.5 deg incidence returns none, so the echo of a wall
behind it (or of a corner beside it) clears a cone through the oblique wall; the env's maps
labelled 96 % of the wall cells they touched free. `BeamModel` keeps Elfes' echo arc and
treats free space and conflicting evidence as the later sonar-mapping work does:

* **no-echo readings clear nothing** (Konolige's MURIEL, Thrun's forward model: a max-range
  reading is mostly a specular miss and says little about the cells it passes), except for
  a single-ray sonar without specular loss or dropout, whose empty reading is exact: its
  ray is clear up to the max range (`no_echo_reach`);
* **free space is traced along the beam axis** (or rays every ~0.7 cell across a central
  `clear_cone`), not across the whole cone: the echo's bearing in the cone is unknown, and
  the cone's edges are what crosses oblique walls beside the echo;
* **occlusion:** a ray stops at the first cell the map holds as occupied. Conflicting
  evidence is resolved for the obstacle, which a specular miss explains, rather than for the
  floor behind it. A cell that echoed more than once (`confirmed`) is never worn down; one
  arc's worth is (`erode`), so an arc drawn across open floor by a far reading fades;
* a ray clears only the cells it leaves before ``r - band``, never the cell of the echo,
  and none beyond `free_reach` (1.5 m for a cone sonar with specular loss): where the axis
  meets a wall at grazing incidence, that wall returns no echo while a ray at the cone's
  edge passes its end and echoes off a farther wall, so the longer a reading, the likelier
  its axis crossed a wall it could not see (in the generated mazes, with exact odometry,
  the median such reading was 4 m and met the wall 2.2 m out);
* **echo arcs** add `l_occ` on the cells within ``band`` of the reading across the
  `echo_cone` (the echo can come from anywhere in it), explaining away as MURIEL does: when
  some arc cell is not held free (log-odds >= `arc_floor`), the echo came from those and the
  arc leaves the held floor alone; when the map holds the whole arc free, the map is wrong
  somewhere on it and every arc cell is raised (a wall that rays wrongly cleared comes back);
* **independent evidence only:** a scan is integrated once the robot has moved 5 cm or
  turned 3 deg since the last one (gmapping's linear / angular update), so a parked robot's
  repeated readings do not pile up, through an oblique wall, into a free label;
* **teammates explain their echoes:** in the known-pose merged map an echo at the range of
  another robot's position estimate inside the cone marks no arc (a robot is not a wall).

Per robot and step, one compiled call applies all sonars: first every sonar's free rays
(occluded by the map as it stood), then every echo arc, so one reading's arc never blocks
another reading of the same scan that saw farther. With a truth raster the same call keeps
the metric pipeline's label counts (`track_label`; see `cogmap_env.metric.mapper`).
Measured by `benchmarks/map_quality.py` (see the README's Metrics section).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from cogmap_env.metric import scan_matching
from cogmap_env.metric.occupancy import (
    FREE_LOGODDS,
    MAX_RANGE_EPS,
    OCCUPIED_LOGODDS,
    _edges,
    _row_spans,
    _sector_rows,
    _sensor_pose,
    _wedge_lines,
)
from cogmap_env.metric.scan_matching import add_echo_points, match_scan, wrap
from cogmap_env.robot import (
    BODY_RADIUS,
    SONAR_CONE,
    SONAR_MAX_RANGE,
    SONAR_MIN_RANGE,
    SONAR_POSES,
)

#: Layout of the BeamModel parameter vector read by the kernels.
(
    _L_FREE,
    _L_OCC,
    _BAND,
    _CLEAR_HALF,
    _ECHO_HALF,
    _FREE_CLAMP,
    _OCC_CLAMP,
    _MIN_RANGE,
    _MAX_RANGE,
    _ERODE,
    _ARC_FLOOR,
    _RAY_SPACING,
    _CONFIRMED,
    _ARC_REFERENCE,
    _CHORD_WEIGHT,
    _BAND_PER_METRE,
    _EXPLAIN_OCCUPIED,
    _SPREAD_CELLS,
    _ERASE,
    _GATE_LINEAR,
    _GATE_ANGULAR,
    _FREE_REACH,
    _NO_ECHO_REACH,
    _MATCH_ITERATIONS,  # the scan matcher's parameters follow, in `match_scan`'s order
) = range(24)
_MATCH_FIELDS = scan_matching.N_PARAMS

#: `BeamModel.for_sonar`'s free-ray reach (m) for a cone sonar or one with specular loss.
CONE_FREE_REACH = 1.5

#: Truth-raster labels (cogmap_env.world FREE, SOLID), numeric so the kernels need no import.
_TRUTH_FREE = 0
_TRUTH_SOLID = 1
_TRUTH_MIXED = 3  # SOLID cells that hold free space too (cogmap_env.metric.mapper.MIXED)
#: Label counts kept by the tracking kernels (indices into the counts array):
#: seen reachable-free cells labelled free, SOLID cells labelled free, other non-free
#: (unreachable) cells labelled free, SOLID cells labelled occupied.
SEEN_FREE, SOLID_FREE, OTHER_FREE, SOLID_OCCUPIED = range(4)
N_COUNTS = 4


@numba.njit(cache=True, inline="always")
def net_count(counts):
    """The coverage numerator of label counts: seen reachable-free cells labelled free less
    the non-free cells labelled free (cells, may be negative)."""
    return counts[SEEN_FREE] - counts[SOLID_FREE] - counts[OTHER_FREE]


@numba.njit(cache=True, inline="always")
def track_label(truth, seen, counts, j, i, before, after):
    """Update the label counts for cell [j, i] whose log-odds went from before to after."""
    fb = before < FREE_LOGODDS
    fa = after < FREE_LOGODDS
    ob = before > OCCUPIED_LOGODDS
    oa = after > OCCUPIED_LOGODDS
    if fb == fa and ob == oa:
        return
    t = truth[j, i]
    df = np.int64(fa) - np.int64(fb)
    if t == _TRUTH_FREE:
        if seen[j, i] != 0:
            counts[SEEN_FREE] += df
    elif t == _TRUTH_SOLID:
        counts[SOLID_FREE] += df
        counts[SOLID_OCCUPIED] += np.int64(oa) - np.int64(ob)
    elif t == _TRUTH_MIXED:
        counts[SOLID_OCCUPIED] += np.int64(oa) - np.int64(ob)
    else:
        counts[OTHER_FREE] += df


@numba.njit(cache=True, inline="always")
def _free_ray(L, ox, oy, res, sx, sy, dx, dy, length, p, stamp, sid, sx0, sy0, tr, stamped):
    """Free increments along one ray from (sx, sy) in unit direction (dx, dy) on the cells it
    leaves before `length` (m), each cell once per stamp id `sid` (`stamped`: a sonar's
    only ray meets each cell once, and leaves the stamps alone); stops at the first
    occupied cell (which gets only `erode` times the increment)."""
    truth, seen, counts, track = tr
    ny, nx = L.shape
    fx, fy = (sx - ox) / res, (sy - oy) / res
    ix, iy = int(math.floor(fx)), int(math.floor(fy))
    step_x = 1 if dx > 0.0 else -1
    step_y = 1 if dy > 0.0 else -1
    inf = math.inf
    tdx = res / abs(dx) if dx != 0.0 else inf
    tdy = res / abs(dy) if dy != 0.0 else inf
    tx = ((ix + (1 if dx > 0.0 else 0)) - fx) * res / dx if dx != 0.0 else inf
    ty = ((iy + (1 if dy > 0.0 else 0)) - fy) * res / dy if dy != 0.0 else inf
    l_free, lowest = p[_L_FREE], -p[_FREE_CLAMP]
    sny, snx = stamp.shape
    inv_res = 1.0 / res
    t_enter = 0.0
    while True:
        t_exit = min(tx, ty)
        if t_exit > length:
            return
        if not (0 <= ix < nx and 0 <= iy < ny):
            return
        before = L[iy, ix]
        occluded = before > OCCUPIED_LOGODDS
        ky, kx = iy - sy0, ix - sx0
        fresh = True
        if stamped and 0 <= ky < sny and 0 <= kx < snx:
            fresh = stamp[ky, kx] != sid
            stamp[ky, kx] = sid
        if fresh and before <= p[_CONFIRMED]:
            # a ray that only clips the cell's corner says little about it
            chord = min(t_exit - t_enter, res) * inv_res if p[_CHORD_WEIGHT] > 0.0 else 1.0
            inc = (l_free * p[_ERODE] if occluded else l_free) * chord
            after = max(before + inc, lowest)
            if after < before:
                L[iy, ix] = after
                if track:
                    track_label(truth, seen, counts, iy, ix, before, after)
        if occluded:
            return
        t_enter = t_exit
        if tx < ty:
            tx += tdx
            ix += step_x
        else:
            ty += tdy
            iy += step_y


@numba.njit(cache=True, inline="always")
def _echo_arc(L, ox, oy, res, sx, sy, sth, r, p, lo_in, hi_in, lo_out, hi_out, tr):
    """Occupied increments on the echo arc: cells within band of r across the echo cone."""
    truth, seen, counts, track = tr
    ny, nx = L.shape
    band = p[_BAND] + p[_BAND_PER_METRE] * r
    # a single-ray sonar still marks the cell its echo came from
    half = max(p[_ECHO_HALF], 0.6 * res / max(r, res))
    edges = _edges(sth, half)
    lines = _wedge_lines(edges)
    outer = r + band
    inner = max(r - band, 0.0)
    iy0, iy1 = _band_rows(sy, edges, inner, outer, oy, res, ny)
    inv_res = 1.0 / res
    _row_spans(sx, sy, lines, outer * outer, iy0, iy1, oy, res, ox, inv_res, nx, lo_out, hi_out)
    _row_spans(sx, sy, lines, inner * inner, iy0, iy1, oy, res, ox, inv_res, nx, lo_in, hi_in)
    # the echo came from one of the arc's cells: a far (wide) arc says less about each
    l_occ, clamp = p[_L_OCC] * min(1.0, p[_ARC_REFERENCE] / r), p[_OCC_CLAMP]
    # explaining away: when some arc cell is not known free, the echo came from those, and
    # the arc leaves known floor alone; when the map holds the whole arc free, it is wrong
    # somewhere on it, and every arc cell is raised
    for j in range(iy1 - iy0):  # a row without inner cells: the whole span is band
        if hi_in[j] <= lo_in[j]:
            lo_in[j] = hi_in[j] = hi_out[j]
    floor = -math.inf
    cells = 0
    explained = False
    if p[_ARC_FLOOR] > -math.inf:
        arc_floor = p[_ARC_FLOOR]
        # without explain_occupied only the floor matters: the first cell at or above it
        # settles it; the cell count comes from the spans
        scan_all = p[_EXPLAIN_OCCUPIED] > 0.0
        for j in range(iy1 - iy0):
            n_lo = lo_in[j] - lo_out[j]
            n = n_lo + hi_out[j] - hi_in[j]
            cells += n
            if floor == arc_floor and not scan_all:
                continue
            for q in range(n):
                v = L[iy0 + j, _band_cell(lo_out[j], hi_in[j], n_lo, q)]
                if v >= arc_floor:
                    floor = arc_floor
                    if not scan_all:
                        break
                if v > OCCUPIED_LOGODDS:
                    explained = True
    if explained and p[_EXPLAIN_OCCUPIED] > 0.0:
        # a known obstacle on the arc explains the echo: only cells leaning occupied rise
        floor = 0.0
    elif p[_SPREAD_CELLS] > 0.0 and cells > 0:
        # unexplained: the echo's source is one of the arc's cells (Elfes): spread the evidence
        l_occ *= min(1.0, p[_SPREAD_CELLS] / cells)
    for j in range(iy1 - iy0):
        iy = iy0 + j
        n_lo = lo_in[j] - lo_out[j]
        for q in range(n_lo + hi_out[j] - hi_in[j]):
            ix = _band_cell(lo_out[j], hi_in[j], n_lo, q)
            before = L[iy, ix]
            if before < floor:
                continue
            after = min(before + l_occ, clamp)
            L[iy, ix] = after
            if track:
                track_label(truth, seen, counts, iy, ix, before, after)


@numba.njit(cache=True, inline="always")
def _band_cell(lo_out, hi_in, n_lo, q):
    """Column of a row's q-th band cell, left to right: the n_lo cells from lo_out, then
    those from hi_in (the row's inner cells [lo_out + n_lo, hi_in) are skipped)."""
    return lo_out + q if q < n_lo else hi_in + (q - n_lo)


@numba.njit(cache=True, inline="always")
def _band_rows(sy, edges, inner, outer, oy, res, ny):
    """Row range [iy0, iy1) (clipped to [0, ny)) holding the cells of an echo band: the
    sector's part between radii inner and outer (m). Its y extent spans the edges' ends at
    both radii and the outer arc's top or bottom when the wedge holds it (`_sector_rows`
    with the apex replaced by the inner arc); a row outside it has no band cell, as its
    outer and inner chord spans coincide (up to rounding, far inside the slack)."""
    e1x, e1y, e2x, e2y = edges
    ymin = min(inner * e1y, inner * e2y, outer * e1y, outer * e2y)
    ymax = max(inner * e1y, inner * e2y, outer * e1y, outer * e2y)
    if e1x >= 0.0 and e2x <= 0.0:  # the wedge holds straight up
        ymax = outer
    if e1x <= 0.0 and e2x >= 0.0:  # ... straight down
        ymin = -outer
    slack = 1e-6  # m
    iy0 = max(int(math.floor((sy + ymin - slack - oy) / res)), 0)
    iy1 = min(int(math.floor((sy + ymax + slack - oy) / res)) + 1, ny)
    return iy0, iy1


@numba.njit(cache=True, inline="always")
def _erase_arcs(L, ox, oy, res, sx, sy, sth, length, p, lo, hi, tr):
    """Wear down unconfirmed occupied evidence (0 < L <= confirmed) across the echo cone
    nearer than `length` (m), to unknown at most."""
    truth, seen, counts, track = tr
    ny, nx = L.shape
    edges = _edges(sth, p[_ECHO_HALF])
    lines = _wedge_lines(edges)
    iy0, iy1 = _sector_rows(sy, edges, length, oy, res, ny)
    _row_spans(sx, sy, lines, length * length, iy0, iy1, oy, res, ox, 1.0 / res, nx, lo, hi)
    dec, top = -p[_L_FREE] * p[_ERASE], p[_CONFIRMED]
    for j in range(iy1 - iy0):
        iy = iy0 + j
        for ix in range(lo[j], hi[j]):
            before = L[iy, ix]
            if 0.0 < before <= top:
                after = max(before - dec, 0.0)
                L[iy, ix] = after
                if track:
                    track_label(truth, seen, counts, iy, ix, before, after)


@numba.njit(cache=True, inline="always")
def _echo_of_mate(sx, sy, sth, r, half, mates):
    """Whether a teammate's body (centre estimate in `mates`) lies in the cone at the echo's
    range r (m) from the transducer at (sx, sy) heading sth."""
    gap = BODY_RADIUS + 0.15
    # squared bounds 1 mm outside the gap: a mate beyond them fails the exact test below
    far2 = (r + gap + 1e-3) ** 2
    near = r - gap - 1e-3
    near2 = near * near if near > 0.0 else -1.0
    for j in range(mates.shape[0]):
        dx, dy = mates[j, 0] - sx, mates[j, 1] - sy
        d2 = dx * dx + dy * dy
        if d2 > far2 or d2 < near2:
            continue
        d = math.hypot(dx, dy)
        if abs(d - r) > gap or d < 1e-6:
            continue
        off = math.atan2(dy, dx) - sth
        off = abs(off - 2.0 * math.pi * math.floor((off + math.pi) / (2.0 * math.pi)))
        if off <= half + math.asin(min(1.0, BODY_RADIUS / d)):
            return True
    return False


@numba.njit(cache=True, inline="always")
def _free_length(r, p):
    """How far (m) a reading r (m, an echo) says its cone is clear: up to the echo band,
    and never beyond `free_reach`."""
    return min(r - p[_BAND] - p[_BAND_PER_METRE] * r, p[_FREE_REACH])


@numba.njit(cache=True)
def beam_update(
    L, ox, oy, res, pose, ranges, sonar_poses, p, stamp, stamp_ids, truth, seen, counts, mates
):
    """Apply one robot's readings `ranges` (S,) taken at `pose` (x, y, theta in L's frame) to
    log-odds L [iy, ix] with origin (ox, oy) and cell size res (see the module docstring).

    `stamp` (int32 window) and `stamp_ids` (int64 (1,), the last id used) mark the cells a
    sonar's rays already cleared; the window is centred on the robot's cell. With `truth`
    of L's shape (else empty), label changes update `counts` (`track_label`), `seen` being
    the cells some robot had in line of sight. `mates` (M, 2) are the other robots' position
    estimates (m, L's frame; may be empty): an echo at a teammate's range within the cone is
    explained by the teammate and marks no arc (a robot is no wall).
    """
    spans = np.empty((4, _span_rows(p, res)), np.int64)
    _beam_update(
        L,
        ox,
        oy,
        res,
        pose,
        ranges,
        sonar_poses,
        p,
        stamp,
        stamp_ids,
        truth,
        seen,
        counts,
        mates,
        spans,
    )


@numba.njit(cache=True, inline="always")
def _span_rows(p, res):
    """Rows (of cells `res` m) that one sonar's cone, echo band included, spans at most."""
    max_range = p[_MAX_RANGE]
    return int(2.0 * (max_range + p[_BAND] + p[_BAND_PER_METRE] * max_range) / res) + 4


@numba.njit(cache=True)
def _beam_update(
    L,
    ox,
    oy,
    res,
    pose,
    ranges,
    sonar_poses,
    p,
    stamp,
    stamp_ids,
    truth,
    seen,
    counts,
    mates,
    spans,
):
    """`beam_update` with the chord-span scratch `spans` (int64 (4, >= _span_rows))."""
    ny, nx = L.shape
    track = truth.shape[0] == ny and truth.shape[1] == nx
    tr = (truth, seen, counts, track)
    c, s = math.cos(pose[2]), math.sin(pose[2])
    sny, snx = stamp.shape
    sx0 = int(math.floor((pose[0] - ox) / res)) - snx // 2
    sy0 = int(math.floor((pose[1] - oy) / res)) - sny // 2
    clear_half, spacing = p[_CLEAR_HALF], p[_RAY_SPACING] * res
    max_range, min_range = p[_MAX_RANGE], p[_MIN_RANGE]
    for k in range(sonar_poses.shape[0]):
        r = ranges[k]
        if math.isnan(r):
            continue
        if r >= max_range - MAX_RANGE_EPS:
            length = p[_NO_ECHO_REACH]  # no echo: clear only where that is exact
        else:
            length = _free_length(max(r, min_range), p)
        if length <= 0.0:
            continue
        sx, sy, sth = _sensor_pose(pose, c, s, sonar_poses[k])
        stamp_ids[0] += 1
        sid = np.int32(stamp_ids[0] & 0x7FFFFFFF)
        n_rays = 1 if clear_half <= 0.0 else int(math.ceil(2.0 * clear_half * length / spacing)) + 1
        for m in range(n_rays):
            a = sth if n_rays == 1 else sth - clear_half + 2.0 * clear_half * m / (n_rays - 1)
            _free_ray(
                L,
                ox,
                oy,
                res,
                sx,
                sy,
                math.cos(a),
                math.sin(a),
                length,
                p,
                stamp,
                sid,
                sx0,
                sy0,
                tr,
                n_rays > 1,
            )
    lo_in, hi_in, lo_out, hi_out = spans[0], spans[1], spans[2], spans[3]
    if p[_ERASE] > 0.0:
        for k in range(sonar_poses.shape[0]):
            r = ranges[k]
            if math.isnan(r) or r >= max_range - MAX_RANGE_EPS:
                continue
            r = max(r, min_range)
            length = _free_length(r, p)
            if length > 0.0:
                sx, sy, sth = _sensor_pose(pose, c, s, sonar_poses[k])
                _erase_arcs(L, ox, oy, res, sx, sy, sth, length, p, lo_in, hi_in, tr)
    for k in range(sonar_poses.shape[0]):
        r = ranges[k]
        if math.isnan(r) or r >= max_range - MAX_RANGE_EPS:
            continue
        r = max(r, min_range)
        sx, sy, sth = _sensor_pose(pose, c, s, sonar_poses[k])
        if _echo_of_mate(sx, sy, sth, r, p[_ECHO_HALF], mates):
            continue
        _echo_arc(L, ox, oy, res, sx, sy, sth, r, p, lo_in, hi_in, lo_out, hi_out, tr)


@numba.njit(cache=True, inline="always")
def gate_open(p, pose, last):
    """Whether a scan at `pose` (x, y, theta) is integrated given the last integrated pose
    `last` (NaN: none yet); updates `last` when it is."""
    if not (p[_GATE_LINEAR] > 0.0 or p[_GATE_ANGULAR] > 0.0) or math.isnan(last[0]):
        last[0], last[1], last[2] = pose[0], pose[1], pose[2]
        return True
    d = math.hypot(pose[0] - last[0], pose[1] - last[1])
    a = pose[2] - last[2]
    a = abs(a - 2.0 * math.pi * math.floor((a + math.pi) / (2.0 * math.pi)))
    if d >= p[_GATE_LINEAR] or a >= p[_GATE_ANGULAR]:
        last[0], last[1], last[2] = pose[0], pose[1], pose[2]
        return True
    return False


@numba.njit(cache=True)
def beam_replay(L, ox, oy, res, poses, ranges, sonar_poses, p, stamp):
    """Apply a history of readings (T, S) taken at poses (T, 3) to one grid."""
    ids = np.zeros(1, np.int64)
    no_truth = np.zeros((0, 0), np.uint8)
    no_seen = np.zeros((0, 0), np.uint32)
    counts = np.zeros(N_COUNTS, np.int64)
    no_mates = np.zeros((0, 2))
    last = np.full(3, np.nan)
    for t in range(poses.shape[0]):
        if not gate_open(p, poses[t], last):
            continue
        beam_update(
            L,
            ox,
            oy,
            res,
            poses[t],
            ranges[t],
            sonar_poses,
            p,
            stamp,
            ids,
            no_truth,
            no_seen,
            counts,
            no_mates,
        )


_NO_TRUTH = np.zeros((0, 0), dtype=np.uint8)
_NO_SEEN = np.zeros((0, 0), dtype=np.uint32)
_NO_MATES = np.zeros((0, 2))


class BeamModel:
    """Inverse sonar model of the metric maps (see the module docstring); a
    ``cogmap_env.metric.occupancy.SensorModel``.

    Args:
        clear_cone: full angle (rad) of the beam's central part that echoes clear; 0 traces
            the beam axis only (a single-ray sonar).
        echo_cone: full angle (rad) of the arc that echoes mark occupied.
        l_free: log-odds added to each cleared cell (< 0).
        l_occ: log-odds added to each echo-arc cell (> 0).
        band: half-width (m) of the echo band at range 0; rays clear up to r - band.
        band_per_metre: growth of the band with the reading r (m per m): the band is
            band + band_per_metre * r, so that it covers the range noise.
        free_clamp, occ_clamp: log-odds stay within [-free_clamp, occ_clamp]; a small
            free_clamp lets later echoes restore a wall that rays wrongly cleared.
        erode: share of the free increment an occluding (occupied) cell takes.
        arc_floor: echo arcs leave cells below this log-odds alone (explaining away).
        ray_spacing: distance (cells) between neighbouring rays at the end of a beam.
        confirmed: log-odds above which an occluding cell is not worn down at all (an
            obstacle that echoed several times).
        arc_reference: range (m) up to which an echo arc adds the full `l_occ`; a farther
            (wider) arc adds l_occ * arc_reference / r to each of its cells.
        chord_weight: scale a cell's free increment by the ray's chord through it (in
            cells, at most 1), so a ray clipping an obstacle's corner barely clears it.
        explain_occupied: an arc holding a cell the map already has occupied raises only
            its cells that lean occupied (the known obstacle explains the echo).
        spread_cells: an unexplained arc of n cells adds l_occ * min(1, spread_cells / n)
            to each (Elfes: the echo came from one of them); 0 adds the full l_occ. Measured
            (pioneer, 5 worlds): 4 raises coverage 0.30 -> 0.41 and accuracy 0.53 -> 0.67,
            but false-free 0.05 -> 0.09, so it is off by default.
        erase: across the whole echo cone nearer than r - band (and `free_reach`), cells
            leaning occupied but not `confirmed` lose erase * |l_free|, down to unknown (0),
            never to free: a reading that saw past an echo arc of an earlier reading wears it
            away without clearing anything through an oblique wall.
        free_reach: farthest a free ray clears, or `erase` wears (m), whatever the reading
            (module docstring).
        no_echo_reach: how far (m) a reading with no echo clears its rays; 0 (the default):
            nothing, as such a reading is mostly a specular miss. `for_sonar` sets it to the
            max range less the echo band for a single-ray sonar without specular loss or
            dropout, whose empty reading is exact: nothing lies on its ray within range.
        gate_linear, gate_angular: a scan is integrated only once the robot has moved
            gate_linear m or turned gate_angular rad since the last integrated one (as
            gmapping's linearUpdate / angularUpdate): a parked or slowly turning robot's
            repeated readings are not independent evidence. 0: every scan. Measured
            (pioneer sonar and odometry, 5 worlds): 0.05 m / 0.05 rad takes false-free from
            0.060 to 0.044 at the same recall, for 8 % less coverage.
        max_range, min_range: the sonar's range limits (m); readings >= max_range - 1 mm are
            no echo.
        sonar_poses: (S, 3) sonar poses in the robot frame (x, y, heading).
        match_iterations: Gauss-Newton steps of the scan matcher that corrects each robot's
            odometry pose before its scan is integrated into the merged map
            (`cogmap_env.metric.scan_matching`); 0: no matching (maps at odometry).
        match_prior_xy, match_prior_theta: weights (1/m^2, 1/rad^2) of the pull toward the
            odometry's prediction, in units of one matched endpoint.
        match_max_step, match_max_turn: largest correction (m, rad) per integrated scan.
        match_min_matches: fewer endpoints matched to mapped echoes leave the pose alone.
        match_gate: farthest mapped echo (m) an endpoint is matched to.
        match_memory: endpoints a cell's mean echo position averages at most.
        match_scale: scale (m) of the matcher's robust (Cauchy) weight of a residual.
    """

    def __init__(
        self,
        clear_cone: float = 0.0,
        echo_cone: float = SONAR_CONE,
        l_free: float = -0.3,
        l_occ: float = 0.9,
        band: float = 0.075,
        free_clamp: float = 2.0,
        occ_clamp: float = 5.0,
        erode: float = 1.0,
        arc_floor: float = -1.5,
        ray_spacing: float = 0.7,
        confirmed: float = 1.0,
        arc_reference: float = SONAR_MAX_RANGE,
        chord_weight: bool = True,
        band_per_metre: float = 0.0,
        explain_occupied: bool = False,
        spread_cells: float = 0.0,
        erase: float = 0.0,
        gate_linear: float = 0.05,
        gate_angular: float = 0.05,
        free_reach: float = math.inf,
        no_echo_reach: float = 0.0,
        max_range: float = SONAR_MAX_RANGE,
        min_range: float = SONAR_MIN_RANGE,
        sonar_poses: np.ndarray = SONAR_POSES,
        match_iterations: int = 0,
        match_prior_xy: float = 2.0,
        match_prior_theta: float = 2.0,
        match_max_step: float = 0.02,
        match_max_turn: float = math.radians(1.0),
        match_min_matches: int = 3,
        match_gate: float = 0.15,
        match_memory: int = 20,
        match_scale: float = 0.03,
    ) -> None:
        if not l_free < 0.0 < l_occ:
            raise ValueError(f"need l_free < 0 < l_occ, got {l_free}, {l_occ}")
        if not 0.0 <= erode <= 1.0:
            raise ValueError(f"erode must be in [0, 1], got {erode}")
        self.clear_cone, self.echo_cone = float(clear_cone), float(echo_cone)
        self.band, self.max_range = float(band), float(max_range)
        self.params = np.array(
            [
                l_free,
                l_occ,
                band,
                clear_cone / 2.0,
                echo_cone / 2.0,
                free_clamp,
                occ_clamp,
                min_range,
                max_range,
                erode,
                arc_floor,
                ray_spacing,
                confirmed,
                arc_reference,
                float(chord_weight),
                band_per_metre,
                float(explain_occupied),
                spread_cells,
                erase,
                gate_linear,
                gate_angular,
                free_reach,
                no_echo_reach,
                match_iterations,
                match_prior_xy,
                match_prior_theta,
                match_max_step,
                match_max_turn,
                match_min_matches,
                match_gate,
                match_memory,
                match_scale,
            ]
        )
        self.sonar_poses = np.ascontiguousarray(sonar_poses, dtype=np.float64)
        self._mount = float(np.max(np.hypot(self.sonar_poses[:, 0], self.sonar_poses[:, 1])))
        self._ids = np.zeros(1, np.int64)
        self._stamp = self.new_stamp(0.1)

    @property
    def matches_scans(self) -> bool:
        """Whether the mapper matches each scan to the map before integrating it."""
        return self.params[_MATCH_ITERATIONS] > 0.0

    @classmethod
    def for_sonar(cls, sonar: object, **overrides: float) -> BeamModel:
        """The model matched to a `cogmap_env.sim.sonar.SonarModel`: its echo cone (a
        single-ray sonar marks the cell on its axis only), an echo band that covers one
        sigma of its range noise, its range limits, free rays cut at `CONE_FREE_REACH` for a
        cone or a sonar with specular loss, no-echo readings that clear their ray for a
        single-ray sonar without specular loss or dropout, and scan matching for a
        single-ray sonar."""
        single = sonar.rays == 1
        kwargs = {
            "echo_cone": 0.0 if single else float(sonar.cone),
            # one sigma of the range noise beyond the cell geometry's 0.075 m
            "band": 0.075 + float(sonar.noise_base),
            "band_per_metre": float(sonar.noise_per_metre),
            "max_range": float(sonar.max_range),
            "min_range": float(sonar.min_range),
            # a single ray's echo lies on its axis, where the matcher puts it; a cone's
            # echo comes from anywhere in it (measured: no gain, README)
            "match_iterations": 3 if single else 0,
        }
        if not single or sonar.specular_angle is not None:
            kwargs["free_reach"] = CONE_FREE_REACH
        elif sonar.dropout == 0.0:
            # an exact ray: nothing on it short of the max range (less the echo band)
            kwargs["no_echo_reach"] = float(sonar.max_range) - kwargs["band"]
        kwargs.update(overrides)
        return cls(**kwargs)

    def new_stamp(self, res: float) -> np.ndarray:
        """A ray-stamp window (int32) covering the model's reach around a robot at `res`."""
        w = 2 * int(math.ceil((self.max_range + self._mount) / res)) + 5
        return np.zeros((w, w), np.int32)

    def reach(self, ranges: np.ndarray) -> float:
        """Farthest distance (m) from the robot centre that `ranges` can touch."""
        r = min(float(np.max(ranges)), self.max_range)
        return r + self.band + self.params[_BAND_PER_METRE] * r + self._mount

    def update(
        self,
        L: np.ndarray,
        origin: tuple[float, float],
        res: float,
        pose: np.ndarray,
        ranges: np.ndarray,
        truth: np.ndarray = _NO_TRUTH,
        seen: np.ndarray = _NO_SEEN,
        counts: np.ndarray | None = None,
    ) -> int:
        """Apply the readings to L (see `beam_update`); returns the change in seen
        reachable-free cells labelled free minus non-free cells labelled free (0 without
        `truth`)."""
        if self._stamp.shape != self.new_stamp(res).shape:
            self._stamp = self.new_stamp(res)
        c = np.zeros(N_COUNTS, np.int64) if counts is None else counts
        before = int(net_count(c))
        beam_update(
            L,
            origin[0],
            origin[1],
            res,
            np.asarray(pose, np.float64),
            np.asarray(ranges, np.float64),
            self.sonar_poses,
            self.params,
            self._stamp,
            self._ids,
            truth,
            seen if seen.shape == truth.shape else np.zeros(truth.shape, np.uint32),
            c,
            _NO_MATES,
        )
        return int(net_count(c)) - before

    def replay(
        self,
        L: np.ndarray,
        origin: tuple[float, float],
        res: float,
        poses: np.ndarray,
        ranges: np.ndarray,
    ) -> None:
        """Apply a history of readings (T, S) taken at poses (T, 3) in one compiled call."""
        beam_replay(
            L,
            origin[0],
            origin[1],
            res,
            np.ascontiguousarray(poses, np.float64),
            np.ascontiguousarray(ranges, np.float64),
            self.sonar_poses,
            self.params,
            self.new_stamp(res),
        )


#: Robots with a bit of their own in the explored bits (robots past 31 share bit 31).
EXPLORED_BITS = 32


def seen_bitsets(shape: tuple[int, int], n_robots: int) -> np.ndarray:
    """Zeroed per-robot bitsets (B, ny, ceil(nx / 64)) uint64 of a merged grid of `shape`
    (ny, nx): bit ix % 64 of word [b, iy, ix // 64] mirrors explored bit b of cell [iy, ix]
    (`_mark_seen`), so a cone's already-marked rows are told by a word or two each."""
    ny, nx = shape
    return np.zeros((min(max(n_robots, 1), EXPLORED_BITS), ny, (nx + 63) // 64), np.uint64)


@numba.njit(cache=True)
def mark_seen(
    explored, truth, L, ox, oy, res, pose, sight, sonar_poses, half, max_range, bit, counts
):
    """OR `bit` into `explored` (uint32, L's shape) over the cells the sonars had in line of
    sight from the true `pose`: each cone (half-angle `half`) up to its nearest surface
    `sight` (S,) (m, inf or >= max_range: max_range) less 0.1 m. Returns how many reachable
    free cells were seen first; seen-first cells already labelled free raise
    counts[SEEN_FREE]."""
    rows = int(2.0 * max_range / res) + 4
    return _mark_seen(
        explored,
        truth,
        L,
        ox,
        oy,
        res,
        pose,
        sight,
        sonar_poses,
        half,
        max_range,
        bit,
        counts,
        np.empty(rows, np.int64),
        np.empty(rows, np.int64),
        np.empty((0, 0), np.uint64),
    )


@numba.njit(cache=True)
def _mark_seen(
    explored,
    truth,
    L,
    ox,
    oy,
    res,
    pose,
    sight,
    sonar_poses,
    half,
    max_range,
    bit,
    counts,
    lo,
    hi,
    mine,
):
    """`mark_seen` with the chord-span scratch lo, hi (int64, >= 2 max_range / res + 4) and
    `mine`: this robot's bitset (`seen_bitsets`' [b] for bit 1 << b), kept in step with
    `explored`, or empty (0, 0) to test `explored` itself."""
    ny, nx = explored.shape
    inv_res = 1.0 / res
    c, s = math.cos(pose[2]), math.sin(pose[2])
    first = 0
    packed = mine.shape[0] == ny
    one = np.uint64(1)
    for k in range(sonar_poses.shape[0]):
        d = min(sight[k], max_range) - 0.1
        if not d > 0.0:
            continue
        sx, sy, sth = _sensor_pose(pose, c, s, sonar_poses[k])
        edges = _edges(sth, half)
        lines = _wedge_lines(edges)
        iy0, iy1 = _sector_rows(sy, edges, d, oy, res, ny)
        _row_spans(sx, sy, lines, d * d, iy0, iy1, oy, res, ox, inv_res, nx, lo, hi)
        for j in range(iy1 - iy0):
            uy = np.uint64(iy0 + j)
            a, b = np.uint64(lo[j]), np.uint64(hi[j])
            if packed:
                if _row_in_bitset(mine, uy, a, b):
                    continue
            elif _row_marked(explored, uy, a, b, bit):
                continue
            for ix in range(a, b):
                e = explored[uy, ix]
                if e & bit:  # marked by this robot before: nothing changes
                    continue
                if e == 0 and truth[uy, ix] == _TRUTH_FREE:
                    first += 1
                    if L[uy, ix] < FREE_LOGODDS:
                        counts[SEEN_FREE] += 1
                explored[uy, ix] = e | bit
                if packed:
                    mine[uy, ix >> np.uint64(6)] |= one << (ix & np.uint64(63))
    return first


@numba.njit(cache=True, inline="always")
def _row_marked(explored, uy, a, b, bit):
    """Whether every cell [uy, a:b] (uint64 indices) of `explored` holds `bit` (an AND over
    the row's span, which LLVM vectorises)."""
    acc = bit
    for ix in range(a, b):
        acc &= explored[uy, ix]
    return acc != 0


@numba.njit(cache=True, inline="always")
def _row_in_bitset(mine, uy, a, b):
    """Whether bitset `mine` (ny, words) uint64 holds every cell [uy, a:b] (uint64 column
    indices; an empty span holds)."""
    if a >= b:
        return True
    six, top = np.uint64(6), np.uint64(63)
    full = np.uint64(0xFFFFFFFFFFFFFFFF)
    w0, w1 = a >> six, (b - np.uint64(1)) >> six
    if w0 == w1:  # most spans: one word
        mask = (full >> (top - ((b - np.uint64(1)) & top))) & (full << (a & top))
        return mine[uy, w0] & mask == mask
    for w in range(w0, w1 + np.uint64(1)):
        first = a & top if w == w0 else np.uint64(0)
        last = (b - np.uint64(1)) & top if w == w1 else top  # inclusive
        mask = (full >> (top - (last - first))) << first
        if mine[uy, w] & mask != mask:
            return False
    return True


@numba.njit(cache=True, inline="always")
def _compose_motion(anchor, odom_then, odom_now, out):
    """out = anchor o (odom_then^-1 o odom_now): a world pose moved on by the odometry's
    motion between two of its estimates (x, y, theta; m, rad)."""
    c0, s0 = math.cos(odom_then[2]), math.sin(odom_then[2])
    dx, dy = odom_now[0] - odom_then[0], odom_now[1] - odom_then[1]
    lx, ly = c0 * dx + s0 * dy, -s0 * dx + c0 * dy
    c, s = math.cos(anchor[2]), math.sin(anchor[2])
    out[0] = anchor[0] + c * lx - s * ly
    out[1] = anchor[1] + s * lx + c * ly
    out[2] = wrap(anchor[2] + odom_now[2] - odom_then[2])


@numba.njit(cache=True)
def _match_and_keep(points, ox, oy, res, pose, ranges, sonar_poses, p, mates, out):
    """Match the scan to the echo points (`scan_matching.match_scan`) and add its echoes at
    the matched pose `out`; echoes a teammate explains (`_echo_of_mate`) take no part."""
    walls = ranges.copy()
    c, s = math.cos(pose[2]), math.sin(pose[2])
    for k in range(sonar_poses.shape[0]):
        sx, sy, sth = _sensor_pose(pose, c, s, sonar_poses[k])
        if walls[k] < p[_MAX_RANGE] and _echo_of_mate(sx, sy, sth, walls[k], p[_ECHO_HALF], mates):
            walls[k] = p[_MAX_RANGE]
    q = p[_MATCH_ITERATIONS : _MATCH_ITERATIONS + _MATCH_FIELDS]
    mr, mn = p[_MAX_RANGE], p[_MIN_RANGE]
    match_scan(points, ox, oy, res, pose, walls, sonar_poses, q, mr, mn, out)
    add_echo_points(points, ox, oy, res, out, walls, sonar_poses, mr, mn, q[scan_matching.MEMORY])


@numba.njit(cache=True)
def step_beams(
    L,
    ox,
    oy,
    res,
    starts,
    odom,
    true_poses,
    ranges,
    sight,
    sonar_poses,
    p,
    see_half,
    stamp,
    stamp_ids,
    truth,
    explored,
    seen_bits,
    counts,
    est_out,
    gains_out,
    hist_pose,
    hist_ranges,
    t,
    last_used,
    echo_points,
):
    """One metric-mapper step for all robots: mark what each robot's sonars had in line of
    sight (true pose), then apply its readings at its estimated pose (true start pose o
    odometry) to the world-frame merged map, when the scan passes the gate (`gate_open`,
    `last_used` (N, 6): each robot's last integrated odometry pose, then, with scan matching,
    the matched world pose it was integrated at: later estimates are that pose moved on by the
    odometry's motion, and each integrated scan is first matched to the echoes mapped so
    far, `echo_points` [iy, ix, 3] of L's shape, `scan_matching`); `seen_bits` mirrors
    `explored` (`seen_bitsets`). Returns the reachable free cells seen first; `gains_out`
    (N,) gets each robot's change in the net correctly-free count."""
    spans, mates, matched = step_scratch(p, res, starts.shape[0])
    return step_beams_buffered(
        L,
        ox,
        oy,
        res,
        starts,
        odom,
        true_poses,
        ranges,
        sight,
        sonar_poses,
        p,
        see_half,
        stamp,
        stamp_ids,
        truth,
        explored,
        seen_bits,
        counts,
        est_out,
        gains_out,
        hist_pose,
        hist_ranges,
        t,
        last_used,
        echo_points,
        spans,
        mates,
        matched,
    )


@numba.njit(cache=True, inline="always")
def step_scratch(p, res, n):
    """Scratch arrays of `step_beams_buffered` for n robots: chord spans (int64 (4, rows)), the
    teammates' positions (n, 2) and a matched pose (3,)."""
    rows = max(_span_rows(p, res), int(2.0 * p[_MAX_RANGE] / res) + 4)
    return np.empty((4, rows), np.int64), np.empty((max(n, 1), 2)), np.empty(3)


@numba.njit(cache=True)
def step_beams_buffered(
    L,
    ox,
    oy,
    res,
    starts,
    odom,
    true_poses,
    ranges,
    sight,
    sonar_poses,
    p,
    see_half,
    stamp,
    stamp_ids,
    truth,
    explored,
    seen_bits,
    counts,
    est_out,
    gains_out,
    hist_pose,
    hist_ranges,
    t,
    last_used,
    echo_points,
    spans,
    mates_buf,
    matched,
):
    """`step_beams` with the scratch arrays of `step_scratch`."""
    first = 0
    max_range = p[_MAX_RANGE]
    matching = p[_MATCH_ITERATIONS] > 0.0
    for i in range(starts.shape[0]):
        o = odom[i]
        last = last_used[i]
        if matching and not math.isnan(last[0]):
            # the last matched pose moved on by the odometry's motion since then
            _compose_motion(last[3:6], last[0:3], o, est_out[i])
        else:
            st = starts[i]
            c, sn = math.cos(st[2]), math.sin(st[2])
            est_out[i, 0] = st[0] + c * o[0] - sn * o[1]
            est_out[i, 1] = st[1] + sn * o[0] + c * o[1]
            a = st[2] + o[2]
            est_out[i, 2] = a - 2.0 * math.pi * math.floor((a + math.pi) / (2.0 * math.pi))
        hist_pose[i, t] = o
        hist_ranges[i, t] = ranges[i]
        net0 = net_count(counts)
        bit = np.uint32(1 << min(i, 31))
        first += _mark_seen(
            explored,
            truth,
            L,
            ox,
            oy,
            res,
            true_poses[i],
            sight[i],
            sonar_poses,
            see_half,
            max_range,
            bit,
            counts,
            spans[0],
            spans[1],
            seen_bits[min(i, EXPLORED_BITS - 1)],
        )
        if not gate_open(p, o, last):
            gains_out[i] = net_count(counts) - net0
            continue
        n = starts.shape[0]
        mates = mates_buf[: n - 1]
        for j in range(n - 1):  # the others' estimates (this step's for j < i, else last)
            other = j + 1 if j >= i else j
            mates[j, 0] = est_out[other, 0]
            mates[j, 1] = est_out[other, 1]
        if matching:
            _match_and_keep(
                echo_points, ox, oy, res, est_out[i], ranges[i], sonar_poses, p, mates, matched
            )
            est_out[i] = matched
            last[3:6] = matched
        _beam_update(
            L,
            ox,
            oy,
            res,
            est_out[i],
            ranges[i],
            sonar_poses,
            p,
            stamp,
            stamp_ids,
            truth,
            explored,
            counts,
            mates,
            spans,
        )
        gains_out[i] = net_count(counts) - net0
    return first
