"""The import graph of ``server``: packages import downwards only, no package cycle,
and no package imports another's ``_private`` modules or names (DESIGN §2).

Every ``import`` and ``from ... import`` counts, including those inside functions and
under ``if TYPE_CHECKING:`` (a deferred import is still a dependency); relative
imports are resolved. A package may import any package of a lower layer and, within
its own layer, any package that does not import it back (no cycle).

The layers read DESIGN §2's order ("acquisition/features/mtu/dynamics/control ->
intent/kernels -> training -> task/protocol -> metrics/analysis -> runtime/storage ->
api/viz/cli") with these placements, each because of an import the design wants:

- ``protocol``, ``metrics`` and ``storage`` import no other package of ``server``; they
  sit just above the numerical core, because training reads bounds, start files and
  the channel map (protocol), recorded sessions (storage) and SPARC (metrics);
- ``cluster`` (tasks on Dask) imports no other package of ``server``; analysis and the
  in-silico study run their work through it;
- ``modelfile`` (the trained-model files and ``make_controller``) sits between the
  methods and their training, so that neither needs to import upwards;
- ``participants`` (the virtual participant) sits with ``task``, whose cue it follows;
- ``viz`` sits with ``analysis``, which draws its report figures with it;
- ``demo`` (the in-silico study) sits with ``api`` and ``cli`` at the top.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1] / "server"

LAYERS: tuple[frozenset[str], ...] = (
    frozenset({"acquisition", "features", "mtu", "dynamics", "control"}),
    frozenset({"protocol", "metrics", "storage", "cluster"}),
    frozenset({"intent", "kernels"}),
    frozenset({"modelfile"}),
    frozenset({"training"}),
    frozenset({"task", "participants"}),
    frozenset({"analysis", "viz"}),
    frozenset({"runtime"}),
    frozenset({"api", "demo", "cli"}),
)


@dataclass(frozen=True, slots=True)
class Import:
    """One imported module (dotted, absolute) and name (None for ``import x``)."""

    file: str
    line: int
    module: str
    name: str | None


def _module_of(path: Path, root: Path) -> list[str]:
    parts = [root.name, *path.relative_to(root).with_suffix("").parts]
    return parts[:-1] if parts[-1] == "__init__" else parts


def imports(root: Path) -> list[Import]:
    """Every import of every module under ``root`` (a package directory)."""
    found: list[Import] = []
    for path in sorted(root.rglob("*.py")):
        rel = str(path.relative_to(root.parent))
        here = _module_of(path, root)
        package = here if path.name == "__init__.py" else here[:-1]
        for node in ast.walk(ast.parse(path.read_text(), filename=rel)):
            if isinstance(node, ast.Import):
                found += [Import(rel, node.lineno, a.name, None) for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package[: len(package) - node.level + 1]
                    module = ".".join([*base, *([node.module] if node.module else [])])
                else:
                    module = node.module or ""
                found += [Import(rel, node.lineno, module, a.name) for a in node.names]
    return found


def _private(part: str) -> bool:
    return part.startswith("_") and not part.startswith("__")


def problems(root: Path, layers: tuple[frozenset[str], ...]) -> list[str]:
    """What breaks the rules, one line each (empty: the graph is layered)."""
    top = root.name
    level = {p: i for i, layer in enumerate(layers) for p in layer}
    packages = sorted(p.name for p in root.iterdir() if p.is_dir() and (p / "__init__.py").exists())
    out = [f"package {p}: in no layer (add it to LAYERS)" for p in packages if p not in level]
    edges: dict[str, set[str]] = {}
    for imp in imports(root):
        parts = imp.module.split(".")
        src = Path(imp.file).parts[1]
        if parts[0] != top or len(parts) < 2 or parts[1] == src or src.endswith(".py"):
            continue
        dst = parts[1]
        where = f"{imp.file}:{imp.line}"
        shown = imp.module + (f" import {imp.name}" if imp.name else "")
        if any(_private(p) for p in parts[2:]) or (imp.name and _private(imp.name)):
            out.append(f"{where}: {src} imports a private part of {dst} ({shown})")
        if src in level and dst in level and level[dst] > level[src]:
            out.append(f"{where}: {src} imports upwards from {dst} ({shown})")
        edges.setdefault(src, set()).add(dst)
    out += [f"package cycle: {' -> '.join(c)}" for c in _cycles(edges)]
    return out


def _cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """One cycle through each package that reaches itself (shortest, by BFS)."""
    found: list[list[str]] = []
    seen: set[frozenset[str]] = set()
    for start in sorted(edges):
        paths = [[start]]
        while paths:
            nxt = []
            for path in paths:
                for n in sorted(edges.get(path[-1], ())):
                    if n == start:
                        key = frozenset(path)
                        if key not in seen:
                            seen.add(key)
                            found.append([*path, start])
                    elif n not in path:
                        nxt.append([*path, n])
            paths = [] if any(c[0] == start for c in found) else nxt
    return found


def test_server_imports_downwards_only_without_cycles_or_private_imports() -> None:
    assert problems(ROOT, LAYERS) == []


def _tree(root: Path, files: dict[str, str]) -> Path:
    for name, text in files.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    return root


def test_the_check_finds_cycles_upward_and_private_imports(tmp_path: Path) -> None:
    root = _tree(
        tmp_path / "pkg",
        {
            "__init__.py": "",
            "low/__init__.py": "from pkg.low._impl import f\n",
            "low/_impl.py": "def f():\n    from pkg.high import g  # deferred, still counted\n",
            "high/__init__.py": "from ._x import g\n",
            "high/_x.py": "from pkg.low import _impl\nfrom pkg.low._impl import f\ng = f\n",
            "mid/__init__.py": "from ..low import f\n",
            "stray/__init__.py": "",
        },
    )
    layers = (frozenset({"low"}), frozenset({"mid"}), frozenset({"high"}))
    found = problems(root, layers)
    assert "package stray: in no layer (add it to LAYERS)" in found
    assert any(p.startswith("pkg/low/_impl.py:2: low imports upwards from high") for p in found), (
        found
    )
    assert "pkg/high/_x.py:1: high imports a private part of low (pkg.low import _impl)" in found
    assert "pkg/high/_x.py:2: high imports a private part of low (pkg.low._impl import f)" in found
    assert "package cycle: high -> low -> high" in found
    # the relative import of mid resolves to pkg.low: downwards and public, no problem
    assert not any(p.startswith("pkg/mid") for p in found), found
    # the package's own private modules are its own business
    assert not any(p.startswith("pkg/low/__init__.py") for p in found), found


def test_a_cycle_within_one_layer_is_found(tmp_path: Path) -> None:
    root = _tree(
        tmp_path / "pkg",
        {
            "__init__.py": "",
            "a/__init__.py": "import pkg.b\n",
            "b/__init__.py": "from pkg.c import x\n",
            "c/__init__.py": "x = 1\n\ndef f():\n    import pkg.a\n",
        },
    )
    assert problems(root, (frozenset({"a", "b", "c"}),)) == ["package cycle: a -> b -> c -> a"]
