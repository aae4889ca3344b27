"""One stream of past-time operators on Python floats: the float roots of trees with them.

A *pure-past* formula (past operators and connectives over state formulas, no future
operator inside) has, at every real position p, a value that depends on samples 0 … p
only: it is final the moment sample p arrives.  Its step is one generated function
(:func:`tbtc.online.past_fused.past_step`: O(1) amortized per sample, O(windows) memory),
which enters the float engine (:mod:`tbtc.online.scalar_root`) as a signal of ``d = 1``
whose positions are all real (:class:`PastSignal`).  A pure-past formula past the end is not
ρ(φ, ε) (its windows still see the real samples), so this path takes only the trees that
read its real positions — a leaf formula (or par/timeout of them) whose pure-past
subformulas sit under connectives and an unbounded F/G at the top, or at the top
themselves.  Any other tree with past operators runs on the numpy engine
(:mod:`tbtc.online.past`).  An unbounded F/G over a pure-past formula (``G (req -> O[0, 5]
ack)``) folds the root into the same generated function
(:class:`tbtc.online.past_fused.FoldPastRoot`).
"""
from __future__ import annotations

from collections.abc import Sequence

from tbtc import ir
from tbtc.online import scalar_root as sr
from tbtc.online.past_fused import FoldPastRoot, past_step, pure_past
from tbtc.online.scalar import ConnectiveSignal, Row, Signal
from tbtc.semantics import has_past, tree_has_past

__all__ = ["build_root", "build_past_root", "pure_past", "PastSignal"]

class PastSignal(Signal):
    """A pure-past formula as a signal of the float engine: every real position final at once
    (``d = 1``), its value the generated step's (:func:`tbtc.online.past_fused.past_step`);
    nothing is claimed past the end (see the module docstring)."""

    releasable = True

    def __init__(self, node: ir.Formula, index) -> None:
        super().__init__(node)
        self.value, self.state, self.source = past_step(node, index)

    def step(self, k: int, row: Row) -> None:
        self.fin.append(self.value(k, row))
        self.end = k


# --------------------------------------------------------------------- construction
class _No(Exception):
    """No float form: the numpy engine runs the tree."""


def _signal(node: ir.Formula, index) -> Signal:
    """A signal read at real positions only."""
    if not has_past(node):
        try:
            return sr._signal(node, index)
        except sr._Unsupported:
            raise _No from None
    if pure_past(node):
        return PastSignal(node, index)
    if isinstance(node, (ir.Not, ir.And, ir.Or, ir.Implies, ir.Iff)):
        kids = (node.arg,) if isinstance(node, ir.Not) else (node.left, node.right)
        return ConnectiveSignal(node, tuple(_signal(c, index) for c in kids))
    raise _No


def _first(node: ir.Formula, index):
    if not has_past(node):
        return sr._first(node, index)
    match node:
        case ir.Eventually(hi=None) | ir.Always(hi=None) if sr.nested_windows(node) is None:
            if pure_past(node.arg):             # one generated function per sample
                return FoldPastRoot(node, index)
            return sr.WindowRoot(node, _signal(node.arg, index))
        case ir.Not() | ir.And() | ir.Or() | ir.Implies() | ir.Iff() if not pure_past(node):
            kids = (node.arg,) if isinstance(node, ir.Not) else (node.left, node.right)
            return sr.ConnectiveRoot(node, tuple(_first(c, index) for c in kids))
    if pure_past(node):
        return sr.SignalRoot(PastSignal(node, index))
    raise _No


def build_past_root(tree: ir.Tree, names: Sequence[str]):
    """The float root of a tree with past operators, or ``None`` (the numpy engine)."""
    try:
        root = sr._root(tree, sr._Index({name: i for i, name in enumerate(names)}), _first)
    except (_No, sr._Unsupported):
        return None
    root.engine = FoldPastRoot.engine       # a state's layout: the generated past steps'
    return root


def build_root(tree: ir.Tree, names: Sequence[str]):
    """:func:`tbtc.online.scalar_root.build_root`, and this module's roots for past operators."""
    if tree_has_past(tree):
        return build_past_root(tree, names)
    return sr.build_root(tree, names)
