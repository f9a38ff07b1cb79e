"""The package's layout stays as designed: no import cycles (module-level or inside
functions), nothing imports the package root (it is lazy), and modules stay small."""

from __future__ import annotations

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1] / "src" / "robodyn"
#: the longest module allowed, lines
MAX_LINES = 400
#: the longest function allowed, lines from its ``def`` to its last line (docstring included)
MAX_FUNCTION_LINES = 80
#: Modules and functions allowed over the limits, at their size when they were let in: they
#: may shrink (then leave this list), never grow. None today.
OVERSIZE_MODULES: dict[str, int] = {}
OVERSIZE_FUNCTIONS: dict[str, int] = {}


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


def _over(sizes: dict[str, int], limit: int, allowed: dict[str, int]) -> dict[str, str]:
    """What breaks the size rule: over ``limit`` and not allowed, grown past its allowance,
    or allowed though no longer over (the allowance should go)."""
    wrong = {name: f"{n} lines, more than {limit}" for name, n in sizes.items()
             if n > limit and name not in allowed}
    wrong |= {name: f"{sizes[name]} lines, grown past its allowance of {most}" for name, most in allowed.items()
              if name in sizes and sizes[name] > most}
    wrong |= {name: f"{sizes.get(name, 0)} lines, no longer over {limit}: drop it from the allowance"
              for name in allowed if sizes.get(name, 0) <= limit}
    return wrong


def _function_sizes(name: str, path: Path) -> dict[str, int]:
    """``module:Class.function`` -> lines from the ``def`` to the function's last line."""
    sizes: dict[str, int] = {}

    def walk(node: ast.AST, prefix: str) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)):
                qualified = f"{prefix}{child.name}"
                sizes[f"{name}:{qualified}"] = child.end_lineno - child.lineno + 1
                walk(child, qualified + ".")
            elif isinstance(child, ast.ClassDef):
                walk(child, f"{prefix}{child.name}.")
            else:
                walk(child, prefix)

    walk(ast.parse(path.read_text(encoding="utf-8")), "")
    return sizes


def test_modules_stay_small():
    sizes = {name: len(path.read_text(encoding="utf-8").splitlines()) for name, path in _modules().items()}
    assert not _over(sizes, MAX_LINES, OVERSIZE_MODULES)


def test_functions_stay_small():
    sizes = {key: n for name, path in _modules().items() for key, n in _function_sizes(name, path).items()}
    assert not _over(sizes, MAX_FUNCTION_LINES, OVERSIZE_FUNCTIONS)


def test_the_size_rule_sees_a_long_function_a_grown_allowance_and_a_stale_one(tmp_path):
    module = tmp_path / "m.py"
    module.write_text("class A:\n    def f(self):\n" + "        x = 1\n" * 5 + "\ndef g():\n    pass\n",
                      encoding="utf-8")
    sizes = _function_sizes("m", module)
    assert sizes == {"m:A.f": 6, "m:g": 2}
    assert set(_over(sizes, 5, {})) == {"m:A.f"}
    assert "grown" in _over(sizes, 5, {"m:A.f": 5})["m:A.f"]
    assert _over(sizes, 5, {"m:A.f": 6}) == {}
    assert "drop it" in _over(sizes, 5, {"m:A.f": 6, "m:g": 9})["m:g"]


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


#: Function-level imports allowed without a ``# deferred:`` comment, per module; none today.
UNSAID_DEFERRALS: dict[str, int] = {}


def _function_level_imports(path: Path) -> list[tuple[int, str]]:
    """(line, source) of every import inside a function, its source lines joined."""
    text = path.read_text(encoding="utf-8")
    lines = text.splitlines()
    found = []

    def walk(node: ast.AST, inside: bool) -> None:
        for child in ast.iter_child_nodes(node):
            if inside and isinstance(child, (ast.Import, ast.ImportFrom)):
                found.append((child.lineno, " ".join(lines[child.lineno - 1:child.end_lineno])))
            walk(child, inside or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)))

    walk(ast.parse(text), False)
    return found


def test_every_function_level_import_says_why_it_is_deferred():
    # an import inside a function hides who depends on whom; it is there only to defer a heavy
    # or optional dependency (or to stay within the CLI's signal handlers), and says so
    unsaid: dict[str, list[str]] = {}
    for name, path in _modules().items():
        missing = [f"{line}: {source.strip()}" for line, source in _function_level_imports(path)
                   if not re.search(r"#\s*deferred:\s*\S", source)]
        if len(missing) > UNSAID_DEFERRALS.get(name, 0):
            unsaid[name] = missing
    assert not unsaid, unsaid


def test_the_function_level_import_check_sees_an_unsaid_import(tmp_path):
    module = tmp_path / "m.py"
    module.write_text("import os\n\ndef f():\n    import json\n    from . import x  # deferred: x\n"
                      "    return json\n", encoding="utf-8")
    found = _function_level_imports(module)
    assert [line for line, _ in found] == [4, 5]
    assert [bool(re.search(r"#\s*deferred:\s*\S", source)) for _, source in found] == [False, True]
