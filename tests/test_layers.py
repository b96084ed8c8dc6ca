"""The packages are layers: no import runs up a layer, none goes round in a circle.

The order is docs/design.md's "Layers". Every ``import`` is counted: at the top of a module,
inside a function, and for type annotations only (under ``if TYPE_CHECKING:``).
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1] / "gaitlab"

#: Lowest first. A package may import its own modules and those of the layers below it.
LAYERS: tuple[frozenset[str], ...] = tuple(
    frozenset(layer.split())
    for layer in (
        "errors",
        "skeleton",
        "gaitlab calibration layout metadata progress timing",
        "io",
        "bags mocap run_record",
        "filters floor gait pose",
        "report simulate",
        "analyze evaluation train",
        "agreement batch",
        "demo",
        "cli",
    )
)
#: Evaluation against truth is for the demo, the benchmarks and the tests, never production.
EVALUATION_USERS = frozenset({"cli", "demo", "evaluation"})


def _package_of(module: str, root: Path = ROOT) -> str | None:
    """``gaitlab.bags.read`` → ``bags``; ``gaitlab`` → ``gaitlab`` (its ``__init__``)."""
    parts = module.split(".")
    if parts[0] != "gaitlab":
        return None
    if len(parts) == 1:
        return "gaitlab"
    name = parts[1]
    if (root / name).is_dir() or (root / f"{name}.py").is_file():
        return name
    return "gaitlab"  # a name of the package itself (``from gaitlab import __version__``)


def _module_name(path: Path, root: Path) -> str:
    rel = path.relative_to(root.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _imported(tree: ast.Module, module: str, is_package: bool) -> list[tuple[int, str]]:
    """(line, module) of every import, relative ones resolved."""
    found: list[tuple[int, str]] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = module.split(".")
                base = base if is_package else base[:-1]
                base = base[: len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            found.append((node.lineno, target))
            found += [(node.lineno, f"{target}.{a.name}") for a in node.names]
    return found


def _edges(root: Path = ROOT) -> dict[tuple[str, str], list[str]]:
    """(importing package, imported package) → where, for every import between packages."""
    edges: dict[tuple[str, str], list[str]] = {}
    for path in sorted(root.rglob("*.py")):
        module = _module_name(path, root)
        own = _package_of(module, root) if path.parent != root else (
            "gaitlab" if path.name == "__init__.py" else path.stem
        )
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for line, target in _imported(tree, module, path.name == "__init__.py"):
            other = _package_of(target, root)
            if other is None or other == own:
                continue
            if target.count(".") >= 2 and other == "gaitlab":
                continue
            where = f"{path.relative_to(root.parent)}:{line}"
            seen = edges.setdefault((str(own), other), [])
            if where not in seen:
                seen.append(where)
    return edges


def _layer(package: str) -> int:
    for i, layer in enumerate(LAYERS):
        if package in layer:
            return i
    raise AssertionError(f"package {package!r} is in no layer of tests/test_layers.py")


def test_every_package_has_a_layer() -> None:
    packages = {p.name for p in ROOT.iterdir() if p.is_dir() and (p / "__init__.py").exists()}
    packages |= {p.stem for p in ROOT.glob("*.py") if p.name != "__init__.py"}
    for package in sorted(packages):
        _layer(package)


def _upward(edges: dict[tuple[str, str], list[str]]) -> list[str]:
    return [
        f"{a} (layer {_layer(a)}) imports {b} (layer {_layer(b)}) at {', '.join(where[:3])}"
        for (a, b), where in sorted(edges.items())
        if _layer(b) >= _layer(a)
    ]


def test_no_import_runs_up_or_across_a_layer() -> None:
    wrong = _upward(_edges())
    assert not wrong, "\n".join(wrong)


def test_production_code_never_imports_the_evaluation() -> None:
    wrong = [
        f"{a} imports evaluation at {', '.join(where)}"
        for (a, b), where in sorted(_edges().items())
        if b == "evaluation" and a not in EVALUATION_USERS
    ]
    assert not wrong, "\n".join(wrong)


def test_the_check_sees_a_planted_upward_import(tmp_path: Path) -> None:
    root = tmp_path / "gaitlab"
    for package in ("bags", "analyze"):
        (root / package).mkdir(parents=True)
        (root / package / "__init__.py").write_text("")
    (root / "__init__.py").write_text("")
    (root / "bags" / "read.py").write_text(
        "from typing import TYPE_CHECKING\n"
        "if TYPE_CHECKING:\n    from gaitlab.analyze import AnalyzeConfig\n"
        "def open_session():\n    from gaitlab.floor import calibrate_from_floor\n"
    )
    (root / "floor.py").write_text("from gaitlab.bags.read import open_session\n")
    edges = _edges(root)
    assert set(edges) == {("bags", "analyze"), ("bags", "floor"), ("floor", "bags")}
    assert _upward(edges) == [
        "bags (layer 4) imports analyze (layer 7) at gaitlab/bags/read.py:3",
        "bags (layer 4) imports floor (layer 5) at gaitlab/bags/read.py:5",
    ]
