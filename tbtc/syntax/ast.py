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
    "Number", "Name", "Call", "Bool", "Inf", "Timed", "Interval", "PeriodStmt", "Unary",
    "Binary", "Temporal", "UntilNode", "SinceNode", "TreeCall", "Index", "QuantKind", "Quant",
    "Array", "Node",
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
    PREVIOUS = "Y"


class TempKind(enum.Enum):
    ALWAYS = "G"
    EVENTUALLY = "F"
    HISTORICALLY = "H"
    ONCE = "O"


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
class Timed:
    """``value unit``: a duration in an interval or a timeout (unit ``s`` or ``ms``)."""

    value: "Node"
    unit: str
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Interval:
    lo: "Node | Timed"
    hi: "Node | Timed | Inf"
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
class SinceNode:
    """``left S[a, b] right``: the past twin of :class:`UntilNode` (same precedence)."""

    interval: Interval | None
    left: "Node"
    right: "Node"
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class TreeCall:
    """A tree constructor: ``seq(...)``, ``par[M](...)``, ``repeat[a, b](T)``, ..."""

    kind: TreeKind
    params: tuple["Node | Inf", ...]
    args: tuple["Node", ...]
    span: Span | None = _span()


class QuantKind(enum.Enum):
    """The bounded quantifiers of LANGUAGE.md §10: two over formulas, three over expressions."""

    ALL = "all"
    ANY = "any"
    SUM = "sum"
    MIN = "min"
    MAX = "max"

    @property
    def is_formula(self) -> bool:
        return self in (QuantKind.ALL, QuantKind.ANY)


@dataclass(frozen=True, slots=True)
class Index:
    """``name[index]``: one element of an indexed signal or const."""

    name: str
    index: "Node"
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Quant:
    """``op var in lo..hi: body``; the body extends as far right as possible."""

    op: QuantKind
    var: str
    lo: "Node"
    hi: "Node"
    body: "Node"
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Array:
    """``[e1, ..., en]``: the value of an indexed const."""

    items: tuple["Node", ...]
    span: Span | None = _span()


Node = Union[Number, Name, Call, Bool, Unary, Binary, Temporal, UntilNode, SinceNode, TreeCall,
             Index, Quant]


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
    sizes: tuple[Node | None, ...] = ()      # per name, K of `name[K]`; () when none is indexed


@dataclass(frozen=True, slots=True)
class ConstStmt:
    name: str
    value: Node | Array
    name_span: Span | None = _span()
    span: Span | None = _span()
    size: Node | None = None              # K of `const name[K] = [...]`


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


@dataclass(frozen=True, slots=True)
class PeriodStmt:
    """``period = value [unit]``: the sampling period (a param named ``period``, seconds)."""

    value: Node
    unit: str | None
    span: Span | None = _span()


Stmt = Union[Import, SignalStmt, ConstStmt, ParamStmt, LetStmt, TbtStmt, PeriodStmt]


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
