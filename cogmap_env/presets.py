"""Resolving a sensor-model argument: a preset name, a dict of overrides, or a model."""

from __future__ import annotations

from dataclasses import fields, replace
from typing import Any, TypeVar

Model = TypeVar("Model")


def resolve_preset(spec: Any, presets: dict[str, Model], kind: str) -> Model:
    """`spec` as a model: a preset name, a dict of field overrides of the "pioneer" preset,
    or a model instance; a bad name or field raises ValueError naming it and the choices."""
    default = presets["pioneer"]
    if isinstance(spec, type(default)):
        return spec
    if isinstance(spec, dict):
        known = {f.name for f in fields(default)}
        unknown = set(spec) - known
        if unknown:
            raise ValueError(f"unknown {kind} field(s) {sorted(unknown)}; known: {sorted(known)}")
        return replace(default, **spec)
    if not isinstance(spec, str) or spec not in presets:
        raise ValueError(f"unknown {kind} preset {spec!r}; choose one of {sorted(presets)}")
    return presets[spec]
