"""Renderer frames, the human window and recording helpers."""

from __future__ import annotations

import math

import numpy as np
from PIL import Image

from cogmap_env.metric.beam_model import BeamModel
from cogmap_env.metric.mapper import MetricMapper
from cogmap_env.recording import map_image, save_gif, save_map_png
from cogmap_env.rendering import HumanWindow, Renderer
from cogmap_env.sim.sonar import SONAR_PRESETS, SonarRing
from cogmap_env.worlds.world import World

WORLD = World.from_dict(
    {
        "bounds": [0, 0, 8, 6],
        "rectangles": [[3, 2, 4, 3]],
        "polygons": [[[6, 4], [7, 4], [6.5, 5]]],
        "starts": [[1, 1, 0], [7, 1, math.pi / 2]],
    }
)


def mapped_state() -> tuple[np.ndarray, np.ndarray, MetricMapper]:
    poses = WORLD.starts.copy()
    ranges = SonarRing(WORLD.segments, SONAR_PRESETS["ideal"]).echoes(poses)
    ranges = np.minimum(ranges, 5.0)
    # every scan integrated (no motion gate): the robots stand still here
    mapper = MetricMapper(2, WORLD.raster(0.1), BeamModel(gate_linear=0.0, gate_angular=0.0))
    mapper.reset(poses)
    for _ in range(3):  # one scan labels nothing free; three label the beams
        mapper.update(np.zeros((2, 3)), ranges, poses)
    return poses, ranges, mapper


def test_frame_shape_and_change_when_a_robot_moves() -> None:
    renderer = Renderer(WORLD)
    poses, ranges, mapper = mapped_state()
    trails = [poses[:1, :2], poses[1:, :2]]
    a = renderer.frame(poses, ranges, trails, mapper.merged_map(), mapper.estimated_world_poses)
    assert a.shape == (600, 800, 3) and a.dtype == np.uint8
    moved = poses.copy()
    moved[0, 0] += 0.5
    b = renderer.frame(moved, ranges, trails, mapper.merged_map(), mapper.estimated_world_poses)
    assert np.count_nonzero(np.any(a != b, axis=2)) > 100
    # right panel shows the map: free (white) and unknown (grey) cells
    right = a[:, 400:]
    assert np.any(np.all(right == 255, axis=2)) and np.any(np.all(right == 150, axis=2))
    # minimal call and another size
    c = Renderer(WORLD, size=(400, 200)).frame(poses)
    assert c.shape == (200, 400, 3)


def test_human_window_with_dummy_driver(monkeypatch) -> None:
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    poses, ranges, _ = mapped_state()
    frame = Renderer(WORLD, size=(320, 240)).frame(poses, ranges)
    window = HumanWindow((320, 240))
    window.show(frame)
    window.close()
    renderer = Renderer(WORLD, size=(320, 240), mode="human")
    assert renderer.frame(poses, ranges).shape == (240, 320, 3)
    renderer.close()


def test_recording(tmp_path) -> None:
    poses, ranges, mapper = mapped_state()
    renderer = Renderer(WORLD, size=(160, 120))
    frames = [renderer.frame(poses + [0.1 * k, 0, 0], ranges) for k in range(3)]
    gif = save_gif(frames, tmp_path / "run.gif", fps=5)
    assert Image.open(gif).n_frames == 3
    png = save_map_png(mapper.merged_map(), tmp_path / "map.png")
    img = np.asarray(Image.open(png))
    assert img.shape == mapper.merged_map().shape
    assert np.array_equal(img, map_image(mapper.merged_map()))
    assert set(np.unique(img)) <= {0, 127, 255} and 255 in img
