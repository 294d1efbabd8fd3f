"""The local-grid sensor network: shipped and loaded without pickles, the paper agent's and
CognitiveMap's default, and right on real Pioneer sonar (the wall ahead, no-echo readings,
nothing claimed behind the wall)."""

from __future__ import annotations

from importlib import resources

import numpy as np
import pytest

import cogmap_env
from cogmap_env.agents import make_policy
from cogmap_env.agents.paper import PaperAgent, PaperConfig
from cogmap_env.harness.sensor_data import HIDDEN, sight_lines, visible_targets
from cogmap_env.mapping import CognitiveMap, LocalGrid
from cogmap_env.mapping.sensor_models import nearest_cone_cell_model as cone_model
from cogmap_env.mapping.sensor_models import sensor_inputs
from cogmap_env.mapping.sensor_network import (
    GRID_NO_ECHO,
    SensorNetwork,
    load_default,
    load_grid_network,
)
from cogmap_env.observation import SONAR
from cogmap_env.robot import SONAR_MAX_RANGE


def test_grid_network_loads_without_pickle():
    ref = resources.files("cogmap_env") / "data" / "grid_sensor_network.npz"
    with resources.as_file(ref) as path, np.load(path, allow_pickle=False) as z:
        assert set(z.files) == {"w1", "b1", "w2", "b2", "low", "high", "no_echo", "gain"}
        assert all(z[k].dtype == np.float64 for k in z.files)
        w1 = z["w1"]
    net = load_grid_network()
    assert np.array_equal(net.w1, w1) and w1.shape[1] == 4
    assert net.no_echo == GRID_NO_ECHO and 0.0 < net.gain <= 1.0
    assert load_default().no_echo is None and load_default().gain == 1.0  # older file


def test_compiled_pass_matches_the_numpy_network(tmp_path):
    rng = np.random.default_rng(0)
    x = np.column_stack(
        [rng.uniform(0.1, 5, 2000), rng.uniform(0.1, 5, 2000), rng.uniform(-0.8, 0.8, 2000),
         rng.uniform(0, 0.8, 2000)]
    )  # fmt: skip
    x[:300, 0] = SONAR_MAX_RANGE
    for net in (load_grid_network(), load_default()):
        assert np.abs(net(*x.T) - net.predict(x)).max() < 1e-4
        p = net.predict(x)
        assert np.allclose(net.log_odds(x), np.log(p / (1 - p)), atol=1e-3)
    net = load_grid_network()
    net.save(tmp_path / "n.npz")
    again = SensorNetwork.load(tmp_path / "n.npz")
    assert again.gain == net.gain and again.no_echo == net.no_echo


@pytest.fixture(scope="module")
def facing_wall():
    """The real Pioneer scan of a robot 0.4 m from paper_single's east wall (x = 8 m),
    facing it; exact odometry."""
    env = cogmap_env.parallel_env(world="paper_single", n_robots=1, odometry="none")
    obs, _ = env.reset(seed=0, options={"start_poses": [[7.6, 3.0, 0.0]]})
    ranges = np.asarray(obs["robot_0"][SONAR], np.float64)
    env.close()
    return ranges


def _p(net, ranges, x, y):
    return float(net(*sensor_inputs(ranges, np.array([[x, y]])).T)[0])


def test_network_on_a_real_scan_of_a_wall(facing_wall):
    ranges = facing_wall
    net = load_grid_network()
    net.gain = 1.0  # one reading's probabilities
    assert ranges[3] < 0.5 and ranges[4] < 0.5  # the front pair sees the wall
    assert _p(net, ranges, 0.25, 0.05) < 0.1  # between the robot and the wall: free
    assert _p(net, ranges, 0.45, 0.05) > 0.8  # the cell at the wall's face (8.0-8.1 m)
    for x in (0.55, 0.65):  # behind the face, inside the wall: the reading says nothing
        assert abs(_p(net, ranges, x, 0.05) - 0.5) < 0.15
        assert _p(load_default(), ranges, x, 0.05) > 0.9  # the first network: "solid"


def test_no_echo_is_weaker_free_evidence_than_a_far_echo(facing_wall):
    net = load_grid_network()
    far = np.full(16, 2.0)
    none = np.full(16, SONAR_MAX_RANGE)
    for x, y in ((0.5, 0.05), (0.3, 0.45)):
        assert _p(net, far, x, y) < _p(net, none, x, y) < 0.5
    old = load_default()  # codes no echo as a far echo
    assert _p(old, far, 0.5, 0.05) == pytest.approx(_p(old, none, 0.5, 0.05))


def test_line_of_sight_targets():
    env = cogmap_env.parallel_env(world="paper_single", n_robots=1, odometry="none")
    env.reset(seed=0)
    world = env.unwrapped.world
    env.close()
    cells = np.array([[0.25, 0.05], [0.45, 0.05], [0.65, 0.05]])
    pose = np.array([7.6, 3.0, 0.0])
    solid = world.solid_at(7.6 + cells[:, 0], 3.0 + cells[:, 1])
    assert solid.tolist() == [False, True, True]
    t = visible_targets(world, pose, solid, sight_lines(cells))
    assert t.tolist() == [0.0, 1.0, HIDDEN]  # free, the face, hidden behind it
    no_echo = np.full(3, SONAR_MAX_RANGE)
    assert visible_targets(world, pose, solid, sight_lines(cells), no_echo).tolist() == [
        0.0,
        HIDDEN,
        HIDDEN,
    ]


def test_cone_model_is_the_default_and_the_network_selectable():
    assert PaperConfig().sensor_model == "cone"
    assert CognitiveMap().grid.sensor_model is cone_model
    assert isinstance(CognitiveMap(sensor_model="network").grid.sensor_model, SensorNetwork)
    env = cogmap_env.parallel_env(world="paper_single", n_robots=2, max_cycles=20)
    for spec, kind in (("paper", type(cone_model)), ("paper?sensor_model=network", SensorNetwork)):
        team = make_policy(spec)
        obs, infos = env.reset(seed=0)
        team.reset(0)
        team.act(obs, infos)
        assert all(isinstance(m.grid.sensor_model, kind) for m in team.maps().values())
    env.close()
    with pytest.raises(ValueError, match="sensor_model"):
        PaperAgent(PaperConfig(sensor_model="junk"))
    with pytest.raises(ValueError, match="junk"):
        CognitiveMap(sensor_model="junk")


def _grid_precision(sensor_model: str) -> tuple[float, float, int, int]:
    """Paper agent, exact odometry, 300 steps on paper_single: the share of its local grids'
    cells above P 0.95 that lie within a cell of something solid, the share of those below
    P 0.15 whose centre is free, and both counts (summed over the steps)."""
    env = cogmap_env.parallel_env(world="paper_single", n_robots=1, odometry="none", max_cycles=300)
    team = PaperAgent(PaperConfig(sensor_model=sensor_model))
    obs, infos = env.reset(seed=0)
    team.reset(0)
    start = env.unwrapped.start_poses[0]
    world = env.unwrapped.world
    occ_ok, free_ok = [], []
    while env.agents:
        obs, _, _, _, infos = env.step(team.act(obs, infos))
        grid: LocalGrid = team.maps()["robot_0"].grid
        c, s = np.cos(start[2]), np.sin(start[2])
        xy = grid.cells_world()
        wx, wy = start[0] + c * xy[:, 0] - s * xy[:, 1], start[1] + s * xy[:, 0] + c * xy[:, 1]
        near = np.zeros(len(wx), bool)
        for dx, dy in ((0, 0), (0.1, 0), (-0.1, 0), (0, 0.1), (0, -0.1)):
            near |= world.solid_at(wx + dx, wy + dy)
        p = grid.probabilities().ravel()
        occ_ok.extend(near[p > 0.95])
        free_ok.extend(~world.solid_at(wx, wy)[p < 0.15])
    env.close()
    return float(np.mean(occ_ok)), float(np.mean(free_ok)), len(occ_ok), len(free_ok)


def test_local_grid_with_the_network_maps_walls_and_floor_better_than_the_cone():
    """On real Pioneer episodes the network's confident cells are right more often than the
    cone model's (measured: 0.98 / 0.97 against 0.97 / 0.94)."""
    occ, free, n_occ, n_free = _grid_precision("network")
    cone_occ, cone_free, _, _ = _grid_precision("cone")
    assert n_occ > 500 and n_free > 5000
    assert occ > 0.95 and free > 0.95
    assert occ >= cone_occ and free > cone_free
