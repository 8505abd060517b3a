"""The package's layers import only downward, with no cycles (docs/ARCHITECTURE.md).

The import graph is read from the source (module-level and function-level imports alike), so a
deferred import cannot hide a cycle or an upward dependency.
"""
from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "mmtorchrl"
# lowest first: a module may import its own layer's modules and those of the layers before it
LAYERS = [
    ["mmtorchrl.errors", "mmtorchrl._lazy", "mmtorchrl.config_rules", "mmtorchrl.names"],
    ["mmtorchrl.physics"],
    ["mmtorchrl.envs"],
    ["mmtorchrl.controllers"],
    ["mmtorchrl.agents"],
    ["mmtorchrl.eval"],
    ["mmtorchrl.cli"],
    ["mmtorchrl.pretrained", "mmtorchrl"],  # the package's own __init__: the public names, loaded on use
]


def _module(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def import_graph() -> dict[str, set[str]]:
    """module -> the mmtorchrl modules it imports (relative imports resolved; `from pkg import name`
    counts as pkg.name when that is a module)."""
    modules = {_module(p): p for p in PACKAGE.rglob("*.py")}
    graph = {}
    for mod, path in modules.items():
        is_pkg = path.name == "__init__.py"
        deps = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                deps |= {a.name for a in node.names if a.name.startswith("mmtorchrl")}
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = mod.split(".") if is_pkg else mod.split(".")[:-1]
                    base = base[: len(base) - (node.level - 1)]
                    target = ".".join(base + ([node.module] if node.module else []))
                else:
                    target = node.module or ""
                if not target.startswith("mmtorchrl"):
                    continue
                for a in node.names:
                    deps.add(f"{target}.{a.name}" if f"{target}.{a.name}" in modules else target)
        # the names a package's __init__ exports lazily are imports too
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Constant) and isinstance(node.value, str) and node.value in modules \
                    and node.value != mod and node.value.startswith("mmtorchrl."):
                deps.add(node.value)
        graph[mod] = deps - {mod}
    return graph


def layer_of(mod: str) -> int:
    best, rank = None, -1
    for i, layer in enumerate(LAYERS):
        for prefix in layer:
            if (mod == prefix or mod.startswith(prefix + ".")) and len(prefix) > rank:
                best, rank = i, len(prefix)
    assert best is not None, f"{mod}: in no layer of tests/test_layering.py"
    return best


def test_every_module_is_in_a_layer_and_imports_only_downward():
    bad = []
    for mod, deps in sorted(import_graph().items()):
        for dep in sorted(deps):
            if layer_of(dep) > layer_of(mod):
                bad.append(f"{mod} (layer {layer_of(mod)}) imports {dep} (layer {layer_of(dep)})")
    assert not bad, "imports against the layer order:\n" + "\n".join(bad)


def find_cycles(graph: dict[str, set[str]]) -> list[str]:
    """Every cycle a depth-first walk meets, as 'a -> b -> a'; a package's __init__ and its own
    submodules referring to each other (lazy exports) do not count."""
    state, stack, cycles = {}, [], []

    def visit(m):
        state[m] = 1
        stack.append(m)
        for d in sorted(graph.get(m, ())):
            if state.get(d) == 1:
                cycles.append(" -> ".join(stack[stack.index(d):] + [d]))
            elif d not in state:
                visit(d)
        stack.pop()
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m)
    return [c for c in cycles if not _package_self_reference(c)]


def test_the_import_graph_has_no_cycle():
    cycles = find_cycles(import_graph())
    assert not cycles, "import cycles:\n" + "\n".join(cycles)


def import_graph_modules() -> set[str]:
    return {_module(p) for p in PACKAGE.rglob("*.py")}


def _package_self_reference(cycle: str) -> bool:
    mods = cycle.split(" -> ")
    packages = [m for m in mods if (PACKAGE.parent / m.replace(".", "/") / "__init__.py").exists()]
    return any(all(x == p or x.startswith(p + ".") for x in mods) for p in packages)


def test_the_layering_test_can_fail():
    """An upward import and a cycle are found (the checks above are not vacuous)."""
    graph = import_graph()
    graph["mmtorchrl.physics.motors"] = graph["mmtorchrl.physics.motors"] | {"mmtorchrl.agents.trainer"}
    up = [d for m, deps in graph.items() for d in deps if layer_of(d) > layer_of(m)]
    assert up == ["mmtorchrl.agents.trainer"]
    graph = import_graph()
    graph["mmtorchrl.controllers.steering"] = graph["mmtorchrl.controllers.steering"] | {"mmtorchrl.controllers.dp"}
    assert any("mmtorchrl.controllers.steering" in c for c in find_cycles(graph))
