"""The layers of docs/architecture.md, checked on the source: no import runs up a layer.

Every import in runtime/, drivers/ and sim/ counts, the lazy ones inside functions too
(they run when that path is taken). Packages are ranked; a module may import its own
package and those ranked below it only. A strict rank leaves no room for a cycle
between packages.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
# Lowest first. "runtime" is the modules directly in runtime/ (the loop, the builder, check) but the CLI, which
# stands on everything, amble serve's server included.
LAYERS = ("runtime.base", "runtime.behaviour", "runtime.body", "runtime.output", "drivers", "drivers.dynamixel",
          "sim", "runtime", "runtime.serve", "runtime.cli")
# The tick meets the body only through the Backend protocol: never a particular backend, never the CLI or a server.
LOOP_MAY_NOT = ("sim", "drivers.dynamixel", "drivers.registry", "runtime.cli", "runtime.builder", "runtime.check",
                "runtime.serve")
HEAVY = ("pybullet", "dynamixel_sdk", "serial", "matplotlib")


def modules() -> dict[str, Path]:
    out = {}
    for top in ("runtime", "drivers", "sim"):
        for path in sorted((ROOT / top).rglob("*.py")):
            parts = path.relative_to(ROOT).with_suffix("").parts
            out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return out


MODULES = modules()


def package_of(module: str) -> str:
    """The layer a module belongs to: the longest LAYERS entry that is the module or its package."""
    is_package = MODULES.get(module, Path()).name == "__init__.py"
    own = module if is_package else module.rpartition(".")[0] or module
    return max((p for p in LAYERS if module == p or own == p or own.startswith(p + ".")), key=len, default=own)


def imports(module: str) -> list[tuple[int, str]]:
    """(line, imported module) for every import in the module, relative ones resolved."""
    path = MODULES[module]
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                name = ".".join(base + ([node.module] if node.module else []))
            else:
                name = node.module or ""
            # "from runtime.base import config" imports the module runtime.base.config
            found += [(node.lineno, f"{name}.{a.name}" if f"{name}.{a.name}" in MODULES else name) for a in node.names]
    return [(line, name) for line, name in found if name.split(".")[0] in ("runtime", "drivers", "sim")]


def violations() -> list[str]:
    bad = []
    for module in MODULES:
        mine = LAYERS.index(package_of(module))
        for line, target in imports(module):
            theirs = package_of(target)
            if LAYERS.index(theirs) > mine:
                bad.append(f"{module}:{line}: {package_of(module)} imports {target} "
                           f"({theirs}, a higher layer)")
            if module == "runtime.loop" and any(target == p or target.startswith(p + ".") for p in LOOP_MAY_NOT):
                bad.append(f"{module}:{line}: the tick imports {target}")
    return bad


def test_every_module_belongs_to_a_layer() -> None:
    assert all(package_of(m) in LAYERS for m in MODULES), [m for m in MODULES if package_of(m) not in LAYERS]


def test_no_import_runs_up_a_layer() -> None:
    assert violations() == []


def test_the_check_sees_an_import_that_runs_up(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # The checker on a body module that imports a driver, and a loop that imports the sim: both reported.
    body = tmp_path / "walk.py"
    body.write_text("from drivers.backend import JointState\n")
    loop = tmp_path / "loop.py"
    loop.write_text("def f():\n    from sim.backend import SimBackend\n")
    monkeypatch.setitem(MODULES, "runtime.body.walk", body)
    monkeypatch.setitem(MODULES, "runtime.loop", loop)
    found = violations()
    assert any("runtime.body imports drivers.backend" in v for v in found)
    assert any("the tick imports sim.backend" in v for v in found)


def test_the_behaviour_and_body_layers_import_no_simulator_servo_sdk_or_plotting() -> None:
    light = [m for m in MODULES if package_of(m) in ("runtime.base", "runtime.behaviour", "runtime.body")]
    light += ["runtime.loop", "runtime.builder", "drivers.registry", "drivers.record"]
    code = ("import sys\n" + "".join(f"import {m}\n" for m in light)
            + f"print(' '.join(m for m in {HEAVY!r} if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "", f"imported: {out.stdout.strip()}"
