"""Print a pip constraints file that pins every dependency of pyproject.toml (the core and the
extras named on the command line) at its lower bound: ``name>=X,...`` becomes ``name==X``.

Usage: ``python .ci/lower_bounds.py test lab cluster > oldest.txt``, then
``pip install -c oldest.txt -e ".[test,lab,cluster]"``. A dependency without a lower bound is
reported on stderr and left free.
"""

from __future__ import annotations

import re
import sys
import tomllib
from pathlib import Path

_REQ = re.compile(r"^\s*([A-Za-z0-9_.\-]+)(\[[^\]]*\])?\s*(.*)$")


def lower_bounds(pyproject: Path, extras: list[str]) -> list[str]:
    """The ``name==lower`` lines of the core dependencies and of ``extras`` (self-references
    such as ``magswim[dashboard]`` are followed into the extra they name)."""
    project = tomllib.loads(pyproject.read_text())["project"]
    name = project["name"]
    optional = project.get("optional-dependencies", {})
    todo, seen, reqs = list(extras), set(), list(project.get("dependencies", []))
    while todo:
        extra = todo.pop()
        if extra in seen:
            continue
        seen.add(extra)
        if extra not in optional:
            raise SystemExit(f"extra {extra!r} is not in pyproject.toml ({sorted(optional)})")
        for req in optional[extra]:
            m = _REQ.match(req)
            if m and m.group(1) == name:
                todo += [e.strip() for e in m.group(2)[1:-1].split(",")]
            else:
                reqs.append(req)
    lines = {}
    for req in reqs:
        m = _REQ.match(req)
        pkg, spec = m.group(1).lower(), m.group(3)
        low = re.search(r">=\s*([^,;\s]+)", spec)
        if low is None:
            print(f"{pkg}: no lower bound in {req!r}; left free", file=sys.stderr)
            continue
        lines[pkg] = f"{pkg}=={low.group(1)}"
    return [lines[k] for k in sorted(lines)]


if __name__ == "__main__":
    root = Path(__file__).resolve().parent.parent
    print("\n".join(lower_bounds(root / "pyproject.toml", sys.argv[1:])))
