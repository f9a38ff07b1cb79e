"""The package's layout stays as designed: no import cycles (module-level or inside
functions), nothing imports the package root (it is lazy), and modules stay small."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1] / "src" / "robodyn"
#: the longest module allowed, lines (the project aims at about 400)
MAX_LINES = 560


def _modules() -> dict[str, Path]:
    found = {}
    for path in ROOT.rglob("*.py"):
        parts = path.relative_to(ROOT.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        found[name] = path
    return found


def _imports(name: str, path: Path, modules: dict[str, Path]) -> set[str]:
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    targets: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom):
            base = package.split(".")
            if node.level:
                base = base[: len(base) - node.level + 1]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            submodules = {f"{module}.{a.name}" for a in node.names} & set(modules)
            targets |= submodules if submodules else {module}
        elif isinstance(node, ast.Import):
            targets |= {a.name for a in node.names}
    return {t for t in targets if t in modules and t != name}


def test_no_import_cycles_and_no_import_of_the_package_root():
    modules = _modules()
    graph = {name: _imports(name, path, modules) for name, path in modules.items()}
    assert not [name for name, targets in graph.items() if "robodyn" in targets and name != "robodyn"]
    # a package's own __init__ importing its submodules is an arrow down, not a cycle
    graph = {name: {t for t in targets if not t.startswith(name + ".")} for name, targets in graph.items()}
    state: dict[str, int] = {}

    def visit(node: str, trail: list[str]) -> None:
        state[node] = 1
        for target in graph[node]:
            assert state.get(target) != 1, " -> ".join(trail + [node, target])
            if target not in state:
                visit(target, trail + [node])
        state[node] = 2

    for node in graph:
        if node not in state:
            visit(node, [])


def test_modules_stay_small():
    long = {name: n for name, path in _modules().items()
            if (n := len(path.read_text(encoding="utf-8").splitlines())) > MAX_LINES}
    assert not long, long


def test_the_library_never_imports_the_command_line():
    # robodyn.cli is the application above the library (issue 18): no arrow from below up to it
    modules = _modules()
    assert "robodyn.cli.commands" in modules  # the package this test is about exists
    up = {name: sorted(t for t in _imports(name, path, modules) if t == "robodyn.cli" or t.startswith("robodyn.cli."))
          for name, path in modules.items()
          if not (name == "robodyn.cli" or name.startswith("robodyn.cli.") or name == "robodyn.__main__")}
    assert not {name: targets for name, targets in up.items() if targets}


def test_the_library_never_imports_the_reproduction():
    # robodyn.reproduction (the paper's run and its report) stands above the library too
    modules = _modules()
    assert "robodyn.reproduction.reproduce" in modules
    above = ("robodyn.cli", "robodyn.reproduction", "robodyn.__main__")
    up = {name: sorted(t for t in _imports(name, path, modules) if t.startswith("robodyn.reproduction"))
          for name, path in modules.items() if not any(name == a or name.startswith(a + ".") for a in above)}
    assert not {name: targets for name, targets in up.items() if targets}


def test_the_signal_pipeline_is_below_every_model_and_protocol():
    # robodyn.signals (filtering, discretisation, friction columns) is used in one direction
    modules = _modules()
    assert {"robodyn.signals.filtering", "robodyn.signals.discretisation", "robodyn.signals.friction"} <= set(modules)
    below = ("robodyn.models", "robodyn.protocols", "robodyn.identification", "robodyn.evaluation",
             "robodyn.export", "robodyn.cli", "robodyn.reproduction")
    up = {name: sorted(t for t in _imports(name, path, modules) if any(t == b or t.startswith(b + ".") for b in below))
          for name, path in modules.items() if name.startswith("robodyn.signals")}
    assert not {name: targets for name, targets in up.items() if targets}
