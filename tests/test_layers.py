"""The import structure of the three packages: no cycles (imports inside functions count), `twin`
and `dialogue` know nothing of each other or of `control`, and no module imports another module's
private names."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("twin", "dialogue", "control")


def _modules() -> dict[str, Path]:
    out = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join(parts)] = path
    return out


MODULES = _modules()


def _resolve(name: str) -> str | None:
    """The project module a dotted name lives in (its longest prefix that is a module)."""
    parts = name.split(".")
    for k in range(len(parts), 0, -1):
        candidate = ".".join(parts[:k])
        if candidate in MODULES:
            return candidate
    return None


def _imports(module: str) -> list[tuple[str, str | None, int]]:
    """(imported module, imported name or None, line) for every import in the file, at any depth."""
    path = MODULES[module]
    tree = ast.parse(path.read_text(), str(path))
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                target = _resolve(alias.name)
                if target:
                    found.append((target, None, node.lineno))
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(anchor + ([base] if base else []))
            for alias in node.names:
                submodule = f"{base}.{alias.name}"
                if submodule in MODULES:
                    found.append((submodule, None, node.lineno))
                elif _resolve(base):
                    found.append((_resolve(base), alias.name, node.lineno))
    return found


def _graph() -> dict[str, set[str]]:
    graph = {m: set() for m in MODULES}
    for module in MODULES:
        for target, _, _ in _imports(module):
            if target != module and not module.startswith(target + "."):  # a package's own __init__
                graph[module].add(target)
    return graph


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                return stack[stack.index(nxt):] + [nxt]
            if nxt not in state:
                found = visit(nxt)
                if found:
                    return found
        stack.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state:
            found = visit(node)
            if found:
                return found
    return None


def test_the_packages_are_found():
    assert {"control.closed_loop.session", "dialogue.protocol", "twin.runtime"} <= set(MODULES)


def test_no_import_cycles_including_imports_inside_functions():
    cycle = _cycle(_graph())
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


@pytest.mark.parametrize(("low", "forbidden"), [("twin", ("control", "dialogue")), ("dialogue", ("control", "twin"))])
def test_lower_packages_never_import_upward_or_sideways(low, forbidden):
    bad = [f"{m} imports {t} (line {line})" for m in MODULES if m.split(".")[0] == low
           for t, _, line in _imports(m) if t.split(".")[0] in forbidden]
    assert not bad, "\n".join(bad)


def test_no_module_imports_another_modules_private_names():
    bad = []
    for module in MODULES:
        for target, name, line in _imports(module):
            if target != module and name is not None and name.startswith("_") and not name.startswith("__"):
                bad.append(f"{module} line {line}: from {target} import {name}")
    assert not bad, "\n".join(bad)


def test_no_module_reads_another_modules_private_attributes():
    """``import control.interview.env as e; e._cohort`` is the same leak as importing the name."""
    bad = []
    for module, path in MODULES.items():
        tree = ast.parse(path.read_text(), str(path))
        aliases = {}
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                for alias in node.names:
                    if _resolve(alias.name):
                        aliases[alias.asname or alias.name.split(".")[0]] = alias.name
            elif isinstance(node, ast.ImportFrom) and node.module:
                for alias in node.names:
                    if f"{node.module}.{alias.name}" in MODULES:
                        aliases[alias.asname or alias.name] = f"{node.module}.{alias.name}"
        for node in ast.walk(tree):
            if (isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.startswith("__")
                    and isinstance(node.value, ast.Name) and node.value.id in aliases
                    and aliases[node.value.id] != module):
                bad.append(f"{module} line {node.lineno}: {node.value.id}.{node.attr}")
    assert not bad, "\n".join(bad)


def test_the_checker_sees_what_it_must():
    """The walker is itself checked: a function-level import and a private name are both seen."""
    imports = _imports("control.interview.env")
    assert any(t == "control.interview.batched" for t, _, _ in imports)
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}}
    assert _cycle(graph) == ["a", "b", "c", "a"]


CONTROL_LAYERS = ("control.interview", "control.learners", "control.closed_loop", "control.experiments", "control.cli")


def _layer(module: str) -> int | None:
    return next((k for k, layer in enumerate(CONTROL_LAYERS) if module == layer or module.startswith(layer + ".")), None)


def test_control_layers_import_one_way_only():
    """The interview problem <- learners <- closed loop <- experiments <- command line."""
    bad = []
    for module in MODULES:
        low = _layer(module)
        if low is None:
            continue
        for target, _, line in _imports(module):
            high = _layer(target)
            if high is not None and high > low:
                bad.append(f"{module} (line {line}) imports {target}, a layer above it")
    assert not bad, "\n".join(bad)
    assert all(_layer(m) is not None for m in MODULES if m.startswith("control.") and m.count(".") >= 2)
