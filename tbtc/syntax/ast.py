"""The surface syntax tree: what the parser produces, before names are resolved.

It keeps everything a formatter needs (macros, consts, spelling of numbers,
comments), while :mod:`tbtc.ir` keeps only the meaning.  Spans are excluded
from equality, so ``parse(format(m)) == m``.
"""
from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Union

from tbtc.ir import Span

__all__ = [
    "BinKind", "UnKind", "TempKind", "TreeKind",
    "Number", "Name", "Call", "Bool", "Inf", "Interval", "Unary", "Binary", "Temporal",
    "UntilNode", "TreeCall", "Node",
    "Import", "SignalStmt", "ConstStmt", "ParamStmt", "LetStmt", "TbtStmt", "Stmt",
    "Comment", "Module",
]


def _span() -> Span | None:
    return field(default=None, compare=False, repr=False)  # type: ignore[return-value]


class BinKind(enum.Enum):
    """Binary operators with their canonical spelling and precedence (higher binds tighter)."""

    IFF = ("iff", 1)
    IMPLIES = ("implies", 2)
    OR = ("or", 3)
    AND = ("and", 4)
    LT = ("<", 7)
    LE = ("<=", 7)
    GT = (">", 7)
    GE = (">=", 7)
    EQ = ("==", 7)
    NE = ("!=", 7)
    ADD = ("+", 8)
    SUB = ("-", 8)
    MUL = ("*", 9)
    DIV = ("/", 9)
    POW = ("^", 11)

    @property
    def symbol(self) -> str:
        return self.value[0]

    @property
    def prec(self) -> int:
        return self.value[1]


class UnKind(enum.Enum):
    NEG = "-"
    NOT = "not"
    NEXT = "X"


class TempKind(enum.Enum):
    ALWAYS = "G"
    EVENTUALLY = "F"


class TreeKind(enum.Enum):
    SEQ = "seq"
    FALLBACK = "fallback"
    PAR = "par"
    TIMEOUT = "timeout"
    REPEAT = "repeat"
    LEAF = "leaf"


@dataclass(frozen=True, slots=True)
class Number:
    value: float
    text: str = field(default="", compare=False)
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Name:
    id: str
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Call:
    """``name(args)``: a built-in function or a macro with parameters."""

    name: str
    args: tuple["Node", ...]
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Bool:
    value: bool
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Inf:
    """``inf`` as an interval's upper bound."""

    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Interval:
    lo: "Node"
    hi: "Node | Inf"
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Unary:
    op: UnKind
    arg: "Node"
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Binary:
    op: BinKind
    left: "Node"
    right: "Node"
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Temporal:
    op: TempKind
    interval: Interval | None
    arg: "Node"
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class UntilNode:
    """``left U right``, or ``left R right`` when ``release`` (the same precedence)."""

    interval: Interval | None
    left: "Node"
    right: "Node"
    span: Span | None = _span()
    release: bool = False


@dataclass(frozen=True, slots=True)
class TreeCall:
    """A tree constructor: ``seq(...)``, ``par[M](...)``, ``repeat[a, b](T)``, ..."""

    kind: TreeKind
    params: tuple["Node | Inf", ...]
    args: tuple["Node", ...]
    span: Span | None = _span()


Node = Union[Number, Name, Call, Bool, Unary, Binary, Temporal, UntilNode, TreeCall]


# ------------------------------------------------------------------ statements
@dataclass(frozen=True, slots=True)
class Import:
    path: str
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class SignalStmt:
    names: tuple[str, ...]
    type: str
    bounds: tuple[Node, Node] | None
    name_spans: tuple[Span | None, ...] = field(default=(), compare=False, repr=False)
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class ConstStmt:
    name: str
    value: Node
    name_span: Span | None = _span()
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class ParamStmt:
    name: str
    value: Node
    name_span: Span | None = _span()
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class LetStmt:
    name: str
    formals: tuple[str, ...] | None    # None: no parentheses; () : empty list
    body: Node
    name_span: Span | None = _span()
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class TbtStmt:
    name: str
    body: Node
    name_span: Span | None = _span()
    span: Span | None = _span()


Stmt = Union[Import, SignalStmt, ConstStmt, ParamStmt, LetStmt, TbtStmt]


@dataclass(frozen=True, slots=True)
class Comment:
    text: str           # including the leading '#'
    line: int
    own_line: bool      # True when nothing but white space precedes it on its line


@dataclass(frozen=True, slots=True)
class Module:
    stmts: tuple[Stmt, ...]
    comments: tuple[Comment, ...] = field(default=(), compare=False, repr=False)
    file: str = field(default="<string>", compare=False)
