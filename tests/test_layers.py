"""Layers point one way (issue 13 §3): no import circle among tbtc's modules, and no import of
tbtc's own modules inside a function (those hide circles; optional dependencies are the exception).

The graph is read from the source with ``ast``, so it cannot drift from the code: an edge
``a -> b`` is any ``import``/``from ... import`` of module ``b`` written anywhere in ``a`` (at
module level, in a function or under ``if TYPE_CHECKING``).  Importing ``tbtc.x.y`` counts as an
edge to ``tbtc.x.y`` only, not to the packages above it (their ``__init__`` runs first, but a
package that re-exports its children is not a layer of its own).

Run as a script (``python tests/test_layers.py``) it prints the measurements: the number of
circles (strongly connected components), their modules, one longest circle and the
function-local own imports.
"""
from __future__ import annotations

import ast
import sys
from dataclasses import dataclass
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "tbtc"

# Circles through the code generators, which another branch is rewriting (issue 13 §1-2); the
# lead removes this entry when that branch is merged.  Each entry is the set of modules of one
# strongly connected component that is tolerated as it is.
ALLOWED_CIRCLES: list[frozenset[str]] = []

# Function-local own imports that stay lazy on purpose: (module, imported module, why).
ALLOWED_LOCAL: list[tuple[str, str, str]] = [
    ("tbtc.cli", "tbtc.lsp.server", "it imports pygls and lsprotocol, optional and slow to "
     "load: only `tbtc lsp` loads them"),
]


@dataclass(frozen=True)
class Import:
    source: str        # importing module, dotted
    target: str        # imported tbtc module, dotted
    line: int
    local: bool        # written inside a function


def module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def modules() -> dict[str, Path]:
    return {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def _resolve(source: str, is_package: bool, node: ast.ImportFrom) -> str:
    if node.level == 0:
        return node.module or ""
    base = source.split(".") if is_package else source.split(".")[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _targets(node: ast.AST, source: str, is_package: bool, known: set[str]) -> list[str]:
    if isinstance(node, ast.Import):
        return [a.name for a in node.names if a.name in known]
    if isinstance(node, ast.ImportFrom):
        base = _resolve(source, is_package, node)
        found = [f"{base}.{a.name}" for a in node.names if f"{base}.{a.name}" in known]
        if base in known and len(found) < len(node.names):
            found.append(base)            # some names are attributes of ``base`` itself
        return found
    return []


def _walk(tree: ast.AST, local: bool = False):
    for child in ast.iter_child_nodes(tree):
        inside = local or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda))
        if isinstance(child, (ast.Import, ast.ImportFrom)):
            yield child, local
        yield from _walk(child, inside)


def imports() -> list[Import]:
    mods = modules()
    known = set(mods)
    found = []
    for name, path in mods.items():
        tree = ast.parse(path.read_text(), str(path))
        is_package = path.name == "__init__.py"
        for node, local in _walk(tree):
            for target in _targets(node, name, is_package, known):
                if target != name:
                    found.append(Import(name, target, node.lineno, local))
    return found


Graph = dict[str, set[str]]


def graph(edges: list[Import]) -> Graph:
    g: Graph = {m: set() for m in modules()}
    for e in edges:
        g[e.source].add(e.target)
    return g


def circles(g: Graph) -> list[frozenset[str]]:
    """The strongly connected components with more than one module, largest first (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    found: list[frozenset[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in g[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = set()
            while not component or w != v:
                w = stack.pop()
                component.add(w)
            if len(component) > 1:
                found.append(frozenset(component))

    for v in sorted(g):
        if v not in index:
            visit(v)
    return sorted(found, key=lambda c: (-len(c), sorted(c)))


def a_circle(g: Graph, component: frozenset[str]) -> list[str]:
    """One shortest circle through the component's first module, as ``a -> b -> ... -> a``."""
    start = min(component)
    came: dict[str, str] = {}
    frontier = [start]
    while frontier:
        nxt = []
        for v in frontier:
            for w in sorted(g[v] & component):
                if w == start:
                    path = [v]
                    while path[-1] != start:
                        path.append(came[path[-1]])
                    return [start] + path[::-1][1:] + [start]
                if w not in came:
                    came[w] = v
                    nxt.append(w)
        frontier = nxt
    raise AssertionError("not a circle")


def longest_circle(g: Graph, component: frozenset[str], limit: int = 200_000) -> list[str]:
    """The longest simple circle among the first ``limit`` (networkx, for the measurement only)."""
    import networkx as nx

    sub = nx.DiGraph([(a, b) for a in component for b in g[a] & component])
    best: list[str] = []
    for i, c in enumerate(nx.simple_cycles(sub)):
        if len(c) > len(best):
            best = c
        if i >= limit:
            break
    return best + best[:1]


def test_there_is_no_import_circle_among_tbtc_modules() -> None:
    g = graph(imports())
    found = [c for c in circles(g) if c not in ALLOWED_CIRCLES]
    assert not found, "import circles:\n" + "\n".join(" -> ".join(a_circle(g, c)) for c in found)


def test_no_function_imports_a_tbtc_module() -> None:
    allowed = {(m, t) for m, t, _ in ALLOWED_LOCAL}
    local = [e for e in imports() if e.local and (e.source, e.target) not in allowed]
    assert not local, "function-local imports of tbtc modules (move the shared piece down):\n" + \
        "\n".join(f"{modules()[e.source].relative_to(PACKAGE.parent)}:{e.line}: {e.target}"
                  for e in local)


def below(g: Graph, module: str) -> set[str]:
    """Every module that importing ``module`` may run."""
    seen: set[str] = set()
    todo = [module]
    while todo:
        for w in g[todo.pop()] - seen:
            seen.add(w)
            todo.append(w)
    return seen


def test_the_ir_is_data_and_imports_only_its_errors() -> None:
    assert below(graph(imports()), "tbtc.ir") == {"tbtc.errors", "tbtc.span"}


# the application layer and the backends, which neither the front end nor a backend's
# evaluator may reach (each backend may use the evaluators below it)
APPLICATION = ("tbtc.api", "tbtc.cli", "tbtc.cli_help", "tbtc.repair_cli", "tbtc.file_runner",
               "tbtc.model_syntax", "tbtc.models", "tbtc.exit_status", "tbtc.lsp")
BACKENDS = ("tbtc.eval", "tbtc.online", "tbtc.milp", "tbtc.rl", "tbtc.codegen")


def _in(module: str, prefixes: tuple[str, ...]) -> bool:
    return any(module == p or module.startswith(p + ".") for p in prefixes)


def test_the_front_end_reaches_no_backend_and_no_application_module() -> None:
    reached = below(graph(imports()), "tbtc.check")
    assert not [m for m in reached if _in(m, BACKENDS + APPLICATION)], sorted(reached)


def test_no_library_module_reaches_the_application_layer() -> None:
    g = graph(imports())
    library = [m for m in g if _in(m, BACKENDS) and not _in(m, ("tbtc.rl", "tbtc.codegen"))]
    wrong = {m: sorted(r for r in below(g, m) if _in(r, APPLICATION)) for m in library}
    assert not {m: r for m, r in wrong.items() if r}


def test_the_detector_finds_every_circle_and_writes_one_out() -> None:
    g = {"a": {"b"}, "b": {"c"}, "c": {"a", "d"}, "d": set(), "e": {"f"}, "f": {"e"}}
    assert circles(g) == [frozenset("abc"), frozenset("ef")]
    assert a_circle(g, frozenset("abc")) == ["a", "b", "c", "a"]
    assert circles({"a": {"b"}, "b": set()}) == []


def test_a_function_local_import_is_seen() -> None:
    tree = ast.parse("import os\ndef f():\n    from tbtc import ir\n    return ir\n")
    assert [(type(n).__name__, local) for n, local in _walk(tree)] == \
        [("Import", False), ("ImportFrom", True)]


def test_the_graph_sees_imports_written_in_every_form() -> None:
    g = graph(imports())
    assert "tbtc.api" in g["tbtc"]                         # from tbtc.api import ...
    assert "tbtc.check" in g["tbtc.api"]
    assert any(e.target == "tbtc.ir" for e in imports())   # from tbtc import ir


def main() -> None:
    edges = imports()
    g = graph(edges)
    found = circles(g)
    local = [e for e in edges if e.local]
    print(f"modules: {len(g)}  import edges: {sum(map(len, g.values()))}")
    print(f"circles (strongly connected components): {len(found)}")
    for c in found:
        print(f"  {len(c)} modules: {', '.join(sorted(c))}")
        print(f"    e.g. {' -> '.join(a_circle(g, c))}")
    if found:
        print(f"longest circle ({len(longest_circle(g, found[0])) - 1} modules): "
              f"{' -> '.join(longest_circle(g, found[0]))}")
    print(f"function-local own imports: {len(local)}")
    for e in local:
        print(f"  {modules()[e.source].relative_to(PACKAGE.parent)}:{e.line}: {e.target}")


if __name__ == "__main__":
    sys.exit(main())
