"""Resolving a sensor-model argument: a preset name, a dict of overrides, or a model."""

from __future__ import annotations

import math
from dataclasses import fields, replace
from typing import Any, TypeVar

import numpy as np

Model = TypeVar("Model")


def resolve_preset(spec: Any, presets: dict[str, Model], kind: str) -> Model:
    """`spec` as a model: a preset name, a dict of field overrides of the "pioneer" preset,
    or a model instance; a bad name or field raises ValueError naming it and the choices."""
    default = presets["pioneer"]
    if isinstance(spec, type(default)):
        return spec
    if isinstance(spec, dict):
        known = {f.name for f in fields(default)}
        unknown = {str(k) for k in spec} - known
        if unknown:
            raise ValueError(f"unknown {kind} field(s) {sorted(unknown)}; known: {sorted(known)}")
        return replace(default, **{str(k): v for k, v in spec.items()})
    if not isinstance(spec, str) or spec not in presets:
        raise ValueError(f"unknown {kind} preset {spec!r}; choose one of {sorted(presets)}")
    return presets[spec]


def real_field(
    kind: str,
    name: str,
    value: Any,
    low: float = -math.inf,
    high: float = math.inf,
    low_open: bool = False,
    high_open: bool = False,
) -> float:
    """`value` of field `name` of a `kind` model as a float: a finite real number (not a
    bool or string) in [low, high] (open ends with `low_open`/`high_open`); ValueError
    naming the field otherwise."""
    ok_type = isinstance(value, int | float | np.integer | np.floating) and not isinstance(
        value, bool | np.bool_
    )
    v = float(value) if ok_type else math.nan
    lo_ok = v > low if low_open else v >= low
    hi_ok = v < high if high_open else v <= high
    if not (ok_type and math.isfinite(v) and lo_ok and hi_ok):
        lo = "(" if low_open else "["
        hi = ")" if high_open else "]"
        raise ValueError(
            f"{kind} field '{name}' must be a finite number in {lo}{low:g}, {high:g}{hi}, "
            f"got {value!r:.60}"
        )
    return v


def int_field(kind: str, name: str, value: Any, low: int, high: int) -> int:
    """`value` of field `name` as an int in [low, high] (an integer, not a bool, float or
    string); ValueError naming the field otherwise."""
    if (
        not isinstance(value, int | np.integer)
        or isinstance(value, bool | np.bool_)
        or not low <= value <= high
    ):
        raise ValueError(
            f"{kind} field '{name}' must be an integer in [{low}, {high}], got {value!r:.60}"
        )
    return int(value)


def bool_field(kind: str, name: str, value: Any) -> bool:
    """`value` of field `name` as a bool (True/False only); ValueError naming it otherwise."""
    if not isinstance(value, bool | np.bool_):
        raise ValueError(f"{kind} field '{name}' must be True or False, got {value!r:.60}")
    return bool(value)
