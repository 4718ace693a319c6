"""Backends by name, imported lazily ("module:Class"), as Gymnasium's registry makes environments."""

from __future__ import annotations

import importlib

from runtime.base.errors import AmbleError

from .backend import Backend

BACKENDS = {
    "record": "drivers.record:RecordBackend",
    "dynamixel": "drivers.dynamixel.backend:DynamixelBackend",
    "sim": "sim.backend:SimBackend",
}


def make(name: str, **options: object) -> Backend:
    """Construct (without I/O) the backend registered as ``name``."""
    if name not in BACKENDS:
        raise AmbleError(f"unknown backend {name!r}; available: {', '.join(sorted(BACKENDS))}")
    module, cls = BACKENDS[name].split(":")
    return getattr(importlib.import_module(module), cls)(**options)
