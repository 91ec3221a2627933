"""The package's layering, read from the source: no import cycle, no function-local import of a
project module, clients through the front door (DESIGN section 2).

`python -m tests.test_layers` prints the import graph's cycles and the function-local imports.
"""
from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("framework", "strategies", "ablations", "paper_figures")


def project_modules() -> dict[str, Path]:
    modules = {}
    for package in PACKAGES:
        for path in (ROOT / package).rglob("*.py"):
            parts = path.relative_to(ROOT).with_suffix("").parts
            modules[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return modules


def _imported(node: ast.Import | ast.ImportFrom, module: str, is_package: bool, modules: dict) -> set[str]:
    """The project modules an import statement loads (the deepest existing module of each name)."""
    if isinstance(node, ast.Import):
        names = [a.name for a in node.names]
    else:
        base = module if is_package else module.rpartition(".")[0]
        for _ in range(max(node.level - 1, 0)):
            base = base.rpartition(".")[0]
        source = (f"{base}.{node.module}" if node.module else base) if node.level else node.module
        # `from pkg import sub` loads pkg.sub when sub is a module, else pkg itself
        names = [f"{source}.{a.name}" if f"{source}.{a.name}" in modules else source for a in node.names]
    found = set()
    for name in names:
        while name and name not in modules:
            name = name.rpartition(".")[0]
        if name and name.split(".")[0] in PACKAGES:
            found.add(name)
    return found


def import_graph() -> tuple[dict[str, set[str]], dict[str, list[str]]]:
    """(module -> the project modules it imports at module level, module -> its function-local ones)."""
    modules = project_modules()
    top, local = {}, {}
    for name, path in modules.items():
        tree = ast.parse(path.read_text())
        in_functions = {id(n) for f in ast.walk(tree) if isinstance(f, (ast.FunctionDef, ast.AsyncFunctionDef))
                        for n in ast.walk(f) if isinstance(n, (ast.Import, ast.ImportFrom))}
        top[name], local[name] = set(), []
        for node in ast.walk(tree):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                imported = _imported(node, name, path.name == "__init__.py", modules) - {name}
                if id(node) in in_functions:
                    local[name] += sorted(imported)
                else:
                    # a module importing its own package's __init__ (`from pkg import sub`) is no cycle
                    top[name] |= {m for m in imported if not name.startswith(m + ".")}
    return top, {k: v for k, v in local.items() if v}


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan's algorithm)."""
    index, low, stack, on_stack, found = {}, {}, [], set(), []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def imports_of(graph, module: str) -> set[str]:
    """Every project module `module` imports, directly or through others."""
    seen, todo = set(), [module]
    while todo:
        for m in graph.get(todo.pop(), ()):
            if m not in seen:
                seen.add(m)
                todo.append(m)
    return seen


GRAPH, LOCAL = import_graph()
ALL_IMPORTS = {m: GRAPH[m] | set(LOCAL.get(m, ())) for m in GRAPH}  # a function-local import closes a cycle too


def test_the_walker_sees_a_cycle_and_a_local_import(tmp_path):
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert cycles(graph) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": set()}) == []
    assert "framework.train" in GRAPH["framework.runner"]  # the walker reads real imports


def test_no_import_cycle_anywhere():
    assert cycles(ALL_IMPORTS) == []


def test_no_function_local_import_of_a_project_module():
    assert LOCAL == {}


def test_the_layers_import_downwards_only():
    assert not {"framework.train", "framework.runner", "framework.build", "framework.api", "framework.cli"} & \
        imports_of(GRAPH, "framework.config")
    assert "framework.config" not in GRAPH["framework.train"]          # the loop composes nothing
    assert not imports_of(GRAPH, "framework.results") - {"framework.errors"}  # run-directory I/O only
    for module, imported in GRAPH.items():
        if module.startswith(("framework", "strategies")):
            assert not {m for m in imported if m.startswith(("ablations", "paper_figures"))}, module


def test_clients_use_the_front_door_only():
    for module, imported in GRAPH.items():
        if module.startswith(("ablations", "paper_figures")):
            inside = {m for m in imported if m.startswith("framework")}
            assert inside <= {"framework.api"}, (module, inside)


if __name__ == "__main__":
    print(f"cycles: {len(cycles(ALL_IMPORTS))}", *cycles(ALL_IMPORTS), sep="\n  ")
    print(f"function-local project imports: {sum(map(len, LOCAL.values()))}")
    for module, imported in sorted(LOCAL.items()):
        print(f"  {module}: {', '.join(imported)}")
