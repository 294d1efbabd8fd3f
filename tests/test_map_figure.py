"""The merged-map figure (map_figure), the GIF's panel titles and counter, demo and eval files."""

from __future__ import annotations

import math

import numpy as np
from PIL import Image

import cogmap_env
from cogmap_env.agents import make_policy, run_episode
from cogmap_env.harness.cli import main
from cogmap_env.harness.evaluation import Scenario, run_evaluation
from cogmap_env.map_figure import (
    FIG_FALSE_FREE,
    FIG_FALSE_OCCUPIED,
    FIG_FREE,
    FIG_OCCUPIED,
    FIG_UNKNOWN,
    FIG_UNKNOWN_WALL,
    FIG_WALL_LINE,
    PATH_COLOURS,
    MapFigureParts,
    figure_layout,
    merged_map_figure,
)
from cogmap_env.rendering import BAND, Renderer, stamp_status, status_text
from cogmap_env.worlds.world import FREE, SOLID, World

WORLD = World.from_dict(
    {
        "bounds": [0, 0, 8, 6],
        "rectangles": [[3, 2, 4, 3]],
        "starts": [[1, 1, 0], [7, 1, math.pi / 2]],
    }
)
TRUTH = WORLD.raster(0.1)
METRICS = {"coverage": 0.5, "obstacle_recall": 0.75, "false_free": 0.125}


def parts(**kw) -> MapFigureParts:
    args = {
        "labels": np.full(TRUTH.labels.shape, -1, np.int8),
        "truth": TRUTH.labels,
        "origin": TRUTH.origin,
        "resolution": TRUTH.resolution,
        "segments": WORLD.segments,
    }
    args.update(kw)
    return MapFigureParts(**args)


def has(img: np.ndarray, colour: tuple[int, int, int]) -> np.ndarray:
    return np.all(img == np.array(colour, np.uint8), axis=-1)


def map_box(img: np.ndarray, lay) -> np.ndarray:
    t, left = lay.map_top, lay.map_left
    return img[t : t + lay.map_height, left : left + lay.map_width]


def test_size_layout_and_cell_colours() -> None:
    labels = np.full(TRUTH.labels.shape, -1, np.int8)
    labels[TRUTH.labels == FREE] = 0  # every free cell known free
    labels[15:25, 5:10] = 1  # a block of occupied cells on open floor: false occupied
    labels[22, 29] = 1  # occupied one cell from the solid rectangle (x 3-4 m): a wall face
    labels[22, 32] = 0  # a free label inside the solid rectangle: false free
    p = parts(labels=labels)
    lay = figure_layout(p, METRICS, scale=5, title="t")
    img = merged_map_figure(p, METRICS, scale=5, title="t")
    assert img.shape == (lay.height, lay.width, 3) and img.dtype == np.uint8
    assert (lay.map_width, lay.map_height) == (80 * 5, 60 * 5)
    box = map_box(img, lay)
    # north up: cell [iy, ix] is at rows (ny-1-iy)*s.., columns ix*s..
    assert np.all(box[(59 - 20) * 5 + 2, 7 * 5 + 2] == FIG_FALSE_OCCUPIED)
    assert np.all(box[(59 - 22) * 5 + 2, 29 * 5 + 2] == FIG_OCCUPIED)
    assert np.all(box[(59 - 22) * 5 + 2, 32 * 5 + 2] == FIG_FALSE_FREE)
    assert np.all(box[(59 - 25) * 5 + 2, 35 * 5 + 2] == FIG_UNKNOWN_WALL)  # unknown, solid
    assert np.all(box[(59 - 40) * 5 + 2, 60 * 5 + 2] == FIG_FREE)
    # twice the scale: twice the map
    lay2 = figure_layout(p, METRICS, scale=10, title="t")
    assert (lay2.map_width, lay2.map_height) == (800, 600)
    assert merged_map_figure(p, METRICS, scale=10).shape[1] == lay2.width


def test_true_walls_are_drawn_where_the_segments_are() -> None:
    p = parts()
    lay = figure_layout(p, scale=6)
    img = merged_map_figure(p, scale=6)
    wall = has(img, FIG_WALL_LINE)
    # midpoints of the rectangle's four edges and of the enclosing walls' inner faces
    for x, y in [(3.5, 2), (3.5, 3), (3, 2.5), (4, 2.5), (4, 0), (0, 3), (8, 3), (4, 6)]:
        u, v = np.round(lay.to_pixels(np.array([x, y]))).astype(int)
        assert wall[v - 1 : v + 2, u - 1 : u + 2].any(), (x, y)
    # none in the open floor, and without segments none inside the map at all
    u, v = np.round(lay.to_pixels(np.array([1.5, 4.5]))).astype(int)
    assert not wall[v - 3 : v + 4, u - 3 : u + 4].any()
    bare = merged_map_figure(parts(segments=np.zeros((0, 4))), scale=6)
    assert wall[lay.map_top : lay.map_top + lay.map_height].sum() > 300
    assert not has(map_box(bare, lay), FIG_WALL_LINE).any()
    # the unknown floor is grey, the unknown rectangle is the "truly solid" grey
    box = map_box(img, lay)
    assert has(box, FIG_UNKNOWN).sum() > has(box, FIG_UNKNOWN_WALL).sum() > 0


def test_paths_and_final_poses_and_legend() -> None:
    trail0 = np.column_stack([np.linspace(1, 6, 40), np.full(40, 4.5)])
    trail1 = np.column_stack([np.full(30, 7.0), np.linspace(1, 5, 30)])
    poses = np.array([[6.0, 4.5, 0.0], [7.0, 5.0, math.pi / 2]])
    p = parts(trails=[trail0, trail1], poses=poses, starts=WORLD.starts)
    lay = figure_layout(p, METRICS, scale=6)
    img = merged_map_figure(p, METRICS, scale=6)
    plain = merged_map_figure(parts(), METRICS, scale=6)
    box, plain_box = map_box(img, lay), map_box(plain, lay)
    assert np.count_nonzero(np.any(box != plain_box, axis=-1)) > 200
    for i, (x, y) in enumerate([(3.0, 4.5), (7.0, 3.0)]):  # a point on each path
        u, v = np.round(lay.to_pixels(np.array([x, y]))).astype(int)
        assert has(img, PATH_COLOURS[i])[v - 1 : v + 2, u - 1 : u + 2].any(), i
    for i, pose in enumerate(poses):  # final pose: the footprint filled in the robot's colour
        u, v = np.round(lay.to_pixels(pose[:2] + 0.1 * np.array([-1, -1]))).astype(int)
        assert has(img, PATH_COLOURS[i])[v - 2 : v + 3, u - 2 : u + 3].sum() >= 5, i
    # the legend (under the map) holds a swatch of every class and a line per robot
    legend = img[lay.legend_top :]
    for colour in (FIG_FREE, FIG_OCCUPIED, FIG_UNKNOWN, FIG_UNKNOWN_WALL, FIG_FALSE_FREE):
        assert has(legend, colour).sum() >= 100, colour
    for colour in (FIG_WALL_LINE, PATH_COLOURS[0], PATH_COLOURS[1]):
        assert has(legend, colour).sum() >= 20, colour
    labels = [text for _, text, _ in lay.legend]
    assert labels[:3] == ["free", "occupied", "unknown"] and "robot 1" in labels
    # the scale bar: 2 m of an 8 m map, a dark run of 2 / 0.1 * 6 = 120 px from the margin
    bottom = has(img[-(lay.line_height + 24) :], (20, 20, 20))
    bar = np.arange(14, 14 + 121)
    assert any(row[bar].all() and not row[bar[-1] + 1 : bar[-1] + 6].any() for row in bottom)
    # the title (text) changes with the metrics
    other = merged_map_figure(p, {**METRICS, "coverage": 0.9}, scale=6)
    assert other.shape == img.shape
    assert np.any(other[: lay.map_top] != img[: lay.map_top])
    assert np.array_equal(other[lay.map_top :], img[lay.map_top :])


def test_from_env_and_auto_scale() -> None:
    env = cogmap_env.parallel_env(world="paper_two_robots", n_robots=2, max_cycles=30)
    result = run_episode(env, make_policy("random"), seed=0)
    p = MapFigureParts.from_env(env)
    assert p.labels.shape == env.truth.labels.shape and len(p.trails) == 2
    assert np.array_equal(p.poses, env.robot_poses())
    img = merged_map_figure(env, result.metrics)
    lay = figure_layout(p, result.metrics)
    assert img.shape == (lay.height, lay.width, 3)
    assert 600 <= lay.map_width <= 760  # auto scale aims at about 720 px
    assert (p.truth == SOLID).any()


def test_renderer_titles_and_status_counter() -> None:
    renderer = Renderer(WORLD)
    a = renderer.frame(WORLD.starts)
    assert a.shape == (600, 800, 3)
    title_band = a[:BAND]
    assert (title_band > 200).all(axis=-1).sum() > 100  # light text on both panels
    assert (title_band[:, :400] > 200).any() and (title_band[:, 400:] > 200).any()
    stamped = stamp_status(a, status_text(120, 3000, {"coverage": 0.42, "false_free": 0.01}))
    assert np.array_equal(stamped[:-BAND], a[:-BAND])
    assert np.any(stamped[-BAND:] != a[-BAND:])
    assert status_text(5, 30, {"coverage": 0.25}) == "step 5 / 30   coverage 0.25"
    small = Renderer(WORLD, size=(160, 120)).frame(WORLD.starts)
    assert np.array_equal(stamp_status(small, "x"), small)  # no band on tiny frames


def test_recorded_frames_carry_the_counter() -> None:
    env = cogmap_env.parallel_env(
        world="paper_single", n_robots=1, max_cycles=20, render_mode="rgb_array"
    )
    result = run_episode(env, make_policy("random"), seed=1, record=True, record_every=10)
    assert len(result.frames) == 3
    first, last = result.frames[0], result.frames[-1]
    assert np.any(first[-BAND:] != last[-BAND:])  # "step 0" against "step 20 / 20 ..."


def test_demo_writes_the_figure_and_the_raw_map(tmp_path) -> None:
    main(["demo", "--steps", "20", "--frame-every", "10", "--out", str(tmp_path)])
    fig = np.asarray(Image.open(tmp_path / "merged_map.png").convert("RGB"))
    raw = np.asarray(Image.open(tmp_path / "merged_map_raw.png"))
    truth = cogmap_env.load_world("paper_two_robots").raster(0.1)
    assert raw.shape == truth.labels.shape and raw.dtype == np.uint8
    assert set(np.unique(raw).tolist()) <= {0, 127, 255}
    assert fig.shape[0] > raw.shape[0] and fig.shape[1] > raw.shape[1]
    assert has(fig, FIG_WALL_LINE).sum() > 100 and has(fig, PATH_COLOURS[1]).sum() > 10
    gif = Image.open(tmp_path / "episode.gif")
    assert gif.n_frames == 3
    assert (tmp_path / "metrics.json").stat().st_size > 0


def test_eval_writes_the_figure_and_the_raw_map(tmp_path) -> None:
    report = run_evaluation(
        ["random"],
        episodes=1,
        max_cycles=20,
        workers=1,
        out_dir=tmp_path,
        progress=False,
        scenarios=[Scenario("paper_single", 1)],
    )
    names = {p.name for p in report.files}
    assert {"merged_map_random.png", "merged_map_random_raw.png"} <= names
    raw = np.asarray(Image.open(tmp_path / "merged_map_random_raw.png"))
    assert raw.shape == cogmap_env.load_world("paper_single").raster(0.1).labels.shape
    fig = np.asarray(Image.open(tmp_path / "merged_map_random.png").convert("RGB"))
    assert fig.shape[1] > raw.shape[1] and has(fig, FIG_WALL_LINE).any()
