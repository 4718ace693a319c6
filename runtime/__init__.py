"""amble's behaviour runtime: everything above the hardware line (docs/architecture.md).

Layers, each importing only those below it: ``base`` (errors, config loading),
``behaviour`` (the paper's §3-§4.1), ``body`` (§4.2: skeleton, walk, animation, the joint
description), ``output`` (trace, report, BVH, pictures); then ``loop`` (the tick), ``builder`` (the
public ``build``; the module has another name so that ``runtime.build`` is always the
function) and ``cli``. ``runtime.build`` and ``runtime.Runtime`` are imported on first
use, so ``import runtime.behaviour`` stays light.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

if TYPE_CHECKING:
    from .builder import build
    from .loop import Runtime

__all__ = ["Runtime", "build", "__version__"]


def __getattr__(name: str) -> Any:
    if name == "build":
        from .builder import build
        return build
    if name == "Runtime":
        from .loop import Runtime
        return Runtime
    raise AttributeError(f"module 'runtime' has no attribute {name!r}")
