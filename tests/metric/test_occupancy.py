"""Occupancy grids, the sonar cone model, resampling and the egocentric crop."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cogmap_env.metric.mapper import MetricMapper
from cogmap_env.metric.occupancy import (
    FREE_LOGODDS,
    OCCUPIED_LOGODDS,
    ConeModel,
    FunctionModel,
    OccupancyGrid,
    egocentric_crop,
    update_grid,
)
from cogmap_env.robot import N_SONARS, SONAR_MAX_RANGE
from cogmap_env.sim.sonar import SONAR_PRESETS, SonarRing
from cogmap_env.worlds.world import WALL_THICKNESS, World

#: A 6 x 4 m room; a robot at x = 5 facing +x has the east wall 1 m ahead.
ROOM = World.from_dict({"bounds": [0, 0, 6, 4], "starts": [[5.0, 2.0, 0.0]]})


def parked_grid(sonar: str, steps: int = 20) -> tuple[OccupancyGrid, np.ndarray]:
    pose = np.array([5.0, 2.0, 0.0])
    ring = SonarRing(ROOM.segments, SONAR_PRESETS[sonar])
    rng = np.random.default_rng(0)
    grid = OccupancyGrid.centred((5.0, 2.0), 2.0)
    for _ in range(steps):
        update_grid(grid, pose, ring.read(pose[None], rng)[0])
    return grid, pose


@pytest.mark.parametrize("sonar", ["ideal", "pioneer"])
def test_parked_robot_facing_wall_marks_the_wall(sonar: str) -> None:
    grid, pose = parked_grid(sonar)
    occ = grid.occupied_points()
    assert len(occ) > 0
    rel = occ - pose[:2]
    ahead = np.abs(np.arctan2(rel[:, 1], rel[:, 0])) <= math.radians(20)
    # every occupied cell in front of the robot lies in the wall (x in [6, 6.2]) or within
    # one cell of its face; sonars seeing the wall obliquely put their echo arcs elsewhere
    # (the cone model's known ambiguity), so only the front sector is checked
    assert ahead.sum() >= 5
    x = occ[ahead, 0]
    assert np.all((x >= 6.0 - grid.resolution) & (x <= 6.0 + WALL_THICKNESS))
    if sonar == "pioneer":  # nearest echo in a 5-ray cone: all within one cell of the face
        assert np.all(np.abs(x - 6.0) <= grid.resolution)
    # the wall straight ahead is occupied, the floor between robot and wall free
    labels = grid.labels()
    ix, iy = grid.world_to_cell(np.array([5.95, 2.0]))
    assert labels[iy, ix] == 1
    for x in np.arange(5.35, 5.8, 0.1):
        ix, iy = grid.world_to_cell(np.array([x, 2.0]))
        assert labels[iy, ix] == 0


def test_max_range_readings_only_clear_and_clamp_holds() -> None:
    model = ConeModel(clamp=3.0, noecho_floor=None)
    grid = OccupancyGrid.centred((0.0, 0.0), 1.0)
    for _ in range(50):
        update_grid(grid, np.zeros(3), np.full(N_SONARS, SONAR_MAX_RANGE), model)
    assert grid.shape[0] * grid.resolution > 2 * SONAR_MAX_RANGE  # grew to hold the cones
    assert grid.logodds.max() == 0.0
    assert grid.logodds.min() == pytest.approx(-3.0)
    assert np.count_nonzero(grid.labels() == 1) == 0
    # by default no-echo readings clear only down to the no-echo floor: never "free" alone
    floored = OccupancyGrid.centred((0.0, 0.0), 6.0)
    for _ in range(50):
        update_grid(floored, np.zeros(3), np.full(N_SONARS, SONAR_MAX_RANGE))
    assert floored.logodds.min() == pytest.approx(FREE_LOGODDS / 2)
    assert np.count_nonzero(floored.labels() != -1) == 0
    for _ in range(50):
        update_grid(grid, np.zeros(3), np.full(N_SONARS, 1.0), model)
    assert grid.logodds.max() == pytest.approx(3.0)


def test_protect_free_keeps_known_floor() -> None:
    protected = ConeModel(protect_free=True)
    grid = OccupancyGrid.centred((0.0, 0.0), 1.0)
    update_grid(grid, np.zeros(3), np.full(N_SONARS, 3.0), protected)
    update_grid(grid, np.zeros(3), np.full(N_SONARS, 3.0), protected)
    free_before = grid.labels() == 0
    for _ in range(10):  # an obstacle appears at 1.5 m: its echo cannot flip known floor
        update_grid(grid, np.zeros(3), np.full(N_SONARS, 1.5), protected)
    assert np.all(grid.labels()[free_before] == 0)
    unprotected = ConeModel()
    for _ in range(10):
        update_grid(grid, np.zeros(3), np.full(N_SONARS, 1.5), unprotected)
    assert np.count_nonzero(grid.labels()[free_before] == 1) > 50


def test_growth_keeps_cell_positions() -> None:
    grid = OccupancyGrid.centred((0.0, 0.0), 1.0)
    ix, iy = grid.world_to_cell(np.array([0.33, -0.47]))
    grid.logodds[iy, ix] = 2.5
    grid.ensure(-20.0, -1.0, 0.5, 30.0)
    x0, y0, x1, y1 = grid.extent
    assert x0 <= -20 and y1 >= 30
    ix, iy = grid.world_to_cell(np.array([0.33, -0.47]))
    assert grid.logodds[iy, ix] == 2.5
    assert np.count_nonzero(grid.logodds) == 1
    centre = grid.cell_centres(np.array([ix, iy]))
    assert np.allclose(centre, [0.35, -0.45])
    shape = grid.shape
    grid.ensure(-19.0, -0.5, 0.0, 29.0)  # inside: no growth
    assert grid.shape == shape


def test_labels_thresholds() -> None:
    grid = OccupancyGrid((1, 3))
    grid.logodds[0] = [FREE_LOGODDS - 0.01, 0.0, OCCUPIED_LOGODDS + 0.01]
    assert grid.labels().tolist() == [[0, -1, 1]]
    p = grid.probabilities()[0]
    assert p[0] < 0.3 and p[1] == pytest.approx(0.5) and p[2] > 0.7


def test_resampled_places_points_by_the_transform() -> None:
    grid, _ = parked_grid("ideal")
    transform = (1.3, -0.7, math.pi / 2)
    placed = grid.resampled(transform)
    c, s = math.cos(transform[2]), math.sin(transform[2])
    expected = grid.occupied_points() @ np.array([[c, s], [-s, c]]) + transform[:2]
    got = placed.occupied_points()
    d = np.min(np.linalg.norm(got[:, None] - expected[None], axis=2), axis=1)
    assert len(got) >= 0.8 * len(expected)
    assert np.all(d <= 1.5 * grid.resolution)
    # fusing twice adds the log-odds
    twice = grid.resampled((0.0, 0.0, 0.0), into=grid.resampled((0.0, 0.0, 0.0)))
    ix, iy = twice.world_to_cell(np.array([5.95, 2.0]))
    jx, jy = grid.world_to_cell(np.array([5.95, 2.0]))
    assert twice.logodds[iy, ix] == pytest.approx(2 * grid.logodds[jy, jx])


def test_function_model_plugs_in() -> None:
    def predict(feats: np.ndarray) -> np.ndarray:
        s1, d = feats[:, 0], feats[:, 3]
        return np.where(d < s1 - 0.2, 0.2, np.where(d < s1 + 0.1, 0.8, 0.5))

    model = FunctionModel(predict, radius=2.5)
    truth = ROOM.raster(0.1)
    mapper = MetricMapper(1, truth, sensor_model=model)
    mapper.reset(ROOM.starts)
    ring = SonarRing(ROOM.segments, SONAR_PRESETS["ideal"])
    pose = ROOM.starts.copy()
    gain = 0.0
    for _ in range(3):
        gain += mapper.update(np.zeros((1, 3)), ring.echoes(pose), pose)[0]
    from cogmap_env.metric import scores as metrics

    labels = mapper.merged_map().labels()
    assert mapper.coverage > 0.05
    assert mapper.coverage == pytest.approx(
        metrics.net_coverage(labels, truth, mapper.explored_bits, mapper.mixed)
    )
    assert gain == pytest.approx(mapper.coverage_area)
    own = mapper.robot_maps()[0]
    assert np.count_nonzero(own.labels() == 0) > 100


def test_egocentric_crop_is_heading_up() -> None:
    grid, pose = parked_grid("ideal")
    crop = egocentric_crop(grid, pose, size=32)
    assert crop.shape == (32, 32) and crop.dtype == np.uint8
    # wall 1 m ahead = 10 rows above the centre row (16), free space just ahead
    assert crop[16 - 10, 16] == 0 or crop[16 - 11, 16] == 0
    assert crop[16 - 4, 16] == 255
    assert set(np.unique(crop)) <= {0, 127, 255}
    # turning the pose by 90 deg left puts the wall on the crop's right-hand side
    turned = egocentric_crop(grid, np.array([pose[0], pose[1], math.pi / 2]), size=32)
    assert turned[16, 16 + 10] == 0 or turned[16, 16 + 11] == 0
    # outside the grid is unknown
    far = egocentric_crop(grid, np.array([100.0, 100.0, 0.0]), size=8)
    assert np.all(far == 127)


@pytest.mark.parametrize("nx", [1, 5, 31, 32, 33, 64, 120])
def test_mark_run_windows_match_a_plain_loop(nx):
    from cogmap_env.metric.occupancy import COVERED, _mark_run

    rng = np.random.default_rng(nx)
    explored = rng.integers(0, 4, size=(3, nx)).astype(np.uint32) * (rng.random((3, nx)) < 0.5)
    truth = rng.integers(0, 4, size=(3, nx)).astype(np.uint8)
    for _ in range(300):
        iy = int(rng.integers(0, 3))
        a = int(rng.integers(0, nx + 1))
        b = int(rng.integers(a, nx + 1))
        bit = np.uint32(1 << int(rng.integers(0, 4)))
        want = explored.copy()
        row = want[iy, a:b]
        first = int(np.sum((row == 0) & ((truth[iy, a:b] == 0) | (truth[iy, a:b] == COVERED))))
        want[iy, a:b] |= bit
        assert _mark_run(explored, truth, iy, a, b, bit) == first
        np.testing.assert_array_equal(explored, want)


def test_cone_rows_cover_exactly_the_cells_inside_the_sector():
    """The row spans of a cone (branch-free `_row_spans`) hold exactly the cells whose
    centres lie inside the sector, also where the cone leaves the grid (here through the
    metric mapper's line-of-sight marking, `beam_model.mark_seen`)."""
    from cogmap_env.metric.beam_model import N_COUNTS, mark_seen

    one_sonar = np.array([[0.0, 0.0, 0.0]])
    half = np.deg2rad(15.0)
    rng = np.random.default_rng(7)
    ny, nx, res, ox, oy = 40, 50, 0.1, -1.0, -0.5
    yc, xc = np.mgrid[0:ny, 0:nx]
    cx, cy = ox + (xc + 0.5) * res, oy + (yc + 0.5) * res
    for _ in range(200):
        pose = np.array([rng.uniform(-2, 5), rng.uniform(-1.5, 4.5), rng.uniform(-np.pi, np.pi)])
        r = rng.uniform(0.2, 3.0)
        explored = np.zeros((ny, nx), np.uint32)
        truth = np.zeros((ny, nx), np.uint8)
        L = np.zeros((ny, nx), np.float32)
        counts = np.zeros(N_COUNTS, np.int64)
        mark_seen(
            explored,
            truth,
            L,
            ox,
            oy,
            res,
            pose,
            np.array([r]),
            one_sonar,
            half,
            5.0,
            np.uint32(1),
            counts,
        )
        dist = np.hypot(cx - pose[0], cy - pose[1])
        off_axis = np.abs(np.angle(np.exp(1j * (np.arctan2(cy - pose[1], cx - pose[0]) - pose[2]))))
        radius = r - 0.1  # mark_seen stops 0.1 m short of the nearest surface
        inside = (dist < radius - 1e-9) & (off_axis < half - 1e-9)
        outside = (dist > radius + 1e-9) | (off_axis > half + 1e-9)
        marked = explored != 0
        assert np.all(marked[inside]) and not np.any(marked[outside])


def test_echo_arc_raises_exactly_the_band_cells():
    """An echo arc (`beam_model._echo_arc`: rows limited to the band's y extent, each row's
    two band segments) raises exactly the cells whose centres lie in the echo cone within
    the band of the reading, on cones of any heading, also where they leave the grid."""
    import numba

    from cogmap_env.metric.beam_model import BeamModel, _echo_arc

    @numba.njit
    def arc(L, ox, oy, res, sx, sy, sth, r, p):
        spans = np.zeros((4, 200), np.int64)
        tr = (np.zeros((0, 0), np.uint8), np.zeros((0, 0), np.uint32), np.zeros(4, np.int64), False)
        _echo_arc(L, ox, oy, res, sx, sy, sth, r, p, spans[0], spans[1], spans[2], spans[3], tr)

    rng = np.random.default_rng(3)
    ny, nx, res, ox, oy = 40, 50, 0.1, -1.0, -0.5
    yc, xc = np.mgrid[0:ny, 0:nx]
    cx, cy = ox + (xc + 0.5) * res, oy + (yc + 0.5) * res
    for _ in range(300):
        cone = rng.choice([np.deg2rad(30.0), 0.0, rng.uniform(0.01, 3.0)])
        model = BeamModel(echo_cone=cone, band=rng.uniform(0.05, 0.4))
        sx, sy = rng.uniform(-2, 5), rng.uniform(-1.5, 4.5)
        sth = rng.choice([0.0, np.pi / 2, np.pi, -np.pi / 2, rng.uniform(-np.pi, np.pi)])
        r = rng.uniform(0.2, 3.0)
        L = np.zeros((ny, nx), np.float32)
        arc(L, ox, oy, res, sx, sy, sth, r, model.params)
        dist = np.hypot(cx - sx, cy - sy)
        off_axis = np.abs(np.angle(np.exp(1j * (np.arctan2(cy - sy, cx - sx) - sth))))
        band = model.band
        half = max(cone / 2, 0.6 * res / max(r, res))  # a narrow cone still marks its axis
        inside = (np.abs(dist - r) < band - 1e-9) & (off_axis < half - 1e-9)
        outside = (np.abs(dist - r) > band + 1e-9) | (off_axis > half + 1e-9)
        raised = L > 0
        assert np.all(raised[inside]) and not np.any(raised[outside])


def test_mark_seen_bitsets_equal_the_per_cell_marking():
    """`beam_model._mark_seen` skipping rows by the robot's bitset (`seen_bitsets`) or by an
    AND over `explored` marks exactly what the plain per-cell loop marks (explored bits,
    first-seen cells, label counts), and keeps the bitsets equal to the explored bits, on
    random poses, sights, labels and robots (bit 31 shared past robot 31)."""
    import math

    import numba

    from cogmap_env.metric.beam_model import (
        EXPLORED_BITS,
        N_COUNTS,
        SEEN_FREE,
        _mark_seen,
        seen_bitsets,
    )
    from cogmap_env.metric.occupancy import (
        FREE_LOGODDS,
        _edges,
        _row_spans,
        _sector_rows,
        _sensor_pose,
        _wedge_lines,
    )
    from cogmap_env.robot import SONAR_POSES

    @numba.njit
    def reference(explored, truth, L, ox, oy, res, pose, sight, half, max_range, bit, counts):
        ny, nx = explored.shape
        lo, hi = np.empty(200, np.int64), np.empty(200, np.int64)
        c, s = math.cos(pose[2]), math.sin(pose[2])
        first = 0
        for k in range(SONAR_POSES.shape[0]):
            d = min(sight[k], max_range) - 0.1
            if not d > 0.0:
                continue
            sx, sy, sth = _sensor_pose(pose, c, s, SONAR_POSES[k])
            edges = _edges(sth, half)
            iy0, iy1 = _sector_rows(sy, edges, d, oy, res, ny)
            _row_spans(sx, sy, _wedge_lines(edges), d * d, iy0, iy1, oy, res, ox, 1.0 / res, nx,
                       lo, hi)  # fmt: skip
            for j in range(iy1 - iy0):
                for ix in range(lo[j], hi[j]):
                    e = explored[iy0 + j, ix]
                    if e & bit:
                        continue
                    if e == 0 and truth[iy0 + j, ix] == 0:
                        first += 1
                        if L[iy0 + j, ix] < FREE_LOGODDS:
                            counts[SEEN_FREE] += 1
                    explored[iy0 + j, ix] = e | bit
        return first

    rng = np.random.default_rng(11)
    ny, nx, res, ox, oy = 47, 139, 0.1, -0.3, 0.2
    half, max_range = np.deg2rad(15.0), 5.0
    n = 34
    truth = rng.integers(0, 4, (ny, nx)).astype(np.uint8)
    L = rng.normal(0.0, 1.0, (ny, nx)).astype(np.float32)
    want = np.zeros((ny, nx), np.uint32)
    got = np.zeros((ny, nx), np.uint32)
    plain = np.zeros((ny, nx), np.uint32)
    bits = seen_bitsets((ny, nx), n)
    assert bits.shape == (EXPLORED_BITS, ny, 3)
    counts = [np.zeros(N_COUNTS, np.int64) for _ in range(3)]
    lo, hi = np.empty(200, np.int64), np.empty(200, np.int64)
    empty = np.zeros((0, 0), np.uint64)
    for _ in range(300):
        i = int(rng.integers(n))
        b = min(i, EXPLORED_BITS - 1)
        bit = np.uint32(1 << b)
        pose = np.array([rng.uniform(-1, 14.5), rng.uniform(-0.5, 5.5), rng.uniform(-4, 4)])
        sight = rng.choice([0.05, 0.3, 1.2, 2.5, np.inf], 16)
        args = (truth, L, ox, oy, res, pose, sight)
        f0 = reference(want, *args, half, max_range, bit, counts[0])
        f1 = _mark_seen(got, *args, SONAR_POSES, half, max_range, bit, counts[1], lo, hi, bits[b])
        f2 = _mark_seen(plain, *args, SONAR_POSES, half, max_range, bit, counts[2], lo, hi, empty)
        assert f0 == f1 == f2
        np.testing.assert_array_equal(got, want)
        np.testing.assert_array_equal(plain, want)
        np.testing.assert_array_equal(counts[1], counts[0])
        np.testing.assert_array_equal(counts[2], counts[0])
    for b in range(EXPLORED_BITS):
        cells = np.unpackbits(bits[b].view(np.uint8), axis=1, bitorder="little")[:, :nx]
        np.testing.assert_array_equal(cells != 0, (want >> np.uint32(b)) & 1 != 0)
    assert want.any() and counts[0][SEEN_FREE] > 0
