"""CognitiveMap end to end: a robot loops around a 2 x 2 m box with ideal sonar."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import networkx as nx
import numpy as np
import pytest

from cogmap_env.mapping import CognitiveMap
from cogmap_env.mapping.line_fitting import wrap_quarter
from cogmap_env.mapping.partitions import OBSTACLE
from tests.mapping.test_mapping_sonar_sim import (
    box_loop,
    ideal_sonar,
    points_to_frame,
    to_frame,
)

BOX = (1.0, 2.0, 3.0, 4.0)


def _run(heading0: float):
    poses = box_loop(BOX, clearance=0.6, heading0=heading0, laps=1.4)
    odom = to_frame(poses, poses[0])  # ideal odometry, starting at (0, 0, 0)
    # the cone model: the line / corner pipeline under an idealised sonar the network (trained
    # on the Pioneer sonar, cells whose centre is solid: faces 5 cm deep) never saw
    cmap = CognitiveMap(sensor_model="cone")
    for pose, o in zip(poses, odom):
        cmap.update(ideal_sonar(pose, np.array([BOX])), o)
    x0, y0, x1, y1 = BOX
    truth = points_to_frame(np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]]), poses[0])
    return cmap, truth, poses[0]


@pytest.fixture(scope="module", params=[0.0, np.deg2rad(35.0)], ids=["aligned", "rotated"])
def looped(request):
    return _run(request.param)


def test_box_corners_found_to_10cm(looped):
    cmap, truth, start = looped
    g = cmap.corner_graph()
    pos = np.array([g.nodes[n]["pos"] for n in sorted(g.nodes)])
    assert len(pos) == 4
    err = np.linalg.norm(pos[:, None, :] - truth[None, :, :], axis=2)
    assert np.all(err.min(axis=0) < 0.10) and np.all(err.min(axis=1) < 0.10)
    assert {d["kind"] for _, d in g.nodes(data=True)} == {"convex"}
    assert len({d["obstacle"] for _, d in g.nodes(data=True)}) == 1
    assert g.number_of_edges() == 4
    assert np.allclose([d["length"] for *_, d in g.edges(data=True)], 2.0, atol=0.1)
    assert abs(np.rad2deg(wrap_quarter(g.graph["theta"] + start[2]))) < 1.0


def test_partitions_and_topology(looped, tmp_path):
    cmap, truth, _ = looped
    parts = cmap.partitions
    obst = [p for p in parts.parts.values() if p.kind == OBSTACLE]
    assert len(obst) == 1 and abs(obst[0].area - 4.0) < 0.4
    topo = cmap.topological_graph()
    free = [n for n, k in topo.nodes(data="kind") if k != OBSTACLE]
    assert nx.is_connected(topo.subgraph(free))
    assert any(t for *_, t in topo.edges(data="transition")), "robot crossings remembered"
    cmap.to_graphml(tmp_path / "corners.graphml")
    back = nx.read_graphml(tmp_path / "corners.graphml")
    assert back.number_of_nodes() == 4 and "theta" in back.graph
    fig, ax = plt.subplots()
    cmap.draw(ax)
    plt.close(fig)


def test_update_uses_only_observations():
    cmap = CognitiveMap()
    cmap.update(np.full(16, 5.0), np.zeros(3))  # open space: nothing occupied
    assert cmap.corner_graph().number_of_nodes() == 0
    assert cmap.edges.points()[0].shape == (0, 2)
