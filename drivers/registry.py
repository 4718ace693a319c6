"""Backends by name, imported lazily ("module:Class"), as Gymnasium's registry makes environments."""

from __future__ import annotations

import importlib
import inspect

from runtime.base.errors import AmbleError, InputError

from .backend import Backend

BACKENDS = {
    "record": "drivers.record:RecordBackend",
    "dynamixel": "drivers.dynamixel.backend:DynamixelBackend",
    "sim": "sim.backend:SimBackend",
}


def make(name: str, **options: object) -> Backend:
    """Construct (without I/O) the backend registered as ``name``.

    Raises AmbleError for an unknown name, InputError for options its constructor does not take."""
    if name not in BACKENDS:
        raise AmbleError(f"unknown backend {name!r}; available: {', '.join(sorted(BACKENDS))}")
    module, cls_name = BACKENDS[name].split(":")
    cls = getattr(importlib.import_module(module), cls_name)
    signature = inspect.signature(cls)
    try:
        signature.bind(**options)
    except TypeError:
        known = [p for p in signature.parameters if p != "self"]
        unknown = sorted(set(options) - set(known)) or sorted(options)
        raise InputError(f"backend {name!r} takes no option {', '.join(unknown)}; its options: "
                         f"{', '.join(known) or 'none'}") from None
    return cls(**options)
