"""The package's layering, checked from one declared layer order.

``LAYERS`` lists magswim's units bottom-up (a unit is a subpackage or a top-level module of
``src/magswim``); units in one tuple share a layer. The rules, all generated from that one list:

* a unit imports only units of lower layers (nothing upward, nothing sideways within a layer);
* no unit imports another unit's private module (a name starting with ``_``, such as
  ``model._core``); the private top-level modules of the base layer (``_validate``, ``_json``,
  ``_jit``, ``_compile``) are the whole package's shared helpers;
* every unit in the source tree is declared;
* physics never imports a GUI, plotting or hardware library.

Every import form counts: ``import magswim.x.y``, ``from magswim.x import y``, ``from ..x import
y``, ``from .. import x`` and imports inside functions.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "magswim"

LAYERS: list[tuple[str, ...]] = [
    ("__init__", "_validate", "_json", "_jit", "_compile"),
    ("hydro",),
    ("model",),
    ("fields",),
    ("simulate",),
    ("presets",),
    ("analysis", "geometry", "sweeps"),
    ("design", "planning"),
    ("config", "warmup"),
    ("lab",),
    ("plotting",),
    ("reproduce",),
    ("cli",),
]
LEVEL = {u: i for i, layer in enumerate(LAYERS) for u in layer}
BASE = set(LAYERS[0])

PHYSICS = ["hydro", "model", "fields", "simulate", "geometry", "analysis", "design", "planning",
           "sweeps"]
FORBIDDEN_LIBS = {"matplotlib", "cv2", "serial", "click", "rich", "magpylib", "starlette",
                  "uvicorn", "playwright"}


def _unit_of(path: Path, src: Path) -> str:
    return path.relative_to(src).parts[0].removesuffix(".py")


def imports(path: Path, src: Path) -> list[tuple[str, list[str], int]]:
    """``(kind, dotted target inside magswim as parts, line)`` for every import of ``path``.

    ``kind`` is ``"lib"`` (a third-party or standard module: parts hold its dotted name) or
    ``"own"`` (a magswim module: parts are the path below ``magswim``, with an imported name
    appended when ``from X import name`` may name a module)."""
    tree = ast.parse(path.read_text())
    pkg = list(path.relative_to(src).parts[:-1])  # the file's package below magswim
    found: list[tuple[str, list[str], int]] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                parts = a.name.split(".")
                if parts[0] == "magswim":
                    found.append(("own", parts[1:], node.lineno))
                else:
                    found.append(("lib", parts, node.lineno))
        elif isinstance(node, ast.ImportFrom):
            if node.level == 0:
                parts = (node.module or "").split(".")
                if parts[0] != "magswim":
                    found.append(("lib", parts, node.lineno))
                    continue
                base = parts[1:]
            else:
                up = node.level - 1
                if up > len(pkg):
                    raise AssertionError(f"{path}: relative import above magswim")
                base = pkg[:len(pkg) - up] + ((node.module or "").split(".")
                                              if node.module else [])
            for a in node.names:
                # `from X import name`: name may be a module of X (a submodule or a unit)
                found.append(("own", [*base, a.name], node.lineno))
    return found


def violations(src: Path) -> list[str]:
    """Every breach of the rules in the tree ``src`` (a ``magswim`` package directory)."""
    bad: list[str] = []
    for f in sorted(src.rglob("*.py")):
        unit = _unit_of(f, src)
        rel = f.relative_to(src)
        if unit not in LEVEL:
            bad.append(f"{rel}: unit {unit!r} is not declared in LAYERS")
            continue
        for kind, parts, line in imports(f, src):
            where = f"{rel}:{line}"
            if kind == "lib":
                if unit in PHYSICS and parts[0] in FORBIDDEN_LIBS:
                    bad.append(f"{where}: physics imports {'.'.join(parts)}")
                continue
            if not parts:
                continue
            target = parts[0]
            if target == unit:
                continue
            if target not in LEVEL:
                # a name of magswim's __init__ (``from .. import __version__``) is fine
                if not target.startswith("_"):
                    bad.append(f"{where}: imports unknown unit {target!r}")
                continue
            if target not in BASE and LEVEL[target] >= LEVEL[unit]:
                side = "sideways" if LEVEL[target] == LEVEL[unit] else "upward"
                bad.append(f"{where}: {unit} imports {target} ({side})")
            if target not in BASE and any(p.startswith("_") for p in parts[1:-1]):
                bad.append(f"{where}: {unit} imports the private module "
                           f"{'.'.join(parts[:-1])}")
            elif target not in BASE and len(parts) >= 2 and parts[-1].startswith("_") and \
                    (src.joinpath(*parts).with_suffix(".py").exists()
                     or src.joinpath(*parts).is_dir()):
                bad.append(f"{where}: {unit} imports the private module {'.'.join(parts)}")
    return bad


def test_the_layer_order_holds():
    bad = violations(SRC)
    assert not bad, "\n".join(bad)


def test_every_declared_unit_is_declared_once():
    flat = [u for layer in LAYERS for u in layer]
    assert len(flat) == len(set(flat))


@pytest.mark.parametrize("source, expected", [
    ("from ..plotting import x\n", "model imports plotting (upward)"),
    ("from .. import cli\n", "model imports cli (upward)"),
    ("import magswim.simulate.api\n", "model imports simulate (upward)"),
    ("from magswim.lab import runner\n", "model imports lab (upward)"),
    ("def f():\n    from ..fields import program\n", "model imports fields (upward)"),
    ("import matplotlib.pyplot as plt\n", "physics imports matplotlib.pyplot"),
    ("from ..hydro._secret import k\n", "model imports the private module hydro._secret"),
    ("from ..hydro import _secret\n", "model imports the private module hydro._secret"),
])
def test_the_check_can_fail(tmp_path, source, expected):
    src = tmp_path / "magswim"
    (src / "model").mkdir(parents=True)
    (src / "hydro").mkdir()
    (src / "__init__.py").write_text("")
    (src / "hydro" / "__init__.py").write_text("")
    (src / "hydro" / "_secret.py").write_text("k = 1\n")
    (src / "model" / "__init__.py").write_text("")
    (src / "model" / "bad.py").write_text(source)
    found = violations(src)
    assert any(expected in b for b in found), found


def test_sideways_and_undeclared_units_are_caught(tmp_path):
    src = tmp_path / "magswim"
    for u in ("analysis", "geometry", "newthing"):
        (src / u).mkdir(parents=True)
        (src / u / "__init__.py").write_text("")
    (src / "__init__.py").write_text("")
    (src / "analysis" / "a.py").write_text("from ..geometry import loops\n")
    found = violations(src)
    assert any("analysis imports geometry (sideways)" in b for b in found), found
    assert any("'newthing' is not declared" in b for b in found), found


def test_allowed_forms_pass(tmp_path):
    src = tmp_path / "magswim"
    for u in ("model", "simulate"):
        (src / u).mkdir(parents=True)
        (src / u / "__init__.py").write_text("")
    (src / "__init__.py").write_text("")
    (src / "model" / "kernels.py").write_text("")
    (src / "simulate" / "_core.py").write_text("")
    (src / "simulate" / "a.py").write_text(
        "from ..model.kernels import rhs\nfrom .._validate import require_int\n"
        "from . import _core\nfrom ._core import x\nfrom .. import __version__\n"
        "import numpy as np\n")
    assert violations(src) == []


# ------------------------------------------------------------------ inside a unit: no circle
def _module_of(parts: list[str], src: Path) -> str | None:
    """The magswim module that the import target ``parts`` names: ``a.b.c`` when
    ``a/b/c.py`` exists, the package ``a.b`` (its ``__init__``) when ``a/b`` is a directory,
    else the target without its last part (an imported name)."""
    for cut in (len(parts), len(parts) - 1):
        if cut <= 0:
            return None
        p = src.joinpath(*parts[:cut])
        if p.with_suffix(".py").exists() or p.is_dir():
            return ".".join(parts[:cut])
    return None


def module_cycles(src: Path) -> list[list[str]]:
    """Circles of imports between the modules of one unit (every import form counts, those
    inside functions too): each as the list of modules along it."""
    graph: dict[str, set[str]] = {}
    for f in sorted(src.rglob("*.py")):
        rel = f.relative_to(src).with_suffix("")
        parts = list(rel.parts)
        me = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        unit = parts[0]
        graph.setdefault(me, set())
        for kind, target, _ in imports(f, src):
            if kind != "own" or not target or target[0] != unit:
                continue
            mod = _module_of(target, src)
            if mod is not None and mod != me:
                graph[me].add(mod)
    cycles, state, stack = [], {}, []

    def visit(n: str) -> None:
        state[n] = 1
        stack.append(n)
        for m in sorted(graph.get(n, ())):
            if state.get(m) == 1:
                cycles.append(stack[stack.index(m):] + [m])
            elif m not in state:
                visit(m)
        stack.pop()
        state[n] = 2

    for n in sorted(graph):
        if n not in state:
            visit(n)
    return cycles


def test_no_circle_inside_a_unit():
    found = module_cycles(SRC)
    assert not found, "\n".join(" -> ".join(c) for c in found)


def test_a_circle_inside_a_unit_is_caught(tmp_path):
    src = tmp_path / "magswim"
    (src / "simulate").mkdir(parents=True)
    (src / "__init__.py").write_text("")
    (src / "simulate" / "__init__.py").write_text("from .api import run\n")
    (src / "simulate" / "api.py").write_text("from .trajectory import T\n")
    (src / "simulate" / "trajectory.py").write_text(
        "def f():\n    from .api import run\n")
    (src / "simulate" / "kernels.py").write_text("from . import api\n")
    found = [" -> ".join(c) for c in module_cycles(src)]
    assert "simulate.api -> simulate.trajectory -> simulate.api" in found, found
    assert len(found) == 1, found
