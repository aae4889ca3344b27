"""Fast, exact offline robustness of TBTs and STL formulas, with segmentation.

ρ(T, σ) is ρ(T, [0, n−1]) (LANGUAGE.md §6).  Instead of filling an n × n table
per node and scanning O(n) split points per entry — O(|T|·n³) time, O(|T|·n²)
memory, the TBT authors' algorithm — each node is evaluated only on the
segment family its context needs (:mod:`tbtc.eval.segments`): the root on one
segment; a seq's first child on the prefixes of its segment and the remainder
on the suffixes; a fallback's children on suffixes; par and timeout pass their
segment through.  A family is a max-min product of the node's table with a
vector over boundaries (:mod:`tbtc.eval.tree`); because max distributes over
min, a free start folds into that vector, so seq chains, fallbacks and repeats
never build a table and a seq chain is a left-to-right DP over end positions.

Complexity (n samples; H the largest horizon of a leaf; |T| nodes):

=================================  =========================================
context / operator                 cost per query
=================================  =========================================
leaf, bounded formula              O(n·H) (robustness signal + a band of H)
leaf, F[a,∞) ψ / G[a,∞) ψ, ψ bnd   O(n·H) (+ an O(n) max-min scan for G)
leaf, other unbounded nesting      O(n²) (the table in blocks of ends)
seq, fallback, repeat[a,b], par[1] sum of the children's (repeat: × the counts
                                   tried, stopping when no count can improve)
timeout[t], par[M] of reach L < n  the band: ρ on segments of length ≤ L,
                                   O(n·(G + L)) per node below (G = 128)
par[M>1] over an unbounded child   O(n) child prefix families (max-min product)
witness segmentation               the same products along the witness path,
                                   on a segment's samples once it is short
=================================  =========================================

So the usual specs (leaves of small horizon, timeouts, no par[M>1] over an
unbounded child under a free start) cost O(|T|·n·(H + t)) and O(n·H) memory;
the worst case is O(|T|·n²·H) time with memory bounded by blocks (never an
n × n table per node).

Segmentation and alternatives: see :mod:`tbtc.eval.segments` for the labels.
``alternatives=K`` returns the K next-best segmentations: the witness walk
with the *first choice node* (the root if it is a seq, fallback or repeat,
else the first one reached through par/timeout children in order) forced to
its 2nd, 3rd, … best choice on its witness segment (seq: the first split;
fallback: start and child; repeat: the count and the first split), ranked by
that node's value under the choice, ties to the earliest choice.  Each
alternative differs from the best and from the others in at least one split;
every segment reports the node's value under that alternative.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from tbtc import ir
from tbtc.deep import deep_if
from tbtc.errors import TraceError
from tbtc.eval.segments import OPERATOR_NAMES, Segment, Walk, choice_node, choices
from tbtc.eval.stl import Signals, empty_robustness, position_signal, truncated_robustness
from tbtc.eval.tree import backward, unit
from tbtc.passes import core

__all__ = ["Evaluation", "Segment", "evaluate", "robustness", "robustness_signal"]


@dataclass(frozen=True, slots=True)
class Evaluation:
    """ρ of a tree on the whole trace, and (when asked for) its witness segmentation."""

    robustness: float
    satisfied: bool
    segments: tuple[Segment, ...] = ()
    alternatives: tuple[tuple[Segment, ...], ...] = ()


def _prepare(columns: Mapping[str, np.ndarray] | Signals, length: int | None) -> Signals:
    if isinstance(columns, Signals):
        return columns
    cols = {k: np.asarray(v, dtype=np.float64) for k, v in columns.items()}
    lengths = {k: len(v) for k, v in cols.items()}
    if len(set(lengths.values())) > 1:
        raise TraceError("columns have unequal lengths: " +
                         ", ".join(f"{k}={v}" for k, v in lengths.items()))
    available = next(iter(lengths.values()), 0)
    n = available if length is None else int(length)
    if cols and n > available:
        raise TraceError(f"length {n} exceeds the columns' length {available}")
    if n < 0:
        raise TraceError(f"length {n} is negative")
    return Signals(cols, n)


def evaluate(tree: ir.Tree, columns: Mapping[str, np.ndarray] | Signals,
             length: int | None = None, segments: bool = False,
             alternatives: int = 0) -> Evaluation:
    """ρ(T, [0, n−1]), satisfaction (ρ > 0) and optionally the witness segmentation.

    A predicate NaN at any sample raises :class:`~tbtc.errors.EvaluationError`
    (:mod:`tbtc.eval.nan`), so no value here is NaN.

    >>> p = ir.Leaf(ir.Compare(ir.Cmp.GT, ir.Var("x"), ir.Num(0.0)))
    >>> q = ir.Leaf(ir.Compare(ir.Cmp.LT, ir.Var("x"), ir.Num(0.0)))
    >>> res = evaluate(ir.Sequence((p, q)), {"x": np.array([2.0, -1.0])}, segments=True)
    >>> res.robustness, [(s.node, s.lower, s.upper, s.robustness) for s in res.segments]
    (1.0, [('seq', 0, 1, 1.0), ('seq.0.leaf', 0, 0, 2.0), ('seq.1.leaf', 1, 1, 1.0)])
    """
    tree = core(tree)                    # release written out: this evaluator has no rule for it
    return deep_if(tree.depth, _evaluate, tree, columns, length, segments, alternatives)


def _evaluate(tree: ir.Tree, columns: Mapping[str, np.ndarray] | Signals, length: int | None,
              segments: bool, alternatives: int) -> Evaluation:
    sig = _prepare(columns, length)
    sig.check(tree)                      # the NaN rule, before any segment is read
    root = OPERATOR_NAMES[type(tree)]
    record = segments or alternatives > 0
    walk = Walk(sig, record)
    with np.errstate(all="ignore"):
        rho = walk.visit(tree, 0, sig.n, root)
        alts = _alternatives(tree, sig, walk.segments, alternatives) if alternatives else ()
    return Evaluation(rho, bool(rho > 0), tuple(walk.segments) if segments else (), alts)


def _alternatives(tree: ir.Tree, sig: Signals, best: list[Segment],
                  count: int) -> tuple[tuple[Segment, ...], ...]:
    found = choice_node(tree, OPERATOR_NAMES[type(tree)])
    if found is None:
        return ()
    node, path = found
    seg = next((s for s in best if s.path == path), None)
    if seg is None:
        return ()
    options = choices(node, sig, seg.lower, seg.upper + 1)
    out = []
    for _, choice in options[1:count + 1]:
        walk = Walk(sig, True, {path: choice})
        walk.visit(tree, 0, sig.n, OPERATOR_NAMES[type(tree)])
        out.append(tuple(walk.segments))
    return tuple(out)


def robustness(node: ir.Tree | ir.Formula, columns: Mapping[str, np.ndarray] | Signals,
               length: int | None = None) -> float:
    """ρ of a tree on [0, n−1], or of a formula at position 0 of the whole trace.

    >>> p = ir.Compare(ir.Cmp.GT, ir.Var("x"), ir.Num(0.0))
    >>> robustness(ir.Always(0, None, p), {"x": np.array([3.0, 1.0, 2.0])})
    1.0
    """
    node = core(node)
    return deep_if(node.depth, _robustness, node, _prepare(columns, length))


def _robustness(node: ir.Tree | ir.Formula, sig: Signals) -> float:
    sig.check(node)                      # on the deep thread too: a walk of every node
    if isinstance(node, ir.TREE_TYPES):
        return evaluate(node, sig).robustness
    if sig.n == 0:
        return float(empty_robustness(node))
    with np.errstate(all="ignore"):
        return truncated_robustness(node, sig, 0, sig.n - 1)


def robustness_signal(node: ir.Tree | ir.Formula, columns: Mapping[str, np.ndarray] | Signals,
                      length: int | None = None) -> np.ndarray:
    """v[i] for every position i ∈ [0, n−1] (LANGUAGE.md §11): a tree's value on the suffix
    [i, n−1], and for a formula (or a tree that is one leaf) ρ(φ, σ, i), past operators
    looking back to position 0.

    One pass, not n evaluations: the tree's suffix family is one backward product of the
    unit vector at the end boundary (:mod:`tbtc.eval.tree`); a formula's is
    :func:`tbtc.eval.stl.position_signal`.

    >>> p = ir.Leaf(ir.Compare(ir.Cmp.GT, ir.Var("x"), ir.Num(0.0)))
    >>> robustness_signal(ir.Fallback((p,)), {"x": np.array([2.0, -1.0, 3.0])}).tolist()
    [3.0, 3.0, 3.0]
    >>> robustness_signal(p, {"x": np.array([2.0, -1.0, 3.0])}).tolist()
    [2.0, -1.0, 3.0]
    """
    node = core(node)
    return deep_if(node.depth, _robustness_signal, node, _prepare(columns, length))


def _robustness_signal(node: ir.Tree | ir.Formula, sig: Signals) -> np.ndarray:
    sig.check(node)
    if isinstance(node, ir.Leaf):
        node = node.formula
    with np.errstate(all="ignore"):
        if not isinstance(node, ir.TREE_TYPES):
            return position_signal(node, sig)
        if sig.n == 0:
            return np.empty(0)
        return backward(node, sig, unit(sig.n, sig.n))[: sig.n, 0].copy()
