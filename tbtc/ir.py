"""The checked intermediate representation of a TBT specification.

Every node is a frozen, slotted dataclass with tuple children and a ``span``
that is excluded from equality (two specs are equal when they mean the same
thing, wherever they were written).  Names are resolved, macros expanded and
constants folded: intervals are whole numbers, ``hi is None`` means ``inf``.

Three kinds of node:

* expressions (:data:`Expr`): real-valued functions of one sample;
* formulas (:data:`Formula`): STL over signals, robustness per LANGUAGE.md §6;
* trees (:data:`Tree`): behaviour-tree operators over formula leaves.
"""
from __future__ import annotations

import dataclasses
import enum
from dataclasses import dataclass, field
from typing import Union

from tbtc.errors import UsageError
from tbtc.span import Span

__all__ = [
    "Span", "Node", "SigType", "ArithOp", "Func", "Cmp",
    "Num", "Var", "Neg", "BinOp", "Call",
    "BoolConst", "BoolVar", "Compare", "Not", "And", "Or", "Implies", "Iff",
    "Next", "Eventually", "Always", "Until", "Release", "Previous", "Once", "Historically",
    "Since", "PAST_TYPES",
    "Leaf", "Sequence", "Fallback", "Parallel", "Timeout", "Repeat",
    "SignalDecl", "TreeDecl", "Spec", "element_name", "indexed_base",
    "Expr", "Formula", "Tree", "EXPR_TYPES", "FORMULA_TYPES", "TREE_TYPES",
]


def _span() -> Span | None:
    return field(default=None, compare=False, repr=False)  # type: ignore[return-value]


_SMALL = 4      # depth up to which Node.__eq__ recurses: 4 levels, no blow-up on a DAG


class Node:
    """The base of expression, formula and tree nodes: a hash and a depth fixed at birth.

    Macros make the IR a DAG (``let a1 = a0 and a0`` holds ``a0`` twice), so the
    dataclass-generated ``__hash__``/``__eq__``, which recurse into every child,
    would take time exponential in the number of macros, and recurse as deep as
    the spec nests.  Here the hash and the depth are computed once from the
    children's (O(1) per node), and equality walks pairs of nodes with an explicit
    stack, visiting each pair once: O(size of the DAG), no recursion.  So is
    ``sugared``: whether an operator written with others (``DEFINED``) stands here
    or below, which tells a backend in O(1) that :func:`tbtc.passes.core` has
    nothing to write out.
    """

    __slots__ = ("_hash", "_depth", "_sugared")
    _keys: tuple[str, ...] = ()          # the fields that take part in equality
    DEFINED = False                      # True: tbtc.semantics defines it by other operators

    def __post_init__(self) -> None:
        values = tuple(getattr(self, k) for k in self._keys)
        depth, sugared = 0, self.DEFINED
        for v in values:
            if isinstance(v, Node):
                depth, sugared = max(depth, v._depth), sugared or v._sugared
            elif isinstance(v, tuple):
                for x in v:
                    if isinstance(x, Node):
                        depth, sugared = max(depth, x._depth), sugared or x._sugared
        object.__setattr__(self, "_hash", hash((type(self).__name__,) + values))
        object.__setattr__(self, "_depth", depth + 1)
        object.__setattr__(self, "_sugared", sugared)

    @property
    def depth(self) -> int:
        """Nodes on the longest path from here to a leaf (an atom has depth 1)."""
        return self._depth

    @property
    def sugared(self) -> bool:
        """Whether a ``DEFINED`` operator (release) is this node or below it."""
        return self._sugared

    def __hash__(self) -> int:
        return self._hash

    def __eq__(self, other: object) -> bool:
        if self is other:
            return True
        if other.__class__ is not self.__class__:
            return NotImplemented
        if self._hash != other._hash:  # type: ignore[attr-defined]
            return False
        if self._depth <= _SMALL:
            # an atom's few nodes field by field: ~10x faster than the pair walk, and a
            # 10^5-term chain of a few distinct atoms compares them at every cache hit
            for k in self._keys:
                a, b = getattr(self, k), getattr(other, k)
                if a is not b and not a == b:
                    return False
            return True
        return _same(self, other)

    def _short_repr(self) -> str:
        return f"{type(self).__name__}(... {self._depth} levels deep, shared or long ...)"

    def __setstate__(self, state: list) -> None:
        # string hashes differ between processes: a node unpickled elsewhere rehashes
        for f, v in zip(dataclasses.fields(self), state):  # type: ignore[arg-type]
            object.__setattr__(self, f.name, v)
        Node.__post_init__(self)


def _same(a: Node, b: Node) -> bool:
    """Structural equality of two DAGs, each pair of nodes compared once."""
    seen: set[tuple[int, int]] = set()
    stack: list[tuple[object, object]] = [(a, b)]
    while stack:
        x, y = stack.pop()
        if x is y:
            continue
        if isinstance(x, Node):
            if x.__class__ is not y.__class__ or x._hash != y._hash:  # type: ignore[attr-defined]
                return False
            pair = (id(x), id(y))
            if pair not in seen:
                seen.add(pair)
                stack.extend((getattr(x, k), getattr(y, k)) for k in x._keys)
        elif isinstance(x, tuple):
            if not isinstance(y, tuple) or len(x) != len(y):
                return False
            stack.extend(zip(x, y))
        elif isinstance(y, (Node, tuple)) or not x == y:
            return False
    return True


def _expands_within(node: Node, cap: int) -> bool:
    """Whether ``node`` written out as a tree has at most ``cap`` nodes."""
    stack, count = [node], 0
    while stack:
        x = stack.pop()
        count += 1
        if count > cap:
            return False
        for k in x._keys:
            v = getattr(x, k)
            stack.extend(c for c in (v if isinstance(v, tuple) else (v,)) if isinstance(c, Node))
    return True


def _node(cls: type) -> type:
    """A frozen, slotted dataclass whose hash, depth and equality are :class:`Node`'s."""
    cls = dataclass(frozen=True, slots=True)(cls)
    cls._keys = tuple(f.name for f in dataclasses.fields(cls) if f.compare)
    full = cls.__repr__

    def __repr__(self) -> str:       # a DAG written out can be exponential, and deep
        return full(self) if _expands_within(self, 2000) else self._short_repr()
    cls.__repr__ = __repr__
    cls.__hash__ = Node.__hash__        # dataclass generated recursive ones; take ours back
    cls.__eq__ = Node.__eq__
    cls.__setstate__ = Node.__setstate__
    return cls


class SigType(enum.Enum):
    REAL = "real"
    INT = "int"
    BOOL = "bool"


class ArithOp(enum.Enum):
    ADD = "+"
    SUB = "-"
    MUL = "*"
    DIV = "/"
    POW = "^"


class Func(enum.Enum):
    """Built-in functions of expressions, with their arity."""

    ABS = ("abs", 1)
    MIN = ("min", -2)     # two or more arguments
    MAX = ("max", -2)
    SQRT = ("sqrt", 1)
    EXP = ("exp", 1)
    LOG = ("log", 1)
    SIN = ("sin", 1)
    COS = ("cos", 1)
    TAN = ("tan", 1)
    ATAN2 = ("atan2", 2)
    HYPOT = ("hypot", -2)
    DEG = ("deg", 1)
    RAD = ("rad", 1)

    @property
    def fname(self) -> str:
        return self.value[0]

    @property
    def arity(self) -> int:
        """Exact arity when positive; ``-k`` means at least ``k`` arguments."""
        return self.value[1]

    @classmethod
    def by_name(cls, name: str) -> "Func | None":
        return _FUNC_BY_NAME.get(name)


_FUNC_BY_NAME: dict[str, Func] = {f.fname: f for f in Func}


class Cmp(enum.Enum):
    LT = "<"
    LE = "<="
    GT = ">"
    GE = ">="
    EQ = "=="
    NE = "!="


# --------------------------------------------------------------------- expressions
@_node
class Num(Node):
    value: float
    span: Span | None = _span()


@_node
class Var(Node):
    """A signal's value at the current sample (bool signals read as 0/1)."""

    name: str
    span: Span | None = _span()


@_node
class Neg(Node):
    arg: "Expr"
    span: Span | None = _span()


@_node
class BinOp(Node):
    op: ArithOp
    left: "Expr"
    right: "Expr"
    span: Span | None = _span()


@_node
class Call(Node):
    func: Func
    args: tuple["Expr", ...]
    span: Span | None = _span()


Expr = Union[Num, Var, Neg, BinOp, Call]
EXPR_TYPES = (Num, Var, Neg, BinOp, Call)


# --------------------------------------------------------------------- formulas
@_node
class BoolConst(Node):
    """``true`` (+inf) or ``false`` (-inf) on every trace."""

    value: bool
    span: Span | None = _span()


@_node
class BoolVar(Node):
    """A bool signal used as an atom: robustness 2b - 1."""

    name: str
    span: Span | None = _span()


@_node
class Compare(Node):
    op: Cmp
    left: Expr
    right: Expr
    span: Span | None = _span()


@_node
class Not(Node):
    arg: "Formula"
    span: Span | None = _span()


@_node
class And(Node):
    left: "Formula"
    right: "Formula"
    span: Span | None = _span()


@_node
class Or(Node):
    left: "Formula"
    right: "Formula"
    span: Span | None = _span()


@_node
class Implies(Node):
    left: "Formula"
    right: "Formula"
    span: Span | None = _span()


@_node
class Iff(Node):
    left: "Formula"
    right: "Formula"
    span: Span | None = _span()


@_node
class Next(Node):
    arg: "Formula"
    span: Span | None = _span()


@_node
class Eventually(Node):
    """``F[lo, hi] arg``; ``hi is None`` is unbounded (i ranges up to m - 1)."""

    lo: int
    hi: int | None
    arg: "Formula"
    span: Span | None = _span()


@_node
class Always(Node):
    """``G[lo, hi] arg``; ``hi is None`` is unbounded (i ranges up to m - 1)."""

    lo: int
    hi: int | None
    arg: "Formula"
    span: Span | None = _span()


@_node
class Until(Node):
    """``left U[lo, hi] right``; ``hi is None`` is unbounded."""

    lo: int
    hi: int | None
    left: "Formula"
    right: "Formula"
    span: Span | None = _span()


@_node
class Release(Node):
    """``left R[lo, hi] right``, the dual of until: ``not (not left U[lo, hi] not right)``."""

    DEFINED = True
    lo: int
    hi: int | None
    left: "Formula"
    right: "Formula"
    span: Span | None = _span()


# past-time operators (LANGUAGE.md §11): read positions before the current one, never
# before the first position of the (segment's) trace
@_node
class Previous(Node):
    """``Y arg``: arg at the position before; −∞ at the first position."""

    arg: "Formula"
    span: Span | None = _span()


@_node
class Once(Node):
    """``O[lo, hi] arg``: the max of arg over positions i − hi … i − lo (≥ 0); ``hi is None``
    looks back to the first position."""

    lo: int
    hi: int | None
    arg: "Formula"
    span: Span | None = _span()


@_node
class Historically(Node):
    """``H[lo, hi] arg``: the min over the positions of :class:`Once`."""

    lo: int
    hi: int | None
    arg: "Formula"
    span: Span | None = _span()


@_node
class Since(Node):
    """``left S[lo, hi] right``: max over k ∈ [i − hi, i − lo], k ≥ 0, of
    min(right at k, left at k + 1 … i)."""

    lo: int
    hi: int | None
    left: "Formula"
    right: "Formula"
    span: Span | None = _span()


Formula = Union[BoolConst, BoolVar, Compare, Not, And, Or, Implies, Iff,
                Next, Eventually, Always, Until, Release, Previous, Once, Historically, Since]
FORMULA_TYPES = (BoolConst, BoolVar, Compare, Not, And, Or, Implies, Iff,
                 Next, Eventually, Always, Until, Release, Previous, Once, Historically, Since)
PAST_TYPES = (Previous, Once, Historically, Since)


# --------------------------------------------------------------------- trees
# ``label`` is the name of the ``let`` that produced the node, if any; it names
# the node in segmentation output and is part of equality.
@_node
class Leaf(Node):
    formula: Formula
    label: str | None = None
    span: Span | None = _span()


@_node
class Sequence(Node):
    """``seq(T1, ..., Tn)``, n >= 2, meaning the right-nested binary sequence."""

    children: tuple["Tree", ...]
    label: str | None = None
    span: Span | None = _span()


@_node
class Fallback(Node):
    children: tuple["Tree", ...]
    label: str | None = None
    span: Span | None = _span()


@_node
class Parallel(Node):
    """``par[m](T1, ..., Tn)``: the m-th largest child value, 1 <= m <= n."""

    m: int
    children: tuple["Tree", ...]
    label: str | None = None
    span: Span | None = _span()


@_node
class Timeout(Node):
    t: int
    child: "Tree"
    label: str | None = None
    span: Span | None = _span()


@_node
class Repeat(Node):
    """``repeat[lo, hi](T)``; ``hi is None`` means ``inf``."""

    lo: int
    hi: int | None
    child: "Tree"
    label: str | None = None
    span: Span | None = _span()


Tree = Union[Leaf, Sequence, Fallback, Parallel, Timeout, Repeat]
TREE_TYPES = (Leaf, Sequence, Fallback, Parallel, Timeout, Repeat)


# --------------------------------------------------------------------- the spec
@dataclass(frozen=True, slots=True)
class SignalDecl:
    name: str
    type: SigType
    lo: float | None = None
    hi: float | None = None
    span: Span | None = _span()

    @property
    def bounds(self) -> tuple[float, float] | None:
        """Declared bounds; a bool signal is always within [0, 1]."""
        if self.type is SigType.BOOL:
            return (0.0, 1.0)
        if self.lo is None or self.hi is None:
            return None
        return (self.lo, self.hi)


def element_name(base: str, k: int) -> str:
    """The signal (trace column) of element ``k`` of ``signal base[K]`` (LANGUAGE.md §10).

    >>> element_name("hx", 3), indexed_base("hx[3]"), indexed_base("x")
    ('hx[3]', 'hx', None)
    """
    return f"{base}[{k}]"


def indexed_base(name: str) -> str | None:
    """``base`` of an element's name ``base[k]``, None for a plain signal (a name with a
    bracket comes only from an indexed declaration)."""
    base, bracket, _ = name.partition("[")
    return base if bracket else None


@dataclass(frozen=True, slots=True)
class TreeDecl:
    name: str
    tree: Tree
    span: Span | None = _span()


@dataclass(frozen=True, slots=True, eq=False)
class Spec:
    """A checked specification as data: its signals and its named trees.

    :func:`tbtc.load` and :func:`tbtc.loads` return a :class:`tbtc.Spec`, this data with
    the backends' methods (``robustness``, ``evaluate``, ``monitor``, ``repair``); the IR
    itself imports nothing above it.  Two specs are equal when their signals, trees and
    parameters are, whichever of the two classes holds them and wherever they were read.
    """

    signals: tuple[SignalDecl, ...]
    tbts: tuple[TreeDecl, ...]
    params: tuple[tuple[str, float], ...] = ()
    file: str | None = field(default=None, compare=False)

    def _key(self) -> tuple:
        return (self.signals, self.tbts, self.params)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Spec):
            return NotImplemented
        return self._key() == other._key()

    def __hash__(self) -> int:
        return hash(self._key())

    # ---- lookup
    @property
    def trees(self) -> list[str]:
        """Names of the file's ``tbt`` statements, in order."""
        return [d.name for d in self.tbts]

    @property
    def signal_names(self) -> list[str]:
        return [s.name for s in self.signals]

    def signal(self, name: str) -> SignalDecl:
        for s in self.signals:
            if s.name == name:
                return s
        raise KeyError(name)

    def default_tree_name(self) -> str:
        names = self.trees
        if "main" in names:
            return "main"
        if len(names) == 1:
            return names[0]
        if not names:
            raise UsageError(f"{self.file or 'the spec'} defines no `tbt`; add one, e.g. "
                             "`tbt main = ...`")
        raise UsageError(f"{self.file or 'the spec'} defines several trees and none is called "
                         f"`main`; choose one with tree=NAME (one of: {', '.join(names)})")

    def tree(self, name: str | None = None) -> Tree:
        """The tree called ``name`` (default: ``main``, else the only one)."""
        name = self.default_tree_name() if name is None else name
        for d in self.tbts:
            if d.name == name:
                return d.tree
        raise UsageError(f"no tree called `{name}`" +
                         (f"; the spec has: {', '.join(self.trees)}" if self.trees else ""))
