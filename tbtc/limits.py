"""The sizes a spec may have, in one place, and the checks that refuse bigger ones.

The IR is a DAG: a macro used twice is one node (:mod:`tbtc.elaborate` builds
each expansion once), and every backend evaluates a shared node once.  So the
work a spec costs is proportional to its *distinct* nodes, not to the size of
its expansion as a tree, with two exceptions that these limits bound:

* the depth: walks recurse once per level (on the deep thread of
  :mod:`tbtc.deep`), so the depth of any node is at most :data:`MAX_DEPTH` —
  twice a 10⁵-term chain, since ``and``, ``or``, ``+`` and ``U`` are binary;
* a *tree* is evaluated per segment of its context, so a subtree shared by two
  parents is evaluated on two segment families and reported twice in a
  segmentation: a tree's expanded size is bounded by :data:`MAX_TREE_NODES`;
* elaboration (checking, expanding macros) builds at most :data:`MAX_NODES`
  nodes, which bounds the time of a check to seconds.

Interval and repeat bounds need no limit: every backend clamps a bound to the
length of the trace it has seen (an ``F[0, 10¹⁸]`` on n samples is ``F[0, n]``,
exactly), so a huge bound costs nothing.
"""
from __future__ import annotations

from collections.abc import Iterable

from tbtc import ir
from tbtc.dag import children, walk
from tbtc.errors import Diagnostic, TbtCheckError
from tbtc.semantics import tree_children

__all__ = ["MAX_DEPTH", "MAX_NODES", "MAX_TREE_NODES", "too_large", "check_tree_size",
           "syntax_depth", "MAX_INDEX", "MAX_OPEN_STARTS", "MAX_PAST_LOOKAHEAD",
           "refuse_for_target", "refuse_code_depth", "refuse_long_messages",
           "CODEGEN_DEPTH", "ATOM_NODES", "JSON_NODES", "MILP_LENGTH", "MILP_SIZE"]

MAX_DEPTH = 200_000
"""Nesting depth of an expression, formula or tree (after macro expansion)."""

MAX_NODES = 1_000_000
"""Nodes that elaboration may build for a whole spec (shared nodes count once)."""

MAX_TREE_NODES = 100_000
"""Tree operators and leaves of one ``tbt`` when its shared subtrees are expanded."""

MAX_INDEX = 100_000
"""Elements of one indexed signal or const (``signal hx[K]``: K trace columns)."""

MAX_OPEN_STARTS = 2_048
"""Starts that a past leaf under fallback, repeat or a later seq child keeps open side by
side online (:mod:`tbtc.online.clipped`): its horizon; each open start holds that many rows."""

MAX_PAST_LOOKAHEAD = 100_000
"""Positions past the newest sample that a past operator holds online for a bounded future
window above it (``F[0, b] O[0, 3] y > 0``: b + 1): each sample recomputes that many rows
(:mod:`tbtc.online.past`)."""


def too_large(what: str, limit: int, span: ir.Span | None, hint: str) -> Diagnostic:
    """The diagnostic of a spec over a limit: what, the limit, and how to shrink it."""
    return Diagnostic(f"spec too large: {what} (limit {limit:,})", span, hint)


def check_tree_size(name: str, tree: ir.Tree, span: ir.Span | None) -> Diagnostic | None:
    """A diagnostic when ``tree`` nests deeper than :data:`MAX_DEPTH` or expands to more
    than :data:`MAX_TREE_NODES` tree nodes, else None.  O(distinct nodes)."""
    if tree.depth > MAX_DEPTH:
        return too_large(f"`{name}` nests {tree.depth:,} levels deep", MAX_DEPTH, span,
                         "split the formula into macros used at different places, or "
                         "shorten the chain")
    size = expanded_tree_size(tree)
    if size > MAX_TREE_NODES:
        return too_large(f"tree `{name}` has {size:,} nodes when expanded", MAX_TREE_NODES,
                         span, "every use of a tree is evaluated on its own segments; "
                         "share formulas (let) rather than trees, or use repeat[a, b](T) "
                         "instead of spelling out seq(T, T, ...)")
    return None


def expanded_tree_size(tree: ir.Tree) -> int:
    """Tree nodes (operators and leaves) of ``tree`` with every shared subtree copied."""
    size: dict[int, int] = {}
    stack: list[tuple[ir.Tree, bool]] = [(tree, False)]
    while stack:
        node, done = stack.pop()
        if id(node) in size:
            continue
        kids = tree_children(node)
        if done:
            size[id(node)] = 1 + sum(size[id(k)] for k in kids)
        else:
            stack.append((node, True))
            stack.extend((k, False) for k in kids if id(k) not in size)
    return size[id(tree)]


def syntax_depth(root: object) -> tuple[int, object]:
    """The depth of a surface syntax tree and its deepest node, without recursion."""
    best, deepest = 0, root
    stack: list[tuple[object, int]] = [(root, 1)]
    while stack:
        node, d = stack.pop()
        if d > best:
            best, deepest = d, node
        for name in getattr(node, "__dataclass_fields__", ()):
            v = getattr(node, name)
            for x in (v if isinstance(v, tuple) else (v,)):
                if hasattr(x, "__dataclass_fields__") and not isinstance(x, ir.Span):
                    stack.append((x, d + 1))
    return best, deepest


CODEGEN_DEPTH = 100_000
"""Nesting of the functions a generated Python module calls at run time (on its deep
thread).  An ``and``/``or`` chain is one function there, so this bounds what still nests:
``F F … φ``, ``not not …``, ``seq(φ, seq(…))``."""

ATOM_NODES = 100_000
"""Nodes of a NaN-prone predicate as its NaN message prints it (shared ones copied): the
generated module holds that message, written out before any sample is seen."""

JSON_NODES = 1_000_000
"""Rows of the JSON IR's node table (one per distinct node of every tree)."""

MILP_LENGTH = 100_000
"""Steps of a MILP/LP encoding (the length compiled, the samples of a repaired trace)."""

MILP_SIZE = 5_000_000
"""Variables, and constraint rows, of one MILP/LP (a few hundred bytes each in memory)."""


def refuse_code_depth(target: str, depth: int, name: str) -> None:
    """Raise "spec too large" when the ``target`` module of ``name`` nests ``depth`` deep."""
    if depth > CODEGEN_DEPTH:
        raise TbtCheckError([too_large(
            f"the {target} target writes `{name}` as functions nested {depth:,} levels deep",
            CODEGEN_DEPTH, None, "evaluate it with `tbtc eval`/`tbtc monitor`, which take "
            f"nesting up to {MAX_DEPTH:,}")])


def refuse_long_messages(target: str, atoms: Iterable[ir.Node], name: str) -> None:
    """Raise "spec too large" when one of ``atoms`` prints in more than :data:`ATOM_NODES`
    nodes (a ``let e2 = e1 + e1`` ladder doubles per line)."""
    for atom in atoms:
        if _expanded_nodes(atom, ATOM_NODES) > ATOM_NODES:
            raise TbtCheckError([too_large(
                f"the {target} target writes the NaN message of a predicate of `{name}`, "
                f"which prints more than {ATOM_NODES:,} nodes (shared subexpressions are "
                "copied)", ATOM_NODES, atom.span, "evaluate it with `tbtc eval`/"
                "`tbtc monitor`, which print it only when it is NaN")])


def refuse_for_target(target: str, tree: ir.Node, name: str) -> None:
    """Raise "spec too large" when ``target`` cannot represent ``tree`` (the JSON IR: more
    than :data:`JSON_NODES` distinct nodes; the Python targets: see :func:`refuse_code_depth`,
    known once the module is laid out)."""
    if target == "json" and sum(1 for _ in walk(tree)) > JSON_NODES:
        raise TbtCheckError([too_large(
            f"the JSON IR of `{name}` has more than {JSON_NODES:,} distinct nodes",
            JSON_NODES, None, "generate Python instead of JSON")])


def _expanded_nodes(root: ir.Node, cap: int) -> int:
    size: dict[int, int] = {}
    for node in walk(root):
        size[id(node)] = min(cap + 1, 1 + sum(size[id(c)] for c in children(node)))
    return size[id(root)]
