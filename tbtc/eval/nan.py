"""The NaN rule (LANGUAGE.md §6): a predicate whose value is NaN at any sample of the
trace is an error naming the sample and the predicate, whether or not a window reads
that sample.  ±∞ is a value, not an error.

Every backend applies it in the same order, so that all of them raise the same error:
the predicates of a tree in :func:`predicates` order (first occurrence, pre-order, left
to right); the earliest sample at which any of them is NaN; at that sample the first
NaN predicate in that order.  Offline backends check each predicate's vector over the
whole trace (:func:`check_vectors`, one ``np.isnan(v).any()`` each) before they
evaluate; online ones check each sample as it arrives, before any state changes
(:func:`first_nan_row`), so a monitor raises at exactly the sample where the offline
evaluator of that prefix does, and keeps its state.  Samples of a monitor are finite,
so there only :func:`nan_prone` predicates need a check.
"""
from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Mapping

import numpy as np

from tbtc import ir
from tbtc.dag import children
from tbtc.errors import EvaluationError
from tbtc.eval.expr import atom_values
from tbtc.syntax.printer import print_node

__all__ = ["Atom", "predicates", "nan_prone", "nan_error", "message_parts", "first_nan",
           "check_vectors", "first_nan_row"]

Atom = ir.BoolVar | ir.Compare
_TEXT_LIMIT = 72


def predicates(node: ir.Formula | ir.Tree) -> tuple[Atom, ...]:
    """The distinct predicates (comparisons and bool signals) of a tree or formula, in
    the order of their first occurrence, pre-order and left to right.

    >>> p = ir.Compare(ir.Cmp.GT, ir.Var("x"), ir.Num(0.0))
    >>> [str(a.op.value) for a in predicates(ir.Until(0, None, p, ir.Not(p)))]
    ['>']
    """
    seen: dict[Atom, None] = {}
    visited: set[int] = set()
    stack = [node]
    while stack:                           # iterative: specs may nest deeply
        n = stack.pop()
        if id(n) in visited:               # a shared subterm: its predicates are in already
            continue
        visited.add(id(n))
        if isinstance(n, (ir.BoolVar, ir.Compare)):
            seen.setdefault(n, None)
        else:
            stack.extend(reversed(tuple(children(n))))
    return tuple(seen)


_BOUNDED = (ir.Func.ABS, ir.Func.MIN, ir.Func.MAX, ir.Func.SIN, ir.Func.COS, ir.Func.TAN,
            ir.Func.ATAN2)


def _facts(root: ir.Expr) -> dict[int, tuple[bool, bool]]:
    """(finite, sure) of every node below ``root``, children first, each node once (an
    explicit stack: expressions may nest 10⁴ deep and share subterms).

    finite: e is finite whenever its signals are; sure: e is never NaN (but may overflow
    to ±∞) whenever its signals are finite."""
    out: dict[int, tuple[bool, bool]] = {}
    stack: list[tuple[ir.Expr, bool]] = [(root, False)]
    while stack:
        e, ready = stack.pop()
        if id(e) in out:
            continue
        kids = tuple(children(e))
        if not ready:
            stack.append((e, True))
            stack.extend((k, False) for k in kids if id(k) not in out)
            continue
        fin = {id(k): out[id(k)][0] for k in kids}
        sure = {id(k): out[id(k)][1] for k in kids}
        match e:
            case ir.Num(value=v):
                f, s = math.isfinite(v), not math.isnan(v)
            case ir.Var():
                f, s = True, True
            case ir.Neg(arg=a):
                f, s = fin[id(a)], sure[id(a)]
            case ir.Call(func=func, args=args) if func in _BOUNDED:
                f = all(fin[id(k)] for k in args)
                s = f or (func in (ir.Func.ABS, ir.Func.MIN, ir.Func.MAX, ir.Func.ATAN2)
                          and all(sure[id(k)] for k in args))
            case ir.Call(func=ir.Func.HYPOT, args=args):
                f, s = False, all(sure[id(k)] for k in args)
            case ir.Call(func=ir.Func.EXP | ir.Func.DEG | ir.Func.RAD, args=(a,)):
                f, s = False, sure[id(a)]
            case ir.BinOp(op=ir.ArithOp.ADD | ir.ArithOp.SUB, left=a, right=b):
                f = False
                s = (fin[id(a)] and sure[id(b)]) or (sure[id(a)] and fin[id(b)])  # no ∞ − ∞
            case ir.BinOp(op=ir.ArithOp.MUL, left=a, right=b):                      # no 0 · ∞
                f = False
                s = (fin[id(a)] and fin[id(b)]) or any(
                    isinstance(c, ir.Num) and c.value != 0 and math.isfinite(c.value)
                    and sure[id(d)] for c, d in ((a, b), (b, a)))
            case _:
                f, s = False, False
        out[id(e)] = (f, s)
    return out


def nan_prone(atom: Atom) -> bool:
    """Whether the predicate can be NaN on a sample of finite values.

    ρ(e1 ~ e2) is a difference of e1 and e2 (or its absolute value): never NaN when
    one side is finite and the other never NaN (:func:`_facts`: no
    sqrt, log, ``/`` or ``^``, no ∞ − ∞ or 0 · ∞ inside).

    >>> nan_prone(ir.Compare(ir.Cmp.LT, ir.Call(ir.Func.ABS, (ir.BinOp(ir.ArithOp.SUB,
    ...     ir.Var("x"), ir.Var("y")),)), ir.Num(1.0)))
    False
    >>> nan_prone(ir.Compare(ir.Cmp.GT, ir.Call(ir.Func.SQRT, (ir.Var("x"),)), ir.Num(1.0)))
    True
    """
    if isinstance(atom, ir.BoolVar):
        return False
    a, b = atom.left, atom.right
    fa, fb = _facts(a)[id(a)], _facts(b)[id(b)]
    return not ((fa[0] and fb[1]) or (fa[1] and fb[0]))


def _text(node: ir.Expr | ir.Formula) -> str:
    text = print_node(_pruned(node, [_TEXT_LIMIT]))
    return text if len(text) <= _TEXT_LIMIT else text[:_TEXT_LIMIT - 3] + "..."


def _pruned(node: ir.Node, budget: list[int]) -> ir.Node:
    """``node`` with the subterms past the first ``budget`` nodes (preorder) shown as `…`:
    a shared subterm is printed once per use, so a doubling macro (e_i = e_{i-1} + e_{i-1})
    would print 2^depth terms for a message that shows 72 characters."""
    budget[0] -= 1
    kids = list(children(node))
    if not kids:
        return node
    if budget[0] <= 0:
        return ir.Var("…")
    changes = {}
    for k in node._keys:
        v = getattr(node, k)
        if isinstance(v, ir.Node):
            changes[k] = _pruned(v, budget)
        elif isinstance(v, tuple) and any(isinstance(x, ir.Node) for x in v):
            changes[k] = tuple(_pruned(x, budget) if isinstance(x, ir.Node) else x for x in v)
    return dataclasses.replace(node, **changes)


def _cause(e: ir.Expr) -> str | None:
    """What makes NaN in ``e`` (the first NaN-prone operation in pre-order), with a guard."""
    stack = [e]
    visited: set[int] = set()
    while stack:
        n = stack.pop()
        if id(n) in visited:
            continue
        visited.add(id(n))
        match n:
            case ir.Call(func=ir.Func.SQRT, args=(a,)):
                return f"sqrt of a negative number? guard it, e.g. sqrt(max({_text(a)}, 0))"
            case ir.Call(func=ir.Func.LOG, args=(a,)):
                return (f"log of a negative number? guard it, e.g. "
                        f"log(max({_text(a)}, 1e-9))")
            case ir.BinOp(op=ir.ArithOp.POW, left=a, right=b):
                return (f"a negative number to a fractional power? guard it, e.g. "
                        f"max({_text(a)}, 0) ^ {_text(b)}")
            case ir.BinOp(op=ir.ArithOp.DIV):
                return "0 / 0 or inf / inf? keep the divisor away from 0"
        if isinstance(n, ir.Call):
            stack.extend(reversed(n.args))
        elif isinstance(n, ir.BinOp):
            stack.extend((n.right, n.left))
        elif isinstance(n, ir.Neg):
            stack.append(n.arg)
    return None


def _hint(atom: Atom) -> str:
    if isinstance(atom, ir.Compare):
        for side in (atom.left, atom.right):
            cause = _cause(side)
            if cause is not None:
                return cause
        if nan_prone(atom):
            return "an overflow to inf, then inf - inf, 0 * inf or sin(inf)?"
    return "a NaN in the trace? samples must be numbers"


def _message(atom: Atom, sample: int, stream: int | None) -> str:
    where = f"sample {sample}" + (f" of stream {stream}" if stream is not None else "")
    return f"{where}: predicate `{_text(atom)}` is NaN"


def nan_error(atom: Atom, sample: int, stream: int | None = None) -> EvaluationError:
    """The error of ``atom`` being NaN at ``sample`` (of ``stream``, for a batch).

    >>> p = ir.Compare(ir.Cmp.GT, ir.Call(ir.Func.SQRT, (ir.Var("x"),)), ir.Num(0.0))
    >>> print(nan_error(p, 3))
    sample 3: predicate `sqrt(x) > 0` is NaN (sqrt of a negative number? guard it, e.g. sqrt(max(x, 0)))
    """
    return EvaluationError(_message(atom, sample, stream), atom.span, _hint(atom), sample,
                           stream, _text(atom))


def message_parts(atom: Atom) -> tuple[str, str]:
    """(before, after) with ``str(nan_error(atom, k)) == before + str(k) + after``: the
    text that generated code, which cannot import tbtc, completes with the sample."""
    head = f"{atom.span}: sample " if atom.span is not None else "sample "
    return head, f": predicate `{_text(atom)}` is NaN ({_hint(atom)})"


def first_nan(pairs: Iterable[tuple[Atom, np.ndarray]]) -> tuple[int, Atom] | None:
    """(sample, predicate) of the earliest NaN over the predicates' value vectors, ties
    to the first predicate in ``pairs`` order; ``None`` when there is none."""
    best: tuple[int, Atom] | None = None
    for atom, values in pairs:
        nan = np.isnan(values)
        if nan.any():
            k = int(np.argmax(nan))
            if best is None or k < best[0]:
                best = (k, atom)
    return best


def check_vectors(pairs: Iterable[tuple[Atom, np.ndarray]]) -> None:
    """Raise :class:`EvaluationError` for the earliest NaN of :func:`first_nan`."""
    found = first_nan(pairs)
    if found is not None:
        raise nan_error(found[1], found[0])


def first_nan_row(atoms: Iterable[Atom], row: Mapping[str, np.ndarray],
                  streams: int) -> tuple[int, Atom] | None:
    """(stream, predicate) of the lowest stream with a NaN predicate on one sample per
    stream (``row`` maps names to ``(streams,)`` arrays), ties to the first predicate."""
    return first_nan((a, atom_values(a, row, streams)) for a in atoms)
