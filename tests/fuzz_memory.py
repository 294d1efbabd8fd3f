"""Memory-heavy fuzz cases (run by tests/test_fuzz_inputs.py in a child process).

Usage: ``python tests/fuzz_memory.py TMPDIR``. After the imports, the process's address
space is limited to what it uses plus `HEADROOM` bytes: every case must be refused before
allocating; a case that tried to allocate GBs raises MemoryError here, never gets the CI
machine killed. Writes the counts to $COGMAP_FUZZ_REPORT.
"""

from __future__ import annotations

import os
import resource
import struct
import sys
import zlib
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))

import numpy as np
from fuzz_support import classify, write_report
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import cogmap_env
from cogmap_env import World
from cogmap_env.worlds.map_server import read_map_server

#: Address space allowed beyond what the process has mapped after its imports (bytes).
HEADROOM = 1536 * 1024 * 1024


def _vm_size() -> int:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmSize:"):
            return int(line.split()[1]) * 1024
    return 0


def _png_header(width: int, height: int) -> bytes:
    """A PNG claiming width x height 8-bit grey pixels, with a tiny (truncated) IDAT."""

    def chunk(kind: bytes, data: bytes) -> bytes:
        body = kind + data
        return struct.pack(">I", len(data)) + body + struct.pack(">I", zlib.crc32(body))

    ihdr = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    return (
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", ihdr)
        + chunk(b"IDAT", zlib.compress(b"\x00" * 64))
        + chunk(b"IEND", b"")
    )


huge = st.one_of(st.integers(10**5, 10**18), st.floats(1e5, 1e30), st.integers(-(10**9), 0))
tiny = st.one_of(st.floats(1e-12, 4e-3), st.floats(-1, 0))


def main(folder: Path) -> None:
    limit = _vm_size() + HEADROOM
    resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    print(f"address space limited to {limit / 2**30:.2f} GiB")
    world = World.from_dict({"bounds": [0, 0, 10, 10]})
    grey = np.full((40, 40), 254, np.uint8)
    from PIL import Image

    Image.fromarray(grey).save(folder / "small.png")

    cases = st.one_of(
        st.tuples(st.just("map_size"), huge),
        st.tuples(st.just("substeps"), huge),
        st.tuples(st.just("n_robots"), huge),
        st.tuples(st.just("max_cycles"), st.integers(10**8, 10**18)),
        st.tuples(st.just("rays"), huge),
        st.tuples(st.just("bounds"), huge),
        st.tuples(st.just("raster"), st.one_of(st.floats(1e-12, 1.5e-3), st.floats(-1, 0))),
        st.tuples(st.just("map_resolution"), tiny),
        st.tuples(
            st.just("image"), st.tuples(st.integers(4097, 60_000), st.integers(4097, 60_000))
        ),
        st.tuples(st.just("bitmap_size"), st.tuples(st.floats(201, 1e9), st.floats(1, 1e9))),
        st.tuples(st.just("rectangles"), st.integers(100_001, 300_000)),
        st.tuples(st.just("file"), st.integers(65 * 2**20, 2**40)),
    )

    @settings(
        max_examples=80,
        deadline=None,
        derandomize=True,
        database=None,
        suppress_health_check=list(HealthCheck),
    )
    @given(case=cases)
    def run(case):
        kind, value = case
        fields = [kind, "limit", "integer in", "bounds", "pixels", "resolution", "size"]
        if kind in ("map_size", "substeps", "n_robots", "max_cycles"):
            extra = {"obs_mode": "dict"} if kind == "map_size" else {}
            fn = lambda: cogmap_env.parallel_env(**{kind: value}, **extra)  # noqa: E731
        elif kind == "rays":
            fn = lambda: cogmap_env.parallel_env(sonar={"rays": value})  # noqa: E731
        elif kind == "bounds":
            fn = lambda: World.from_dict({"bounds": [0, 0, value, value]})  # noqa: E731
        elif kind == "raster":
            fn = lambda: world.raster(value)  # noqa: E731
        elif kind == "map_resolution":
            (folder / "m.yaml").write_text(f"image: small.png\nresolution: {value!r}\n")
            fn = lambda: read_map_server(folder / "m.yaml")  # noqa: E731
        elif kind == "image":
            (folder / "huge.png").write_bytes(_png_header(*value))
            (folder / "h.yaml").write_text("image: huge.png\nresolution: 0.001\n")
            fn = lambda: read_map_server(folder / "h.yaml")  # noqa: E731
        elif kind == "bitmap_size":
            fn = lambda: World.from_bitmap(folder / "small.png", size=value)  # noqa: E731
        elif kind == "rectangles":
            rects = [[1.0, 1.0, 2.0, 2.0]] * value  # one list, shared rows: no GBs here
            fn = lambda: World.from_dict({"bounds": [0, 0, 10, 10], "rectangles": rects})  # noqa: E731
        else:
            path = folder / "sparse.yaml"
            with open(path, "wb") as f:
                f.truncate(value)
            fn = lambda: World.from_file(path)  # noqa: E731
        ok, _ = classify("memory-heavy", fn, fields)
        assert not ok, f"{case} was accepted"

    run()
    write_report(os.environ.get("COGMAP_FUZZ_REPORT"))


if __name__ == "__main__":
    main(Path(sys.argv[1]))
