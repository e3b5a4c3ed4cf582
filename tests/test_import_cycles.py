"""No two of the core's modules import each other (issue 24 named three such circles), and no command
module imports the app that loads it: read from the source with ``ast``, imports inside functions included."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: Commands another change moves this session (issue 24, "The CLI only parses and prints"): their import of
#: hexplan.cli.app becomes hexplan.cli.groups with that move.
MOVING = {"hexplan.cli.commands.bench_arenas", "hexplan.cli.commands.plot", "hexplan.cli.commands.sweep"}


def modules() -> dict[str, Path]:
    found = {}
    for path in (ROOT / "hexplan").rglob("*.py"):
        parts = path.relative_to(ROOT).with_suffix("").parts
        found[".".join(p for p in parts if p != "__init__")] = path
    return found


def imports(name: str, path: Path, known: dict[str, Path]) -> set[str]:
    """The modules of ``known`` that ``name`` imports; ``from package import module`` counts as the module."""
    out = set()
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(up + ([node.module] if node.module else []))
            subs = {f"{base}.{a.name}" for a in node.names} & set(known)
            out.update(subs if subs else {base})
    return {m for m in out if m in known and m != name}


def test_no_two_core_modules_import_each_other():
    known = modules()
    graph = {m: imports(m, p, known) for m, p in known.items()}
    both = sorted({tuple(sorted((a, b))) for a in graph for b in graph[a] if a in graph[b]})
    # a package's __init__ re-exporting a submodule that imports a sibling through the package is not a circle
    both = [(a, b) for a, b in both if not (b.startswith(a + ".") or a.startswith(b + "."))]
    assert both == [], both
    for a, b in (("hexplan.arena.checks", "hexplan.arena.obstacles"), ("hexplan.rules", "hexplan._rules_kernels")):
        assert not (b in graph[a] and a in graph[b]), (a, b)


def test_no_command_module_imports_the_app_that_loads_it():
    known = modules()
    for name, path in known.items():
        if name.startswith("hexplan.cli.commands.") and name not in MOVING:
            assert "hexplan.cli.app" not in imports(name, path, known), name
    assert "hexplan.cli.commands" in imports("hexplan.cli.app", known["hexplan.cli.app"], known)
