"""Walking the IR as the DAG it is: children, shared nodes, and cached facts.

A macro used twice is one node with two parents (:mod:`tbtc.elaborate`), so a
walk that recurses into every child visits a node once per *path* to it —
2^k times at the bottom of ``let a{i} = a{i-1} and a{i-1}`` for k lines.  Walks
that compute one value per node therefore either go through :func:`node_fact`
(a cache keyed by the node object, :func:`by_node`) or keep a memo of the nodes
:func:`shared` reports.

Those caches are keyed by identity, not by equality.  Equal nodes are not one object
(``Num(1.0)`` written twice, or the same spec loaded again), and a dict keyed by the
node compares a distinct equal node with :func:`tbtc.ir._same`, a walk of the whole
subtree, on every lookup: a 1000-step repair of a Racecar demo spent ~10 ms per demo
there (tens of ms under cProfile), most of it on specs loaded afresh per demo.  By
identity a lookup is O(1) and a fact is computed once per node object.
"""
from __future__ import annotations

import functools
import threading
from collections import OrderedDict
from typing import Callable, Iterator, TypeVar

from tbtc import ir

__all__ = ["children", "shared", "node_fact", "by_node", "memo_walk", "walk"]

T = TypeVar("T")

_FACTS = 1 << 17      # nodes per cached fact: a bound on memory in long-lived processes


def children(node: ir.Node) -> Iterator[ir.Node]:
    """The node's children, in field order (tuples of children flattened)."""
    for k in node._keys:
        v = getattr(node, k)
        if isinstance(v, ir.Node):
            yield v
        elif isinstance(v, tuple):
            for x in v:
                if isinstance(x, ir.Node):
                    yield x


def walk(root: ir.Node) -> Iterator[ir.Node]:
    """Every distinct node reachable from ``root`` once, children before parents."""
    seen: set[int] = set()
    stack: list[tuple[ir.Node, bool]] = [(root, False)]
    while stack:
        node, done = stack.pop()
        if done:
            yield node
            continue
        if id(node) in seen:
            continue
        seen.add(id(node))
        stack.append((node, True))
        stack.extend((c, False) for c in children(node) if id(c) not in seen)


_computing = threading.local()     # how many by_node functions are computing, this thread


def by_node(maxsize: int) -> Callable[[Callable[[ir.Node], T]], Callable[[ir.Node], T]]:
    """Decorator: ``fn(node)`` cached by the node object (its ``id``, the node kept alive
    by the entry, so the id stays its own), the oldest entries dropped down to
    ``maxsize`` whenever no cached function is computing in this thread.  Not before:
    a fact of a spec larger than ``maxsize`` whose nodes ask another fact of the same
    nodes would find the first ones dropped and compute them again (4x the work on a
    10^5-term chain).  For pure functions of a node's structure this returns what an
    equality-keyed cache would, without comparing nodes; ``fn.cache_clear()`` empties it.
    """
    def decorate(fn: Callable[[ir.Node], T]) -> Callable[[ir.Node], T]:
        # an OrderedDict: popping the oldest is O(1); a dict's next(iter(d)) would walk
        # past the slots its earlier deletions left, O(maxsize) each time
        cache: OrderedDict[int, tuple[ir.Node, T]] = OrderedDict()

        @functools.wraps(fn)
        def cached(node: ir.Node) -> T:
            hit = cache.get(id(node))
            if hit is not None:
                return hit[1]
            depth = getattr(_computing, "depth", 0)
            _computing.depth = depth + 1
            try:
                value = fn(node)
            finally:
                _computing.depth = depth
            cache[id(node)] = (node, value)
            if depth == 0:
                try:
                    while len(cache) > maxsize:
                        cache.popitem(last=False)
                except KeyError:                    # another thread's doing
                    pass
            return value
        cached.cache_clear = cache.clear  # type: ignore[attr-defined]
        return cached
    return decorate


@by_node(1024)
def shared(root: ir.Node) -> frozenset[int]:
    """``id``s of the nodes under ``root`` reached through two or more parents.

    A walk that memoizes these (and only these) does O(distinct nodes) work and
    keeps no more results alive than there are shared nodes.  The cache holds
    ``root``, so the ids stay those of live nodes; it is keyed by ``root`` itself
    (:func:`by_node`): the ids of an equal but distinct root's nodes would be no use.
    """
    parents: dict[int, int] = {}
    out: set[int] = set()
    seen: set[int] = set()
    stack = [root]
    while stack:
        node = stack.pop()
        if id(node) in seen:
            continue
        seen.add(id(node))
        for c in children(node):
            parents[id(c)] = parents.get(id(c), 0) + 1
            if parents[id(c)] == 2:
                out.add(id(c))
            stack.append(c)
    return frozenset(out)


def node_fact(fn: Callable[[ir.Node], T]) -> Callable[[ir.Node], T]:
    """A per-node fact computed from the children's facts, cached by node.

    The function's recursive calls must go through the decorated name, so each
    distinct node is computed once (children first, hence O(1) each).
    """
    return by_node(_FACTS)(fn)


def memo_walk(fn: Callable[..., T], share: Callable[[T], T] | None = None) -> Callable[..., T]:
    """``fn(node, *args)`` memoized by ``(id(node), args)`` while the outermost call runs.

    For builders that turn a DAG into another DAG (an operator per node): a node
    shared by two parents gets one result, built once; ``share`` wraps a result
    the second time it is handed out (an operator stepped by two parents must
    step once).  The memo lives only as long as the outermost call, and holds
    each node so that its id stays its own.
    """
    _active = threading.local()

    @functools.wraps(fn)
    def wrapper(node, *args):
        memo = getattr(_active, "memo", None)
        top = memo is None
        if top:
            memo = _active.memo = {}
            # wrap a node with several parents on its first handout too: the first parent
            # must not hold the bare operator, which steps on every call
            _active.shared = shared(node) if share is not None else frozenset()
        try:
            key = (id(node), args)
            hit = memo.get(key)
            if hit is None:
                result = fn(node, *args)
                wrapped = share is not None and id(node) in _active.shared
                hit = memo[key] = [node, share(result) if wrapped else result, wrapped]
            elif share is not None and not hit[2]:
                hit[1], hit[2] = share(hit[1]), True
            return hit[1]
        finally:
            if top:
                _active.memo = None
    return wrapper
