"""Property-based fuzzing of every input a user gives (issue 22): each generated case is
either accepted and valid (finite observations in their bounds, worlds Pymunk builds, starts
clear of walls) or refused with the project's own ValueError naming the bad field.

Categories: actions, reset options, env options, world dicts, world files, map_server files,
bitmaps, policy specs/files (here) and memory-heavy inputs (tests/fuzz_memory.py, run in a
subprocess under an address-space limit). Set COGMAP_FUZZ_REPORT=path to get the counts
per category as JSON lines. Examples are derandomised: CI runs the same cases every time.
"""

from __future__ import annotations

import io
import json
import math
import os
import resource
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from PIL import Image

import cogmap_env
from cogmap_env import World
from cogmap_env.sim.physics import Physics
from cogmap_env.worlds.map_server import read_map_server
from cogmap_env.worlds.world import POSE_CLEARANCE, POSE_SEPARATION

sys.path.insert(0, str(Path(__file__).parent))
import fuzz_support
from fuzz_support import classify

HERE = Path(__file__).parent


def fuzz(n: int):
    return settings(
        max_examples=n,
        deadline=None,
        derandomize=True,
        database=None,
        suppress_health_check=list(HealthCheck),
    )


@pytest.fixture(scope="module", autouse=True)
def _report():
    yield
    fuzz_support.write_report(os.environ.get("COGMAP_FUZZ_REPORT"))
    print("\nfuzz outcomes:", json.dumps(fuzz_support.summary()))


# ---------------------------------------------------------------------- strategies
def _mostly(valid: st.SearchStrategy, bad: st.SearchStrategy, share: float = 0.75):
    """`valid` with probability `share`, else `bad` (st.one_of would weigh every branch of
    a nested one_of alike, so junk would drown the valid cases)."""
    n = round(share * 8)
    return st.sampled_from([True] * n + [False] * (8 - n)).flatmap(lambda ok: valid if ok else bad)


finite = st.floats(-1e3, 1e3, allow_nan=False)
any_float = st.one_of(
    finite,
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 1e-12, 1e300, -1e300]),
)
junk = st.one_of(
    st.none(),
    st.booleans(),
    st.text(max_size=8),
    st.integers(-(10**30), 10**30),
    any_float,
    st.complex_numbers(max_magnitude=10),
    st.lists(st.integers(-3, 3), max_size=3),
    st.dictionaries(st.text(max_size=3), st.integers(), max_size=2),
)
number = st.one_of(finite, any_float, st.integers(-(10**20), 10**20), junk)


def np_arrays() -> st.SearchStrategy:
    dtypes = ["float32", "float64", "int64", "uint8", "bool", "complex128", "<U4", "datetime64[D]"]

    def build(dtype: str, shape: tuple, seed: int) -> np.ndarray:
        rng = np.random.default_rng(seed)
        values = rng.uniform(-2, 2, shape)
        if dtype.startswith("datetime"):
            return np.array(rng.integers(0, 10**4, shape), dtype=dtype)
        if dtype == "<U4":
            return values.round(2).astype(str)
        return values.astype(dtype)

    return st.builds(
        build,
        st.sampled_from(dtypes),
        st.sampled_from([(2,), (1,), (3,), (2, 1), ()]),
        st.integers(0, 1000),
    )


# ---------------------------------------------------------------------- actions
ACTION_ENV = {}


def _action_env():
    if not ACTION_ENV:
        env = cogmap_env.parallel_env(n_robots=2, max_cycles=10_000)
        env.reset(seed=0)
        ACTION_ENV["env"] = env
    return ACTION_ENV["env"]


action_values = st.one_of(
    st.lists(st.floats(-2, 2), min_size=2, max_size=2),
    st.tuples(st.integers(-2, 2), st.floats(-1, 1)),
    st.lists(st.one_of(any_float, st.integers(-5, 5)), min_size=2, max_size=2),
    st.lists(number, max_size=3),
    st.tuples(st.text(max_size=5), st.text(max_size=5)),
    np_arrays(),
    junk,
)


@fuzz(300)
@given(action=action_values)
def test_fuzz_actions(action):
    env = _action_env()
    ok, out = classify(
        "actions", lambda: env.step({"robot_0": action, "robot_1": [0.0, 0.0]}), ["robot_0"]
    )
    if ok:
        obs = out[0]["robot_0"]
        space = env.observation_space("robot_0")
        assert np.all(np.isfinite(obs)) and space.contains(obs)
        assert all(math.isfinite(r) for r in out[1].values())


# ---------------------------------------------------------------------- reset options
RESET_ENV = {}
pose = st.lists(st.one_of(st.floats(0, 12), any_float, junk), min_size=3, max_size=3)
near_good = st.tuples(st.floats(-0.6, 0.6), st.floats(-0.6, 0.6), st.floats(-3, 3)).map(
    lambda d: [[1.0 + d[0], 1.0 + d[1], d[2]], [11.0 - d[0], 7.0 - d[1], -d[2]]]
)
options = st.one_of(
    st.none(),
    st.fixed_dictionaries({"start_poses": near_good}),
    st.fixed_dictionaries({"start_poses": near_good}),
    st.fixed_dictionaries({"start_poses": st.lists(pose, min_size=0, max_size=3)}),
    st.fixed_dictionaries(
        {
            "start_poses": st.lists(
                st.tuples(st.floats(0.2, 11.8), st.floats(0.2, 7.8), finite), min_size=2, max_size=2
            )
        }
    ),
    st.fixed_dictionaries({"start_poses": junk}),
    st.lists(st.integers(), max_size=3),
    st.text(max_size=5),
)
seeds = st.one_of(
    st.none(), st.integers(-5, 2**70), st.floats(-2, 2), st.text(max_size=3), st.booleans()
)


@fuzz(150)
@given(seed=seeds, opts=options)
def test_fuzz_reset_options(seed, opts):
    if "env" not in RESET_ENV:
        RESET_ENV["env"] = cogmap_env.parallel_env(n_robots=2, max_cycles=20)
    env = RESET_ENV["env"]
    ok, out = classify(
        "reset options",
        lambda: env.reset(seed=seed, options=opts),
        ["seed", "options", "start_poses"],
    )
    if ok:
        poses = env.robot_poses()
        for i, p in enumerate(poses):
            assert env.world.clearance(p[0], p[1]) >= POSE_CLEARANCE - 1e-9
            for q in poses[:i]:
                assert math.hypot(*(p[:2] - q[:2])) >= POSE_SEPARATION - 1e-9
        assert all(np.all(np.isfinite(o)) for o in out[0].values())


# ---------------------------------------------------------------------- env options
def _maybe(valid: st.SearchStrategy) -> st.SearchStrategy:
    """`valid` half the time, else a bad number or junk."""
    return _mostly(valid, st.one_of(number, junk), 0.5)


SONAR_FIELDS = {
    "rays": _maybe(st.integers(1, 8)),
    "cone": _maybe(st.floats(0, 3.1)),
    "specular_angle": _maybe(st.one_of(st.none(), st.floats(0.01, 1.57))),
    "noise_base": _maybe(st.floats(0, 0.5)),
    "noise_per_metre": _maybe(st.floats(0, 0.5)),
    "dropout": _maybe(st.floats(0, 0.99)),
    "min_range": _maybe(st.floats(0.1, 1.0)),
    "max_range": _maybe(st.floats(1.0, 9.0)),
}
ODOMETRY_FIELDS = {
    k: _maybe(st.floats(0, 0.5))
    for k in ("alpha1", "alpha2", "alpha3", "alpha4", "scale_translation", "scale_rotation")
}
REWARD_FIELDS = {
    "coverage": _maybe(finite),
    "collision": _maybe(finite),
    "time": _maybe(finite),
    "shared": _maybe(st.booleans()),
}
ENV_OPTIONS = {
    "n_robots": _maybe(st.integers(1, 3)),
    "max_cycles": _maybe(st.integers(1, 50)),
    "map_size": _maybe(st.integers(8, 96)),
    "substeps": _maybe(st.integers(1, 8)),
    "merge_every": _maybe(st.integers(0, 5)),
    "world_seed": _maybe(st.integers(0, 5)),
    "coverage_goal": _maybe(st.one_of(st.none(), st.floats(0.01, 1.0))),
    "random_starts": _maybe(st.booleans()),
    "obs_mode": _maybe(st.sampled_from(["vector", "dict"])),
    "render_mode": _maybe(st.sampled_from([None, "rgb_array"])),
    "sensor_model": _maybe(st.none()),
    "sonar": st.one_of(
        st.sampled_from(["ideal", "pioneer", "harsh", "lidar"]),
        st.fixed_dictionaries({}, optional=SONAR_FIELDS),
        junk,
    ),
    "odometry": st.one_of(
        st.sampled_from(["none", "pioneer", "harsh", "perfect"]),
        st.fixed_dictionaries({}, optional=ODOMETRY_FIELDS),
        junk,
    ),
    "reward": st.one_of(st.none(), st.fixed_dictionaries({}, optional=REWARD_FIELDS), junk),
}
ENV_FIELDS = [*ENV_OPTIONS, *SONAR_FIELDS, *ODOMETRY_FIELDS, *REWARD_FIELDS, "preset", "field"]


@fuzz(150)
@given(kwargs=st.fixed_dictionaries({}, optional=ENV_OPTIONS))
def test_fuzz_env_options(kwargs):
    def build():
        env = cogmap_env.parallel_env(world="paper_two_robots", **kwargs)
        obs, _ = env.reset(seed=0)
        rewards = {}
        for _ in range(2):
            if env.agents:
                obs, rewards, *_ = env.step({a: [0.8, 0.3] for a in env.agents})
        return env, obs, rewards

    ok, out = classify("env options", build, ENV_FIELDS)
    if ok:
        env, obs, rewards = out
        for agent, o in obs.items():
            flat = o["vector"] if isinstance(o, dict) else o
            assert np.all(np.isfinite(flat))
            assert env.observation_space(agent).contains(o)
        assert all(math.isfinite(r) for r in rewards.values())


# ---------------------------------------------------------------------- world dicts
coord = st.one_of(st.floats(-2, 14), any_float, st.integers(-3, 14))
rect = st.one_of(st.lists(coord, min_size=4, max_size=4), st.lists(coord, max_size=5), junk)
vertex = st.one_of(st.lists(st.floats(-1, 11), min_size=2, max_size=2), st.lists(coord, max_size=3))
polygon = st.one_of(st.lists(vertex, min_size=0, max_size=7), junk)
bounds = st.one_of(
    st.tuples(st.floats(-5, 0), st.floats(-5, 0), st.floats(1, 12), st.floats(1, 12)).map(list),
    st.lists(coord, max_size=5),
    st.just([[0, 0], [10, 8]]),
    junk,
)
good_rect = st.tuples(st.floats(0, 9), st.floats(0, 7), st.floats(0.05, 3), st.floats(0.05, 3)).map(
    lambda r: [r[0], r[1], r[0] + r[2], r[1] + r[3]]
)
good_poly = st.tuples(
    st.floats(1, 9), st.floats(1, 7), st.floats(0.2, 2), st.integers(3, 8), st.booleans()
).map(
    lambda p: [
        [p[0] + p[2] * math.cos(a), p[1] + p[2] * math.sin(a)]
        for a in (np.linspace(0, 2 * np.pi, p[3], endpoint=False) * (1 if p[4] else -1))
    ]
)  # regular polygons, either winding
good_pose = st.tuples(st.floats(0, 12), st.floats(0, 8), st.floats(-3.14, 3.14)).map(list)
world_dict = st.fixed_dictionaries(
    {"bounds": _mostly(st.just([0, 0, 12, 8]), bounds, 0.5)},
    optional={
        "rectangles": _mostly(st.lists(good_rect, max_size=6), st.lists(rect, max_size=6), 0.6),
        "polygons": _mostly(st.lists(good_poly, max_size=3), st.lists(polygon, max_size=3), 0.6),
        "starts": _mostly(st.lists(good_pose, max_size=3), st.lists(pose, max_size=3), 0.6),
        "name": _mostly(st.text(max_size=10), junk),
        "walls": junk,
    },
)
WORLD_FIELDS = ["bounds", "rectangles", "polygons", "starts", "name", "unknown field"]


def _check_world(world: World) -> None:
    xmin, ymin, xmax, ymax = world.bounds
    segs = world.segments
    assert len(segs) >= 4 and np.all(np.isfinite(segs))
    assert segs[:, [0, 2]].min() >= xmin - 1e-6 or len(world.polygons)
    for poly in world.polygons:
        x, y = poly[:, 0], poly[:, 1]
        assert np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)) > 0  # counter-clockwise
    for p in world.starts:
        assert world.clearance(p[0], p[1]) >= POSE_CLEARANCE - 1e-9
    Physics(world, 1)  # Pymunk accepts every shape


@fuzz(300)
@given(data=world_dict)
def test_fuzz_world_dicts(data):
    ok, world = classify("world dicts", lambda: World.from_dict(data), WORLD_FIELDS)
    if ok:
        _check_world(world)


# ---------------------------------------------------------------------- world files
GOOD_WORLD = "bounds: [0, 0, 8, 6]\nrectangles: [[2, 2, 3, 3]]\nstarts: [[1, 1, 0]]\n"
file_content = st.one_of(
    st.binary(max_size=200),
    st.text(max_size=200).map(lambda t: t.encode("utf-8", "surrogatepass")),
    st.just(GOOD_WORLD.encode()),
    st.integers(1, 3000).map(lambda n: ("a: " + "[" * n + "]" * n).encode()),
    st.integers(1, 3000).map(lambda n: ("[" * n + "]" * n).encode()),
    world_dict.map(lambda d: json.dumps(d, default=str).encode()),
    st.just(GOOD_WORLD.encode("utf-16")),
    st.just(b"!!python/object/apply:os.system ['echo hacked']\n"),
)


@fuzz(100)
@given(content=file_content, suffix=st.sampled_from([".yaml", ".json", ".yml"]))
def test_fuzz_world_files(tmp_path_factory, content, suffix):
    path = tmp_path_factory.mktemp("w") / f"world{suffix}"
    path.write_bytes(content)
    ok, world = classify(
        "world files",
        lambda: cogmap_env.load_world(str(path)),
        [str(path), *WORLD_FIELDS, "world file", "map YAML", "image"],
    )
    if ok:
        _check_world(world)


def test_fuzz_special_world_files(tmp_path):
    fifo = tmp_path / "fifo.yaml"
    os.mkfifo(fifo)
    sparse = tmp_path / "sparse.yaml"
    with open(sparse, "wb") as f:
        f.truncate(1 << 30)
    (tmp_path / "dir.yaml").mkdir()
    for path in (fifo, sparse, tmp_path / "dir.yaml", Path("/dev/zero"), Path("/dev/null")):
        for load in (World.from_file, cogmap_env.load_world, read_map_server):
            ok, _ = classify("world files", lambda p=path, f=load: f(str(p)), [str(path)])
            assert not ok


# ---------------------------------------------------------------------- map_server
def _image_bytes(kind: str, size: tuple[int, int], seed: int) -> bytes:
    rng = np.random.default_rng(seed)
    w, h = size
    if kind == "junk":
        return rng.integers(0, 256, 64, dtype=np.uint8).tobytes()
    grey = np.full((h, w), 254, np.uint8)
    grey[rng.random((h, w)) < 0.002] = 0
    grey[:, : max(1, w // 8)] = 0
    mode = {"pgm": "L", "png": "L", "rgb": "RGB", "rgba": "RGBA", "1": "1"}[kind]
    img = Image.fromarray(grey, "L").convert(mode)
    buffer = io.BytesIO()
    img.save(buffer, format="PPM" if kind == "pgm" else "PNG")
    data = buffer.getvalue()
    return data[: len(data) // 2] if seed % 7 == 0 else data  # some truncated


map_yaml = st.fixed_dictionaries(
    {
        "image": _mostly(st.just("map.img"), st.one_of(junk, st.just("missing.png"))),
        "resolution": _mostly(st.floats(0.05, 0.2), st.one_of(number, st.just(1e-9))),
    },
    optional={
        "negate": _mostly(st.sampled_from([0, 1, True]), number),
        "occupied_thresh": _mostly(st.floats(0.5, 1), number),
        "free_thresh": _mostly(st.floats(0, 0.3), number),
        "mode": _mostly(st.sampled_from(["trinary", "scale", "raw"]), junk),
        "origin": _mostly(st.lists(st.floats(-5, 5), min_size=2, max_size=3), junk),
    },
)
MAP_FIELDS = [
    "image",
    "resolution",
    "negate",
    "thresh",
    "mode",
    "origin",
    "free space",
    "starts",
    "map YAML",
    "bounds",
    "robot",
    "clearance",
]


@fuzz(100)
@given(
    meta=map_yaml,
    kind=st.sampled_from(["pgm", "png", "rgb", "rgba", "1", "junk"]),
    size=_mostly(
        st.tuples(st.integers(25, 200), st.integers(25, 200)),
        st.tuples(st.integers(1, 30), st.integers(1, 30)),
    ),
    seed=st.integers(0, 100),
)
def test_fuzz_map_server(tmp_path_factory, meta, kind, size, seed):
    folder = tmp_path_factory.mktemp("m")
    (folder / "map.img").write_bytes(_image_bytes(kind, size, seed))
    path = folder / "map.yaml"
    path.write_text(json.dumps(meta, default=str))  # JSON is YAML
    ok, world = classify("map_server files", lambda: read_map_server(path), MAP_FIELDS)
    if ok:
        _check_world(world)


# ---------------------------------------------------------------------- bitmaps
@fuzz(80)
@given(
    kind=st.sampled_from(["png", "rgb", "rgba", "1", "junk"]),
    size=st.tuples(st.integers(1, 120), st.integers(1, 120)),
    seed=st.integers(0, 100),
    scale=st.one_of(
        st.tuples(st.floats(0.05, 0.3), st.none()),
        st.tuples(st.none(), st.tuples(st.floats(2, 20), st.floats(2, 20))),
        st.tuples(st.floats(0.05, 0.3), st.none()),
        st.tuples(number, st.none()),
        st.tuples(st.none(), junk),
        st.tuples(st.none(), st.none()),
    ),
    threshold=_mostly(st.floats(1, 255), number),
)
def test_fuzz_bitmaps(tmp_path_factory, kind, size, seed, scale, threshold):
    resolution, extent = scale
    path = tmp_path_factory.mktemp("b") / "plan.png"
    path.write_bytes(_image_bytes(kind, size, seed))
    ok, world = classify(
        "bitmaps",
        lambda: World.from_bitmap(path, resolution=resolution, size=extent, threshold=threshold),
        [*MAP_FIELDS, "size", "threshold", "bitmap"],
    )
    if ok:
        _check_world(world)


# ---------------------------------------------------------------------- policy specs and files
@pytest.fixture(scope="module")
def saved_policy(tmp_path_factory):
    pytest.importorskip("stable_baselines3")
    from stable_baselines3 import PPO

    from cogmap_env.agents.ppo_features import ScaledObservation
    from cogmap_env.agents.ppo_format import save_policy
    from cogmap_env.gym_env import CogMapGymEnv

    model = PPO(
        "MlpPolicy",
        CogMapGymEnv(world="paper_single", max_cycles=5),
        n_steps=8,
        batch_size=8,
        device="cpu",
        policy_kwargs={"net_arch": [8], "features_extractor_class": ScaledObservation},
    )
    folder = tmp_path_factory.mktemp("policy")
    model.save(folder / "policy.zip")
    path = save_policy(model, folder / "policy")
    return folder, json.loads(path.read_text())


policy_settings_mutation = st.fixed_dictionaries(
    {},
    optional={
        k: junk
        for k in ("obs_mode", "net_arch", "activation", "action_repeat", "shield", "vector_low")
    },
)


@fuzz(100)
@given(
    spec=st.one_of(
        st.text(max_size=20),
        st.sampled_from(["ppo:", "ppo:?", "ppo:x.zip?sample=2", "frontier?x=1", "ppo"]),
        st.tuples(
            st.sampled_from(["policy.json", "policy", "policy.zip", "policy.npz", "nope"]),
            st.text(alphabet="?&=01sampleshild", max_size=16),
        ).map(lambda t: "ppo:{dir}/" + t[0] + (("?" + t[1]) if t[1] else "")),
    ),
    content=st.one_of(st.none(), st.binary(max_size=100), policy_settings_mutation),
)
def test_fuzz_policy_specs(saved_policy, tmp_path_factory, spec, content):
    from cogmap_env.agents import make_policy

    folder, settings_json = saved_policy
    work = tmp_path_factory.mktemp("p")
    for name in ("policy.zip", "policy.npz", "policy.json"):
        (work / name).write_bytes((folder / name).read_bytes())
    if isinstance(content, bytes):
        (work / "policy.zip").write_bytes(content)
        (work / "policy.npz").write_bytes(content[::-1])
    elif isinstance(content, dict):
        (work / "policy.json").write_text(json.dumps({**settings_json, **content}, default=str))
    ok, policy = classify(
        "policy specs",
        lambda: make_policy(spec.replace("{dir}", str(work))),
        ["ppo", "policy", "spec", "setting", str(work), "unknown"],
    )
    if ok and hasattr(policy, "network"):
        env = cogmap_env.parallel_env(world="paper_single", n_robots=1, max_cycles=3)
        obs, _ = env.reset(seed=0)
        action = policy.act(obs)["robot_0"]
        assert action.shape == (2,) and np.all(np.abs(action) <= 1)


# ---------------------------------------------------------------------- memory-heavy
def test_fuzz_memory_heavy_inputs_under_a_limit(tmp_path):
    """Inputs that would allocate GBs are refused before allocating: run in a child under
    an address-space limit, so a regression raises MemoryError there instead of getting
    the CI machine killed."""
    report = tmp_path / "memory.json"
    env = dict(os.environ, COGMAP_FUZZ_REPORT=str(report), PYTHONPATH=str(HERE.parent))
    result = subprocess.run(
        [sys.executable, str(HERE / "fuzz_memory.py"), str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=300,
        env=env,
    )
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    counts = json.loads(report.read_text().splitlines()[-1])
    for outcome, n in counts.get("memory-heavy", {}).items():
        fuzz_support.OUTCOMES["memory-heavy", outcome] += n
    assert counts["memory-heavy"].get("refused", 0) >= 60
    assert resource.getrlimit(resource.RLIMIT_AS)  # the limit lives in the child only
