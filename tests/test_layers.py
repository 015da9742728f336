"""The layer rule, checked: every import (function-level ones too) points down the stack or
within its layer, and no two modules import each other, however indirectly.

    core → analysis → tasks → envs → recording → sb3 → evaluation → baselines → training
    → command line

(docs/development.md explains each layer.) The package ``nes_env`` itself registers the env
ids, so it sits with the envs; ``__main__`` modules are thin callers of the command line.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("nes_env", "baselines", "training")
LAYERS = ("core", "analysis", "tasks", "envs", "recording", "sb3", "evaluation", "baselines",
          "training", "cli")
CORE = {"params", "layout", "dynamics", "integrate", "gusts", "geometry", "files", "threads",
        "plotting", "kernel_cache", "compiled", "portable"}


def layer_of(module: str) -> str:
    """The layer a module belongs to (by its folder; a core module is directly in nes_env/)."""
    parts = module.split(".")
    if parts[-1] == "__main__":
        return "cli"
    if parts[0] in ("baselines", "training"):
        return parts[0]
    if module == "nes_env":
        return "envs"  # the package registers the env ids
    if parts[1] in CORE:
        return "core"
    if parts[1] in LAYERS:
        return parts[1]
    raise AssertionError(f"{module}: in no layer (add it to the layer list in "
                         "tests/test_layers.py and docs/development.md)")


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def project_modules() -> dict[str, Path]:
    return {_module_name(p): p for pkg in PACKAGES for p in sorted((ROOT / pkg).rglob("*.py"))}


def imports_of(module: str, path: Path, known: set[str]) -> set[str]:
    """The project modules ``module`` imports, wherever in the file the import stands."""
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[:len(package.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            # "from pkg import name" names a module when pkg.name is one
            names = [f"{target}.{a.name}" if f"{target}.{a.name}" in known else target
                     for a in node.names]
        else:
            continue
        for name in names:
            while name and name not in known:  # "import nes_env.envs.vector" → that module
                name = name.rpartition(".")[0]
            if name and name != module:
                found.add(name)
    return found


def import_graph() -> dict[str, set[str]]:
    modules = project_modules()
    known = set(modules)
    return {m: imports_of(m, p, known) for m, p in modules.items()}


def test_every_module_is_in_a_layer():
    for module in project_modules():
        layer_of(module)


def test_imports_point_down_the_stack():
    rank = {name: k for k, name in enumerate(LAYERS)}
    wrong = [f"{m} ({layer_of(m)}) imports {t} ({layer_of(t)})"
             for m, targets in import_graph().items() for t in sorted(targets)
             if rank[layer_of(t)] > rank[layer_of(m)]]
    assert not wrong, "imports against the layer order:\n" + "\n".join(wrong)


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in graph:
        if v not in index:
            visit(v)
    return out


def test_no_import_cycles():
    graph = import_graph()
    # a module importing the names its own package's __init__ re-exports is no second concern
    graph = {m: {t for t in ts if not (m.startswith(t + ".") and t in graph)}
             for m, ts in graph.items()}
    assert not _cycles(graph)


@pytest.mark.parametrize(("graph", "expected"), [
    ({"a": {"b"}, "b": {"a"}, "c": set()}, [["a", "b"]]),
    ({"a": {"b"}, "b": {"c"}, "c": set()}, []),
])
def test_the_cycle_finder_finds_cycles(graph, expected):
    assert _cycles(graph) == expected


def test_the_layer_check_sees_function_level_imports(tmp_path):
    """An upward import hidden inside a function is still found."""
    path = tmp_path / "x.py"
    path.write_text("def f():\n    from baselines.configs import named_config\n")
    assert imports_of("nes_env.tasks.x", path, {"baselines.configs"}) == {"baselines.configs"}


def test_no_private_name_crosses_modules():
    """What one module takes from another is public (no ``from x import _name``): a shared
    helper gets a public name in the module that owns it."""
    modules = project_modules()
    crossing = []
    for module, path in modules.items():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and (
                    node.level or (node.module or "").split(".")[0] in PACKAGES):
                crossing += [f"{module}: {a.name} from {node.module}" for a in node.names
                             if a.name.startswith("_") and not a.name.startswith("__")]
    assert not crossing, "\n".join(crossing)


def test_no_library_module_chooses_the_matplotlib_backend():
    """Library code draws on bare Figures (nes_env.plotting); choosing a backend is for the
    application (a notebook, the command line, a script)."""
    users = [m for m, p in project_modules().items() if "matplotlib.use(" in p.read_text()
             or "import matplotlib.pyplot" in p.read_text()]
    assert not users
