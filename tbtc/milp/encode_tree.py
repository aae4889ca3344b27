"""Trees on variable segments: segment indicators instead of copies of leaves.

Each tree node (identified by its path, as in :mod:`tbtc.eval.segments`) gets
the set of segments [l, u] its parent may put it on, each with an indicator
y (a binary, a merged [0, 1] variable, or "always"), and encodes
"y = 1 ⇒ ρ(node, [l, u]) ≥ r" (LANGUAGE.md §6, Def. "Robustness Semantics of
TBTs" of the seed paper)::

    leaf φ            r ≤ L(φ, l, u) + M(1 − y)
    seq(T1, T2)       s_i for i ∈ [l, u], Σ s_i = y; T1 on [l, i] and T2 on [i+1, u] when s_i
                      (n-ary: the right-nested chain; T2 on ∅ only if ρ(T2, ∅) = +∞)
    fallback          f_{i,j}, Σ f = y; Tj on [i, u] when f_{i,j}
    par[M]            p_j, Σ p_j ≥ M·y; Tj on [l, u] when p_j  (M = n: every child, y)
    timeout[t]        T on [l, min(u, l+t−1)], y
    repeat[a,b]       c_k for k ∈ [max(a,1), min(b, u−l+1)], Σ c_k = y; T^k on [l, u] when c_k,
                      T^k = seq(T, T^{k−1}) with splits leaving ≥ k−1 samples, T^1 = T

A node asked for the same segment by several parents' choices gets one merged
indicator y ≥ each of them, so it is encoded once per segment; a segment that
is empty has a static value ρ(node, ∅) ∈ {±∞}: +∞ needs nothing, −∞ forces
y = 0.  A choice with a single option reuses its parent's indicator.
"""
from __future__ import annotations

import functools
import math
from collections import defaultdict

from tbtc import ir
from tbtc.eval.reference import tree_robustness
from tbtc.eval.segments import OPERATOR_NAMES, child_path
from tbtc.milp.encode_expr import Group, Lin
from tbtc.milp.encode_stl import Encoder
from tbtc.passes import nnf

__all__ = ["encode_tree", "empty_value"]

INF = math.inf
Acts = dict[tuple[int, int], list[int | None]]


@functools.lru_cache(maxsize=4096)
def empty_value(node: ir.Tree) -> float:
    """ρ(node, ∅), from the reference evaluator (always ±∞)."""
    return tree_robustness(node, {}, 0, -1)


def encode_tree(tree: ir.Tree, enc: Encoder) -> None:
    """Require ρ(tree, [0, n−1]) ≥ r (rows in ``enc``; r is applied by the caller)."""
    _run(tree, enc, OPERATOR_NAMES[type(tree)], {(0, enc.n - 1): [None]})


def _merge(enc: Encoder, inds: list[int | None]) -> int | None:
    if any(y is None for y in inds):
        return None
    if len(inds) == 1:
        return inds[0]
    y = enc.var(0.0, 1.0, name="active").cols[0]
    enc.merged[y] = tuple(inds)
    for s in inds:
        enc.row(Lin((y, s), (1.0, -1.0), 0.0, -1.0, 1.0), 0.0, math.inf)
    return y


def _choose(enc: Encoder, y: int | None, options: list, key: tuple,
            at_least: int = 0) -> list[int | None]:
    """Binaries for ``options`` with Σ = y (``at_least`` M: Σ ≥ M·y); one option reuses y."""
    if not options:
        enc.forbid(y)
        return []
    if len(options) == 1 and not at_least:
        return [y]
    z = enc.binaries(len(options), key[0])
    cols = tuple(int(j) for j in z) + (() if y is None else (y,))
    if at_least:
        vals = (1.0,) * len(z) + (() if y is None else (-float(at_least),))
        enc.row(Lin(cols, vals, 0.0, -INF, INF), float(at_least) if y is None else 0.0, INF)
    else:
        vals = (1.0,) * len(z) + (() if y is None else (-1.0,))
        rhs = 1.0 if y is None else 0.0
        enc.row(Lin(cols, vals, 0.0, -INF, INF), rhs, rhs)
    enc.groups.append(Group(key, z, tuple(options)))
    enc.choices.append((tuple(int(j) for j in z), y, at_least))
    return [int(j) for j in z]


def _run(node: ir.Tree, enc: Encoder, path: str, acts: Acts) -> None:
    merged: dict[tuple[int, int], int | None] = {}
    for (l, u), inds in acts.items():
        y = _merge(enc, inds)
        if l > u:
            if empty_value(node) < INF:
                enc.forbid(y)
            continue
        merged[(l, u)] = y
    if merged:
        _expand(node, enc, path, merged)


@functools.singledispatch
def _expand(node: ir.Tree, enc: Encoder, path: str,
            acts: dict[tuple[int, int], int | None]) -> None:
    raise TypeError(f"not a tree node: {type(node).__name__}")


@_expand.register(ir.Leaf)
def _(node: ir.Leaf, enc: Encoder, path: str, acts) -> None:
    phi = nnf(node.formula)
    enc._keep.append(phi)
    for (l, u), y in acts.items():
        enc.require(phi, l, u, y)


@_expand.register(ir.Sequence)
def _(node: ir.Sequence, enc: Encoder, path: str, acts) -> None:
    kids = node.children
    current = acts
    for s in range(len(kids) - 1):
        rest_empty = empty_value(kids[-1]) if s == len(kids) - 2 else -INF
        first: Acts = defaultdict(list)
        rest: Acts = defaultdict(list)
        first_path = child_path(path, s, kids[s])
        for (l, u), y in current.items():
            splits = [i for i in range(l, u + 1) if i < u or rest_empty == INF]
            for i, z in zip(splits, _choose(enc, y, splits, ("seq", path, s, l, u, first_path))):
                first[(l, i)].append(z)
                if i < u:
                    rest[(i + 1, u)].append(z)
        _run(kids[s], enc, first_path, first)
        current = {k: _merge(enc, v) for k, v in rest.items()}
    last = len(kids) - 1
    _run(kids[last], enc, child_path(path, last, kids[last]),
         {k: [y] for k, y in current.items()})


@_expand.register(ir.Fallback)
def _(node: ir.Fallback, enc: Encoder, path: str, acts) -> None:
    child_acts: list[Acts] = [defaultdict(list) for _ in node.children]
    paths = tuple(child_path(path, j, c) for j, c in enumerate(node.children))
    for (l, u), y in acts.items():
        options = [(i, j) for i in range(l, u + 1) for j in range(len(node.children))]
        key = ("fallback", path, l, u, paths)
        for (i, j), z in zip(options, _choose(enc, y, options, key)):
            child_acts[j][(i, u)].append(z)
    for j, child in enumerate(node.children):
        _run(child, enc, paths[j], child_acts[j])


@_expand.register(ir.Parallel)
def _(node: ir.Parallel, enc: Encoder, path: str, acts) -> None:
    k = len(node.children)
    child_acts: list[Acts] = [defaultdict(list) for _ in node.children]
    for (l, u), y in acts.items():
        if node.m == k:
            chosen = [y] * k
        else:
            key = ("par", path, l, u, tuple(child_path(path, j, c)
                                            for j, c in enumerate(node.children)), node.m)
            chosen = _choose(enc, y, list(range(k)), key, at_least=node.m)
        for j, z in enumerate(chosen):
            child_acts[j][(l, u)].append(z)
    for j, child in enumerate(node.children):
        _run(child, enc, child_path(path, j, child), child_acts[j])


@_expand.register(ir.Timeout)
def _(node: ir.Timeout, enc: Encoder, path: str, acts) -> None:
    child: Acts = defaultdict(list)
    for (l, u), y in acts.items():
        child[(l, min(u, l + node.t - 1))].append(y)
    _run(node.child, enc, child_path(path, 0, node.child), child)


@_expand.register(ir.Repeat)
def _(node: ir.Repeat, enc: Encoder, path: str, acts) -> None:
    powers: dict[int, Acts] = defaultdict(lambda: defaultdict(list))
    rep_path = child_path(path, 0, node.child)
    for (l, u), y in acts.items():
        top = u - l + 1 if node.hi is None else min(node.hi, u - l + 1)
        counts = list(range(max(node.lo, 1), top + 1))
        for k, z in zip(counts, _choose(enc, y, counts, ("repeat", path, l, u, rep_path))):
            powers[k][(l, u)].append(z)
    child: Acts = defaultdict(list)
    for k in range(max(powers, default=0), 0, -1):
        for (l, u), inds in powers[k].items():
            y = _merge(enc, inds)
            if k == 1:
                child[(l, u)].append(y)
                continue
            splits = list(range(l, u - k + 2))
            for i, z in zip(splits, _choose(enc, y, splits, ("pow", path, k, l, u, rep_path))):
                child[(l, i)].append(z)
                powers[k - 1][(i + 1, u)].append(z)
    _run(node.child, enc, rep_path, child)

