"""The package's import graph, built from the source (AST), has no cycle.

Every import counts, the ones at the top of a module and the ones inside a function alike: a
lazy import hides a cycle from Python's loader, not from a reader. `from . import x` names the
module `x` when it is one, else the package's `__init__`. The add-on is read as one package
(repo root = its `__init__`, as Blender loads it); plain modules beside it (batch_render.py)
import it as `motion_grammar` (as they run).
"""

from __future__ import annotations

import ast
from pathlib import Path


ROOT = Path(__file__).resolve().parents[2]
ADDON = "addon"                      # the extension's package (bl_ext.<repo>.motion_grammar)
PACKAGES = ("motion_grammar_addon", "blender_io", "operators", "panels")
# names imported from modules outside the add-on (stdlib, numpy, bpy, ...) are not edges


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join([ADDON, *parts])


def _sources() -> dict[str, Path]:
    """Module name -> file for the add-on's packages and the root modules."""
    found = {ADDON: ROOT / "__init__.py"}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            found[_module_name(path)] = path
    for path in sorted(ROOT.glob("*.py")):
        found.setdefault(_module_name(path), path)
    return found


def _absolute(dotted: str) -> str:
    """An absolute module name as an add-on module name (``motion_grammar.x``: batch_render.py
    imports the add-on under that name)."""
    parts = dotted.split(".")
    return ".".join([ADDON, *(parts[1:] if parts[0] == "motion_grammar" else parts)])


def _resolve(importer: str, is_package: bool, node: ast.ImportFrom | ast.Import,
             modules: set[str]) -> list[str]:
    """The add-on modules one import statement loads (empty for third-party imports)."""
    if isinstance(node, ast.Import):
        names = [_absolute(alias.name) for alias in node.names]
        return [name for name in names if name in modules]
    if node.level == 0:
        base = _absolute(node.module or "")
        if base not in modules:              # stdlib / third party
            return []
    else:
        package = importer if is_package else importer.rsplit(".", 1)[0]
        for _ in range(node.level - 1):
            package = package.rsplit(".", 1)[0]
        base = f"{package}.{node.module}" if node.module else package
    targets = []
    for alias in node.names:
        child = f"{base}.{alias.name}"
        targets.append(child if child in modules else base)
    return [target for target in targets if target in modules]


def _is_type_checking(node: ast.AST) -> bool:
    test = node.test if isinstance(node, ast.If) else None
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or \
        (isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _runtime_nodes(tree: ast.AST):
    """Every node but those under `if TYPE_CHECKING:` (annotations only, never loaded)."""
    todo = [tree]
    while todo:
        node = todo.pop()
        yield node
        if isinstance(node, ast.If) and _is_type_checking(node):
            todo.extend(node.orelse)
            continue
        todo.extend(ast.iter_child_nodes(node))


def lazy_imports() -> list[tuple[str, int, str]]:
    """(module, line, imported add-on module) for every add-on import inside a function."""
    sources = _sources()
    modules = set(sources)
    found = []
    for name, path in sources.items():
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        for func in ast.walk(tree):
            if not isinstance(func, (ast.FunctionDef, ast.AsyncFunctionDef)):
                continue
            for node in ast.walk(func):
                if isinstance(node, (ast.Import, ast.ImportFrom)):
                    for target in _resolve(name, path.name == "__init__.py", node, modules):
                        found.append((name, node.lineno, target))
    return sorted(set(found))


def import_graph() -> dict[str, set[str]]:
    """Module -> the add-on modules it imports anywhere in its body."""
    sources = _sources()
    modules = set(sources)
    graph: dict[str, set[str]] = {}
    for name, path in sources.items():
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        is_package = path.name == "__init__.py"
        edges: set[str] = set()
        for node in _runtime_nodes(tree):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                edges.update(_resolve(name, is_package, node, modules))
        edges.discard(name)
        graph[name] = edges
    return graph


def _ancestors(name: str) -> set[str]:
    parts = name.split(".")
    return {".".join(parts[:i]) for i in range(1, len(parts))}


def find_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan, iterative).

    A module importing its own package (`from . import x` where x lives in `__init__`) and the
    package importing its submodules is the loader's normal order, not a cycle: edges from a
    module to one of its ancestor packages are left out.
    """
    edges = {node: {t for t in targets if t not in _ancestors(node)}
             for node, targets in graph.items()}
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components: list[list[str]] = []
    counter = 0
    for root in sorted(edges):
        if root in index:
            continue
        work = [(root, iter(sorted(edges[root])))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = counter
                    counter += 1
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(edges.get(child, ())))))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                component = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.append(member)
                    if member == node:
                        break
                if len(component) > 1:
                    components.append(sorted(component))
    return components


def test_graph_sees_lazy_imports():
    """The scanner is not blind: known edges, top-level and inside functions, are found."""
    graph = import_graph()
    engine = f"{ADDON}.motion_grammar_addon"
    assert f"{engine}.embedding.bundle" in graph[f"{engine}.embedding.discover"]   # top level
    lazy = {(name, target) for name, _, target in lazy_imports()}
    assert (f"{ADDON}.blender_io.export", f"{ADDON}.blender_io.nla") in lazy        # in a function
    assert f"{ADDON}.blender_io.nla" in graph[f"{ADDON}.blender_io.export"]
    assert f"{ADDON}.registration" in graph[f"{ADDON}.panels"]                    # `from ..x`
    assert f"{ADDON}.blender_io.play" in graph[f"{ADDON}.batch_render"]   # `motion_grammar.x`
    assert f"{engine}.motion.bvh" in graph[f"{engine}.library.build"] or \
        f"{engine}.motion" in graph[f"{engine}.library.build"]
    # a cycle made up here is found; a package and its own submodules are not one
    assert find_cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": set()}) == [["a", "b", "c"]]
    assert find_cycles({"p.x": {"p"}, "p": {"p.x"}}) == []


def private_reaches() -> list[str]:
    """``from m import _x`` and ``m._x`` where ``m`` is another add-on module (private module
    names such as ``operators._common`` count when reached from another package)."""
    sources = _sources()
    modules = set(sources)
    found = []
    for name, path in sources.items():
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        is_package = path.name == "__init__.py"
        package = name if is_package else name.rsplit(".", 1)[0]
        aliases: dict[str, str] = {}          # local name -> add-on module it is bound to
        for node in ast.walk(tree):
            if not isinstance(node, (ast.Import, ast.ImportFrom)):
                continue
            targets = _resolve(name, is_package, node, modules)
            for alias, target in zip(node.names, targets if len(targets) == len(node.names)
                                     else [None] * len(node.names)):
                if target is None:
                    continue
                local = alias.asname or alias.name.split(".")[0]
                if target.endswith("." + alias.name.split(".")[-1]):
                    aliases[local] = target
                private = [part for part in target.split(".") if part.startswith("_")
                           and not part.startswith("__")]
                if private and not target.startswith(package + "."):
                    found.append(f"{path.relative_to(ROOT)}:{node.lineno} imports module {target}")
                if alias.name.startswith("_") and not alias.name.startswith("__") and \
                        target != name and not target.endswith("." + alias.name):
                    found.append(f"{path.relative_to(ROOT)}:{node.lineno} imports {alias.name} of {target}")
        for node in ast.walk(tree):
            if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and \
                    node.value.id in aliases and node.attr.startswith("_") and \
                    not node.attr.startswith("__"):
                found.append(f"{path.relative_to(ROOT)}:{node.lineno} reads "
                             f"{node.value.id}.{node.attr}")
    return sorted(set(found))


def test_no_private_names_across_modules():
    assert not private_reaches(), private_reaches()


def test_no_import_cycles():
    cycles = find_cycles(import_graph())
    assert not cycles, "modules that import each other (directly or round a loop): " + \
        "; ".join(" <-> ".join(c) for c in cycles)


def test_engine_never_imports_the_blender_side():
    graph = import_graph()
    engine = f"{ADDON}.motion_grammar_addon"
    bad = sorted((name, target) for name, targets in graph.items()
                 if name.startswith(engine) for target in targets
                 if not target.startswith(engine))
    assert not bad, bad
