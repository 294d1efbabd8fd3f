"""Catalogue of named worlds and `load_world`, which accepts a name, a path or a World.

This module registers the built-in worlds, the bundled maps and the "generated",
"map_server" and "bitmap" families explicitly (at the end); other code may add worlds and
families with `register_world` and `register_family`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from cogmap_env.worlds.bundled import BUNDLED, load_bundled
from cogmap_env.worlds.generators import FAMILIES, generate
from cogmap_env.worlds.map_server import read_map_server
from cogmap_env.worlds.world import World, WorldError, read_world_data


@dataclass(frozen=True)
class CatalogEntry:
    """A named world: `factory(seed)` builds it; `description` is shown by `cogmap worlds`."""

    factory: Callable[[int | None], World]
    description: str


_CATALOG: dict[str, CatalogEntry] = {}
#: Image files a world spec may name: they load as "bitmap:PATH?resolution=M" (metres per
#: pixel), or with `World.from_bitmap`; a bare path cannot say how large a pixel is.
IMAGE_SUFFIXES = {".png", ".pgm", ".bmp", ".jpg", ".jpeg", ".gif", ".tif", ".tiff", ".ppm"}
#: Families whose "kind" is a file path, not a generator: never resampled.
_FILE_FAMILIES = ("map_server", "bitmap")
#: Prefix families such as "generated:rooms": `factory(name_after_prefix, seed)`.
_FAMILIES: dict[str, Callable[[str, int | None], World]] = {}


def register_world(name: str, factory: Callable[[int | None], World], description: str) -> None:
    """Register a named world built by `factory(seed)`."""
    _CATALOG[name] = CatalogEntry(factory, description)


def register_family(prefix: str, factory: Callable[[str, int | None], World]) -> None:
    """Register a family of names "prefix:kind" built by `factory(kind, seed)`."""
    _FAMILIES[prefix] = factory


def is_family(spec: str) -> bool:
    """Whether `spec` names a world family member such as "generated:rooms"."""
    prefix = spec.split(":", 1)[0]
    return ":" in spec and prefix in _FAMILIES and prefix not in _FILE_FAMILIES


def world_names() -> list[str]:
    """Names of every registered world."""
    return sorted(_CATALOG)


def describe(name: str) -> str:
    """One-line description of a registered world."""
    return _CATALOG[name].description


def load_world(spec: str | Path | World, seed: int | None = None) -> World:
    """A World from a World, a registered name, "family:kind" or a world/map file path."""
    if isinstance(spec, World):
        return spec
    if isinstance(spec, str) and spec in _CATALOG:
        return _CATALOG[spec].factory(seed)
    if isinstance(spec, str) and ":" in spec and spec.split(":", 1)[0] in _FAMILIES:
        prefix, kind = spec.split(":", 1)
        return _FAMILIES[prefix](kind, seed)
    if isinstance(spec, str | Path):
        path = Path(spec)
        if path.suffix.lower() in IMAGE_SUFFIXES:
            raise WorldError(
                f"{path} is an image: load it with world='bitmap:{path}?resolution=0.05' "
                "(metres per pixel; dark pixels solid) or "
                f"World.from_bitmap({str(path)!r}, resolution=0.05), or give its map_server YAML"
            )
        if path.suffix.lower() in {".yaml", ".yml", ".json"} or path.exists():
            return _load_file(path)
        raise WorldError(
            f"unknown world {str(spec)!r}: not a file and not one of {world_names()} "
            f"or families {sorted(f + ':...' for f in _FAMILIES)}"
        )
    raise WorldError(f"a world must be a name, a path or a World, got {type(spec).__name__}")


def _load_file(path: Path) -> World:
    """A world file, or a ROS map_server YAML (it has an 'image' key); the file is read
    once, through `cogmap_env.worlds.world.read_world_data` (regular files, size limit)."""
    data = read_world_data(path)
    if (
        path.suffix.lower() in {".yaml", ".yml"}
        and isinstance(data, dict)
        and "image" in data
        and "map_server" in _FAMILIES
    ):
        return _FAMILIES["map_server"](str(path), None)
    return World.from_dict(data, source=str(path))


def _paper_single(seed: int | None = None) -> World:
    """A closed 8 x 6 m room with rectangular obstacles, after the paper's figure 4."""
    return World.from_dict(
        {
            "name": "paper_single",
            "bounds": [0.0, 0.0, 8.0, 6.0],
            "rectangles": [
                [2.0, 2.0, 3.5, 3.5],
                [5.0, 1.0, 6.5, 2.0],
                [5.0, 4.0, 6.0, 5.0],
            ],
            "starts": [[1.0, 1.0, 0.0]],
        }
    )


def _paper_two_robots(seed: int | None = None) -> World:
    """Two robots in a 12 x 8 m world of boxes and a partition, after figures 6-10."""
    return World.from_dict(
        {
            "name": "paper_two_robots",
            "bounds": [0.0, 0.0, 12.0, 8.0],
            "rectangles": [
                [2.0, 2.0, 3.5, 3.0],
                [2.5, 5.0, 4.0, 6.5],
                [5.5, 3.0, 6.5, 5.0],
                [8.0, 1.5, 9.5, 2.5],
                [8.5, 5.0, 10.0, 6.0],
                [6.0, 7.0, 6.2, 8.0],
            ],
            "starts": [[1.0, 1.0, 0.0], [11.0, 7.0, 3.14159265]],
        }
    )


def _generated(kind: str, seed: int | None) -> World:
    return generate(kind, seed)


def _map_server(path: str, seed: int | None) -> World:
    return read_map_server(path)


def _bitmap(spec: str, seed: int | None) -> World:
    """ "bitmap:PATH?resolution=M" (or ``size=W,H`` in metres): `World.from_bitmap`."""
    path, _, query = spec.partition("?")
    options: dict[str, float | tuple[float, ...]] = {}
    for item in filter(None, query.split("&")):
        key, _, value = item.partition("=")
        try:
            if key == "resolution":
                options["resolution"] = float(value)
            elif key == "size":
                options["size"] = tuple(float(v) for v in value.split(","))
            else:
                raise ValueError
        except ValueError:
            raise WorldError(
                f"bad option {item!r} in 'bitmap:{spec}': use resolution=M (metres per "
                "pixel) or size=W,H (metres)"
            ) from None
    if not options:
        raise WorldError(f"'bitmap:{spec}' needs ?resolution=M (metres per pixel) or ?size=W,H")
    if not Path(path).is_file():
        raise WorldError(f"bitmap world {path!r}: no such file")
    return World.from_bitmap(path, **options)  # type: ignore[arg-type]


def describe_worlds(names: list[str] | None = None) -> list[dict]:
    """One row per world (all registered ones and the generated families, seed 0).

    Keys: name, description, width and height (m), free_area (m^2, reachable, 0.1 m
    raster), segments (wall segments), rectangles, starts.
    """
    rows = []
    for name in names if names is not None else world_names() + GENERATED_NAMES:
        world = load_world(name, seed=0)
        width, height = world.size
        if name in _CATALOG:
            description = _CATALOG[name].description
        elif is_family(name):
            description = "generated family (seed 0 shown; world_seed picks another)"
        else:
            description = f"world file (name {world.name!r})" if world.name else "world file"
        rows.append(
            {
                "name": name,
                "description": description,
                "width": round(width, 2),
                "height": round(height, 2),
                "free_area": round(world.raster(0.1).free_area, 1),
                "segments": len(world.segments),
                "rectangles": len(world.rectangles),
                "starts": len(world.starts),
            }
        )
    return rows


def worlds_command(argv: list[str] | None = None) -> int:
    """`cogmap worlds [NAME ...] [--json]`: print a table (or JSON) of the worlds."""
    import argparse
    import json
    import sys

    parser = argparse.ArgumentParser(prog="cogmap worlds", description=worlds_command.__doc__)
    parser.add_argument("names", nargs="*", help="worlds to describe (default: all)")
    parser.add_argument("--json", action="store_true", help="print JSON instead of a table")
    args = parser.parse_args(argv)
    try:
        rows = describe_worlds(args.names or None)
    except WorldError as exc:
        print(f"cogmap worlds: error: {exc}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    print(f"{'name':<22} {'size (m)':>13} {'free m2':>9} {'segments':>8} {'rects':>6}  description")
    for r in rows:
        size = f"{r['width']:g} x {r['height']:g}"
        print(
            f"{r['name']:<22} {size:>13} {r['free_area']:>9.1f} {r['segments']:>8} "
            f"{r['rectangles']:>6}  {r['description']}"
        )
    return 0


# ---------------------------------------------------------------------- registration
register_world("paper_single", _paper_single, "one robot, 8 x 6 m room, 3 boxes (paper fig. 4)")
register_world(
    "paper_two_robots", _paper_two_robots, "two robots, 12 x 8 m, 6 obstacles (paper figs. 6-10)"
)
for _name, (_path, _description) in BUNDLED.items():
    register_world(_name, lambda seed, n=_name: load_bundled(n), _description)
register_family("generated", _generated)
register_family("map_server", _map_server)
register_family("bitmap", _bitmap)
GENERATED_NAMES = [f"generated:{kind}" for kind in FAMILIES]
