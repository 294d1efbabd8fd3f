"""Image maps: ROS map_server and bitmap loading, export round trip, bundled maps, errors."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml
from PIL import Image
from scipy import ndimage

from cogmap_env.worlds.bundled import BUNDLED, MAPS_DIR, load_bundled
from cogmap_env.worlds.catalog import describe_worlds, load_world, worlds_command
from cogmap_env.worlds.generators import generate
from cogmap_env.worlds.map_server import merge_rectangles, read_map_server
from cogmap_env.worlds.world import FREE, SOLID, World, WorldError


def write_map(tmp_path, pixels, name="map", suffix=".pgm", **meta):
    """Write a map_server map from grey pixels [row, col] (row 0 at the top)."""
    image = tmp_path / f"{name}{suffix}"
    Image.fromarray(np.asarray(pixels, dtype=np.uint8)).save(image)
    data = {
        "image": image.name,
        "resolution": 0.05,
        "origin": [0.0, 0.0, 0.0],
        "negate": 0,
        "occupied_thresh": 0.65,
        "free_thresh": 0.196,
        **meta,
    }
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def room_pixels(n=80, wall=1):
    """A free square room of n x n pixels with a `wall`-pixel frame and a 1-pixel partition."""
    px = np.full((n, n), 254, np.uint8)
    px[:wall], px[-wall:], px[:, :wall], px[:, -wall:] = 0, 0, 0, 0
    px[10 : n - 10, n // 2] = 0  # thin partition, 1 pixel
    return px


# ---------------------------------------------------------------------- map_server loader
def test_loads_a_map_server_map_with_merged_rectangles(tmp_path):
    px = room_pixels()
    px[5:8, 5:8] = 205  # unknown: solid
    world = load_world(str(write_map(tmp_path, px, origin=[-1.0, 2.0, 0.0])))
    assert world.bounds == pytest.approx((-1.0, 2.0, 3.0, 6.0))
    assert len(world.rectangles) < 20  # merged, not one per pixel
    assert world.solid_at(-1.0 + 6.5 * 0.05, 6.0 - 6.5 * 0.05)  # unknown block (top left)
    # the 1-pixel partition is thickened to at least 0.1 m and stays in the raster
    x = -1.0 + 40 * 0.05
    assert world.solid_at(x + 0.025, 4.0) and world.solid_at(x + 0.075, 4.0)
    truth = world.raster(0.1)
    assert np.all(truth.labels[5:-5, int((x + 0.05 - -1.0) / 0.1)] == SOLID)
    assert len(world.starts) == 4
    assert not np.any(truth.labels == 2)  # both halves reachable around the partition ends


def test_negate_modes_png_alpha_and_yaw(tmp_path):
    px = room_pixels()
    base = load_world(str(write_map(tmp_path, px, "a")))
    neg = load_world(str(write_map(tmp_path, 255 - px, "b", negate=1)))
    np.testing.assert_array_equal(base.raster().labels, neg.raster().labels)
    scale = load_world(str(write_map(tmp_path, px, "c", suffix=".png", mode="scale")))
    np.testing.assert_array_equal(base.raster().labels, scale.raster().labels)
    raw = np.where(px == 0, 100, 0).astype(np.uint8)
    raw_world = load_world(str(write_map(tmp_path, raw, "d", mode="raw")))
    np.testing.assert_array_equal(base.raster().labels, raw_world.raster().labels)
    rgba = np.stack([px, px, px, np.full_like(px, 255)], axis=-1)
    rgba[30:40, 10:20, 3] = 0  # transparent: unknown, solid
    alpha_world = load_world(str(write_map(tmp_path, rgba, "e", suffix=".png")))
    assert alpha_world.solid_at(0.05 * 15, 4.0 - 0.05 * 35)
    # a quarter turn about the origin: the image's lower-left corner stays at the origin
    px2 = np.full((40, 80), 254, np.uint8)
    px2[-10:, :10] = 0  # block at the image's lower left
    turned = read_map_server(write_map(tmp_path, px2, "f", origin=[1.0, 1.0, math.pi / 2]))
    assert turned.bounds == pytest.approx((1.0 - 2.0, 1.0, 1.0, 1.0 + 4.0))
    assert turned.solid_at(0.9, 1.1) and not turned.solid_at(0.9, 4.9)
    with pytest.warns(UserWarning, match="yaw"):
        read_map_server(write_map(tmp_path, px2, "g", origin=[0, 0, 0.3]))


def test_bitmap_loader_resolution_and_size(tmp_path):
    px = room_pixels(60, wall=2)
    path = tmp_path / "plan.png"
    Image.fromarray(px).save(path)
    a = World.from_bitmap(path, resolution=0.05)
    b = World.from_bitmap(path, size=(6.0, 3.0))
    assert a.bounds == pytest.approx((0, 0, 3, 3)) and b.bounds == pytest.approx((0, 0, 6, 3))
    assert a.solid_at(0.02, 1.5) and not a.solid_at(0.5, 1.5)
    assert b.solid_at(3.02, 1.5) and not b.solid_at(1.0, 1.5)
    assert load_world(str(write_map(tmp_path, px))).raster().labels.shape == a.raster().labels.shape


def test_merge_rectangles_covers_exactly():
    rng = np.random.default_rng(0)
    seeds = rng.random((120, 90)) < 0.02
    mask = ndimage.binary_dilation(seeds, np.ones((3, 3), bool), iterations=2)
    rects = merge_rectangles(mask)
    cover = np.zeros(mask.shape, int)
    for x0, y0, x1, y1 in rects:
        cover[y0:y1, x0:x1] += 1
    np.testing.assert_array_equal(cover, mask.astype(int))  # union exact, no overlaps
    assert len(rects) < mask.sum() / 4


# ---------------------------------------------------------------------- export
@pytest.mark.parametrize("name", ["paper_two_robots", "generated:rooms", "generated:maze"])
def test_export_round_trip(tmp_path, name):
    world = load_world(name, seed=2)
    path = world.to_map_server(tmp_path / "out" / "m.yaml")
    assert (tmp_path / "out" / "m.pgm").exists()
    again = World.from_map_server(path, starts=world.starts)
    assert again.bounds == pytest.approx(world.bounds)
    np.testing.assert_array_equal(again.raster(0.1).labels, world.raster(0.1).labels)
    assert len(again.rectangles) <= 3 * len(world.rectangles) + 4
    twice = World.from_map_server(again.to_map_server(tmp_path / "m2.yaml"), starts=world.starts)
    np.testing.assert_array_equal(twice.rectangles, again.rectangles)


# ---------------------------------------------------------------------- bundled maps
@pytest.mark.parametrize("name", sorted(BUNDLED))
def test_bundled_map_loads_with_free_area_and_starts(name):
    world = load_world(name)
    assert world is load_bundled(name)  # cached
    meta = yaml.safe_load((MAPS_DIR / BUNDLED[name][0]).read_text())
    grey = np.asarray(Image.open((MAPS_DIR / BUNDLED[name][0]).parent / meta["image"]), float)
    free = (255 - grey) / 255 < meta["free_thresh"]
    labels, _ = ndimage.label(free)
    sizes = np.bincount(labels.ravel())[1:]
    main_free = sizes.max() * meta["resolution"] ** 2  # the robots' region, before thickening
    area = world.raster(0.1).free_area
    assert abs(area - main_free) <= 0.05 * main_free, (area, main_free)
    assert len(world.rectangles) < 0.02 * grey.size
    assert world.starts.shape == (4, 3)
    truth = world.raster(0.1)
    for pose in world.starts:
        world.check_pose(pose, clearance=0.2)
        assert truth.labels[truth.cell_of(pose[0], pose[1])[::-1]] == FREE
    # the raster painting agrees with the exact point test at the cell centres
    iy, ix = np.nonzero(np.ones(truth.labels.shape, bool)[::7, ::7])
    iy, ix = iy * 7, ix * 7
    cx = truth.origin[0] + (ix + 0.5) * 0.1
    cy = truth.origin[1] + (iy + 0.5) * 0.1
    np.testing.assert_array_equal(truth.labels[iy, ix] == SOLID, world.solid_at(cx, cy))


def test_bundled_licences_travel_with_the_maps():
    assert (MAPS_DIR / "README.md").exists()
    licences = {p.name for p in (MAPS_DIR / "LICENSES").iterdir()}
    assert {"nav2_LICENSE.txt", "aws_bookstore_LICENSE.txt"} <= licences


def test_largest_map_loads_into_few_rectangles():
    world = read_map_server(MAPS_DIR / BUNDLED["nav2_warehouse"][0])
    assert len(world.rectangles) < 2000


def test_describe_and_command(capsys):
    rows = describe_worlds(["paper_single", "generated:maze"])
    assert rows[0]["name"] == "paper_single" and rows[0]["rectangles"] == 3
    assert rows[1]["free_area"] > 0 and 4 < rows[1]["segments"] <= 4 + 4 * rows[1]["rectangles"]
    assert worlds_command(["paper_single", "aws_small_house"]) == 0
    out = capsys.readouterr().out
    assert "aws_small_house" in out and "free m2" in out
    assert worlds_command(["nowhere"]) == 2


# ---------------------------------------------------------------------- bad input
def test_bad_input_raises_world_error_naming_file_and_reason(tmp_path):
    px = room_pixels()
    good = write_map(tmp_path, px)
    cases = {}
    (tmp_path / "nomap.yaml").write_text("image: missing.pgm\nresolution: 0.05\n")
    cases["nomap.yaml"] = "not found"
    (tmp_path / "garbage.pgm").write_bytes(b"this is not an image")
    (tmp_path / "garbage.yaml").write_text("image: garbage.pgm\nresolution: 0.05\n")
    cases["garbage.pgm"] = "cannot read"
    data = (tmp_path / "map.pgm").read_bytes()
    (tmp_path / "cut.pgm").write_bytes(data[: len(data) // 2])
    (tmp_path / "cut.yaml").write_text("image: cut.pgm\nresolution: 0.05\n")
    cases["cut.pgm"] = "cannot read"
    for i, res in enumerate(["0", "-0.05", "abc"]):
        (tmp_path / f"res{i}.yaml").write_text(f"image: map.pgm\nresolution: {res}\n")
        cases[f"res{i}.yaml"] = "resolution"
    (tmp_path / "list.yaml").write_text("- image: map.pgm\n")
    cases["list.yaml"] = "mapping"
    (tmp_path / "noimage.yaml").write_text("resolution: 0.05\n")
    cases["noimage.yaml"] = "image"
    write_map(tmp_path, np.zeros((40, 40)), "black")
    cases["black.yaml"] = "no free space"
    write_map(tmp_path, px, "badmode", mode="fancy")
    cases["badmode.yaml"] = "mode"
    for yaml_name, reason in cases.items():
        stem = yaml_name.split(".")[0]
        with pytest.raises(WorldError, match=reason) as info:
            read_map_server(tmp_path / f"{stem}.yaml")
        assert stem in str(info.value)
    with pytest.raises(WorldError, match="inside a wall"):
        read_map_server(good, starts=[[0.01, 0.01, 0.0]])
    with pytest.raises(WorldError, match="not found"):
        read_map_server(tmp_path / "absent.yaml")
    with pytest.raises(WorldError, match="exactly one"):
        World.from_bitmap(tmp_path / "map.pgm", resolution=0.05, size=(4, 4))
    with pytest.raises(WorldError, match="positive"):
        World.from_bitmap(tmp_path / "map.pgm", resolution=0.0)
    with pytest.raises(WorldError, match="positive"):
        generate("rooms", seed=0).to_map_server(tmp_path / "x.yaml", resolution=-1)
