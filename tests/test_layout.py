"""The package layout (issue 19): the import graph, read from the source with `ast`, has no
loops and no import from a lower stage up to a higher one.

Every import counts: module-level, inside functions (lazy imports) and under
``if TYPE_CHECKING:``. Data flows world -> physics -> sensors -> observations -> agent ->
action, the metric pipeline beside it; the env never imports an agent, and the paper's
libraries (`mapping`, `merging`) import neither the env nor an agent.
"""

from __future__ import annotations

import ast
from fnmatch import fnmatchcase
from pathlib import Path

PACKAGE = "cogmap_env"
ROOT = Path(__file__).resolve().parents[1] / PACKAGE

#: The stages from the bottom up; a module may import its own stage and the ones below.
LAYERS: list[tuple[str, list[str]]] = [
    # robot constants, the observation layout, reading untrusted files, info keys, the
    # compile notice
    ("foundation", ["robot", "observation", "safe_io", "info_keys", "compiling"]),
    ("worlds", ["worlds", "worlds.*"]),
    ("sim", ["sim", "sim.*"]),
    ("mapping", ["mapping", "mapping.*"]),  # the paper's cognitive-map library
    ("merging", ["merging", "merging.*"]),  # the paper's map-merging library
    ("metric", ["metric", "metric.*"]),
    # the environment, its Gymnasium / PettingZoo faces and its drawing
    (
        "env",
        ["map_figure", "rendering", "recording", "env", "gym_env", "vector_env", "cogmap_v0", ""],
    ),
    ("agents", ["agents", "agents.*"]),
    ("wrappers", ["wrappers"]),  # env wrappers that use agent parts (the collision shield)
    ("harness", ["harness", "harness.*"]),
]


def _modules() -> dict[str, Path]:
    """Module name (without the package prefix; "" is the package) -> source file."""
    out = {}
    for path in sorted(ROOT.rglob("*.py")):
        parts = list(path.relative_to(ROOT).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def _resolve(name: str, modules: dict[str, Path]) -> str | None:
    """The module of the package that `name` (without the prefix) is or lies in."""
    while name not in modules:
        if not name:
            return None
        name = name.rpartition(".")[0]
    return name


def _strip(name: str) -> str | None:
    if name == PACKAGE:
        return ""
    if name.startswith(PACKAGE + "."):
        return name[len(PACKAGE) + 1 :]
    return None


def _imports(name: str, path: Path, modules: dict[str, Path]) -> dict[str, bool]:
    """{module of the package that `name` imports: whether every such import is lazy}."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    edges: dict[str, bool] = {}
    tree = ast.parse(path.read_text(), str(path))
    todo: list[tuple[ast.AST, bool]] = [(tree, False)]
    while todo:
        node, lazy = todo.pop()
        targets: list[str | None] = []
        if isinstance(node, ast.Import):
            targets = [
                _resolve(s, modules) for a in node.names if (s := _strip(a.name)) is not None
            ]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".") if package else []
                base = base[: len(base) - (node.level - 1)]
                stripped = ".".join(base + ([node.module] if node.module else []))
            else:
                stripped = _strip(node.module or "")
            if stripped is not None:
                for alias in node.names:
                    full = f"{stripped}.{alias.name}" if stripped else alias.name
                    targets.append(full if full in modules else _resolve(stripped, modules))
        for target in targets:
            if target is not None and target != name:
                edges[target] = edges.get(target, True) and lazy
        inner = lazy or isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda)
        todo.extend((child, inner) for child in ast.iter_child_nodes(node))
    return edges


def import_graph() -> dict[str, dict[str, bool]]:
    """module -> {imported module: whether every such import is inside a function}."""
    modules = _modules()
    return {name: _imports(name, path, modules) for name, path in modules.items()}


def layer_of(module: str) -> int:
    for i, (_, patterns) in enumerate(LAYERS):
        if any(fnmatchcase(module, p) for p in patterns):
            return i
    raise AssertionError(f"{PACKAGE}.{module} is in no layer of tests/test_layout.py")


def strongly_connected(graph: dict[str, set[str]]) -> list[list[str]]:
    """Components of more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    loops = []
    for root in graph:
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            v, children = work[-1]
            for w in children:
                if w not in index:
                    index[w] = low[w] = len(index)
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(sorted(graph[w]))))
                    break
                if w in on_stack:
                    low[v] = min(low[v], index[w])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[v])
                if low[v] == index[v]:
                    component = []
                    while True:
                        w = stack.pop()
                        on_stack.discard(w)
                        component.append(w)
                        if w == v:
                            break
                    if len(component) > 1:
                        loops.append(sorted(component))
    return loops


def test_every_module_has_a_layer():
    for module in _modules():
        layer_of(module)


def test_no_import_runs_up_the_layers():
    upward = []
    for module, edges in import_graph().items():
        for target in edges:
            if layer_of(target) > layer_of(module):
                upward.append(f"{module} ({LAYERS[layer_of(module)][0]}) -> {target}")
    assert not upward, "imports from a lower stage up to a higher one:\n" + "\n".join(upward)


def test_no_import_loops():
    graph = {module: set(edges) for module, edges in import_graph().items()}
    assert strongly_connected(graph) == []


def test_env_never_imports_an_agent_and_the_libraries_neither_env_nor_agent():
    graph = import_graph()
    for module, edges in graph.items():
        if layer_of(module) <= layer_of("env"):
            assert not any(t == "agents" or t.startswith("agents.") for t in edges), module
        if module.split(".")[0] in ("mapping", "merging"):
            banned = [t for t in edges if layer_of(t) >= layer_of("metric")]
            assert not banned, (module, banned)


def test_the_package_runs_no_file_outside_it():
    for path in _modules().values():
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.Import | ast.ImportFrom):
                names = [a.name for a in node.names] + [getattr(node, "module", None) or ""]
                assert "runpy" not in names, path
            if isinstance(node, ast.Constant) and isinstance(node.value, str):
                for folder in ("baselines", "benchmarks", "tests"):
                    assert not node.value.startswith((f"{folder}/", f"../{folder}")), (
                        path,
                        node.value,
                    )
