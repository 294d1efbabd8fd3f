"""Reading untrusted files: regular files only, size-limited, parsed without running code.

Every file the package reads from a user (world files, map_server YAML and images, policy
files) goes through `read_limited`: FIFOs, devices and directories are refused before a
byte is read (a FIFO would block forever, ``/dev/zero`` never ends), and so is a file over
its limit. YAML is parsed with the safe loader (libyaml's C loader when installed), never
with one that builds Python objects; parsed documents nested deeper than `MAX_NESTING` are
refused.
"""

from __future__ import annotations

import json
import os
import stat
from pathlib import Path
from typing import Any

import yaml

#: Largest world file (YAML/JSON) read (bytes): 64 MiB, some 4 million rectangles' worth of
#: text, far above `cogmap_env.worlds.world.MAX_RECTANGLES`.
MAX_WORLD_FILE_BYTES = 64 * 1024 * 1024
#: Largest map_server YAML read (bytes).
MAX_MAP_YAML_BYTES = 1024 * 1024
#: Largest image file read (bytes).
MAX_IMAGE_FILE_BYTES = 256 * 1024 * 1024
#: Deepest nesting of lists/mappings accepted in a parsed document.
MAX_NESTING = 32

#: The YAML loader: libyaml's C safe loader when present (about 10x faster), else Python's.
SAFE_LOADER: type = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def read_limited(path: str | Path, limit: int, error: type[ValueError], what: str) -> bytes:
    """The bytes of the regular file `path`, at most `limit` bytes.

    Raises `error` (a ValueError subclass) naming `what` and the path when the file is
    missing, unreadable, not a regular file (FIFO, device, directory...) or larger than
    `limit` bytes; the check happens on the opened file, before anything is read.
    """
    path = Path(path)
    try:
        # O_NONBLOCK: opening a FIFO must not wait for a writer; fstat then refuses it.
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except FileNotFoundError:
        raise error(f"cannot read {what} {path}: not found") from None
    except OSError as exc:
        raise error(f"{what} {path}: cannot read: {exc.strerror or exc}") from None
    info = os.fstat(fd)
    if not stat.S_ISREG(info.st_mode) or info.st_size > limit:
        os.close(fd)
        if not stat.S_ISREG(info.st_mode):
            raise error(f"{what} {path} is not a regular file (FIFO, device or directory)")
        raise error(f"{what} {path} is {info.st_size} bytes, over the limit of {limit} bytes")
    with os.fdopen(fd, "rb") as f:
        try:
            data = f.read(limit + 1)
        except OSError as exc:
            raise error(f"{what} {path}: cannot read: {exc.strerror or exc}") from None
    if len(data) > limit:  # grew while being read
        raise error(f"{what} {path} is over the limit of {limit} bytes")
    return data


def decode_text(data: bytes, error: type[ValueError], what: str) -> str:
    """`data` decoded as UTF-8 (a BOM is dropped); `error` naming `what` otherwise."""
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise error(
            f"{what} is not UTF-8 text (byte {exc.start}); an image map needs "
            "World.from_bitmap or a map_server YAML"
        ) from None


def nesting_depth(value: Any, limit: int = MAX_NESTING) -> int:
    """Depth of nested lists/tuples/dicts in `value`, counted up to `limit` + 1 (iterative)."""
    deepest = 0
    stack = [(value, 1)]
    while stack:
        item, depth = stack.pop()
        if isinstance(item, dict):
            children: Any = item.values()
        elif isinstance(item, list | tuple):
            children = item
        else:
            continue
        deepest = max(deepest, depth)
        if deepest > limit:
            return deepest
        stack.extend((child, depth + 1) for child in children)
    return deepest


def _safe_yaml(text: str) -> Any:
    """One YAML document through the safe loader (libyaml's when installed)."""
    loader = SAFE_LOADER(text)
    try:
        return loader.get_single_data()
    finally:
        loader.dispose()


def parse_document(text: str, is_json: bool, error: type[ValueError], what: str) -> Any:
    """Parse YAML (safe loader) or JSON text; `error` naming `what` for bad syntax or a
    document nested deeper than `MAX_NESTING`."""
    try:
        data = json.loads(text) if is_json else _safe_yaml(text)
    except (yaml.YAMLError, json.JSONDecodeError) as exc:
        raise error(f"{what}: not valid {'JSON' if is_json else 'YAML'}: {exc}") from None
    except RecursionError:
        raise error(f"{what}: nested deeper than {MAX_NESTING} levels") from None
    except (ValueError, OverflowError, TypeError) as exc:  # e.g. huge integer literals
        raise error(f"{what}: cannot parse: {exc}") from None
    if nesting_depth(data) > MAX_NESTING:
        raise error(f"{what}: nested deeper than {MAX_NESTING} levels")
    return data
