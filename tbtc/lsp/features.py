"""The answers to an editor's questions about an analysed document: hover, definition,
references, rename, completion, document symbols and semantic tokens, as plain values
(:mod:`tbtc.lsp.server` turns them into protocol messages)."""
from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

from tbtc import ir
from tbtc.elaborate import Fail, Kind
from tbtc.errors import TbtError
from tbtc.lsp.analysis import Analysis, Range, Workspace
from tbtc.lsp.index import (FUTURE_KEYWORDS, Def, FileIndex, Occurrence, Source, tokens,
                            word_at)
from tbtc.lsp.meaning import MEANING, node_matches
from tbtc.semantics import horizon, tree_children
from tbtc.span import Span
from tbtc.syntax import ast as A
from tbtc.syntax.fastparse import KEYWORDS
from tbtc.syntax.parser import parse
from tbtc.syntax.printer import format_module

__all__ = ["Location", "hover", "definition", "references", "rename", "completions",
           "symbols", "semantic_tokens", "formatted", "TOKEN_TYPES", "TOKEN_MODIFIERS",
           "RenameRefused"]

TOKEN_TYPES = ("keyword", "operator", "number", "comment", "string", "variable", "parameter",
               "function", "type", "class")
TOKEN_MODIFIERS = ("declaration", "readonly", "defaultLibrary")
_IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
_TYPES = {"real", "int", "bool"}


@dataclass(frozen=True)
class Location:
    path: Path
    range: Range


class RenameRefused(Exception):
    """The new name cannot be used; the message says why."""


# ------------------------------------------------------------------ resolving a name
def _occurrence(a: Analysis, line: int, column: int) -> Occurrence | None:
    return a.index.occurrence_at(line, column)


def _def_of(a: Analysis, occ: Occurrence, index: FileIndex | None = None) -> Def | None:
    if occ.formal_of is not None:
        return (index or a.index).formals.get((occ.formal_of, occ.name))
    for f in a.files.values():
        d = f.defs.get(occ.name)
        if d is not None:
            return d
    return None


def _location(a: Analysis, ws: Workspace, d: Def) -> Location:
    path = Path(d.span.file)
    f = a.files.get(path) or ws.index_of(path)
    source = f.source if f is not None else Source("")
    return Location(path, source.span_range(d.span))


def definition(ws: Workspace, a: Analysis, line: int, column: int) -> Location | None:
    occ = _occurrence(a, line, column)
    d = _def_of(a, occ) if occ is not None else None
    return _location(a, ws, d) if d is not None else None


def references(ws: Workspace, a: Analysis, line: int, column: int,
               include_declaration: bool = True) -> list[Location]:
    """Every place the name under the cursor is written: in the document, its imports and
    every open document that reads the file defining it."""
    occ = _occurrence(a, line, column)
    d = _def_of(a, occ) if occ is not None else None
    if occ is None or d is None:
        return []
    if occ.formal_of is not None:
        files = [a.index]
    else:
        home = Path(d.span.file)
        seen: dict[Path, FileIndex] = {}
        for other in [a, *ws.analyses.values()]:
            if home in other.files:
                seen.update(other.files)
        files = list(seen.values())
    out = []
    for f in files:
        for o in f.occurrences:
            if o.key == occ.key and (include_declaration or not o.is_def):
                assert f.path is not None
                out.append(Location(f.path, f.source.span_range(o.span)))
    return out


def rename(ws: Workspace, a: Analysis, line: int, column: int,
           new: str) -> dict[Path, list[Range]] | None:
    """The ranges to replace with ``new``, by file; None when nothing renameable is there."""
    occ = _occurrence(a, line, column)
    if occ is None or _def_of(a, occ) is None:
        return None
    if not _IDENT.match(new) or new in KEYWORDS or new in FUTURE_KEYWORDS:
        raise RenameRefused(f"`{new}` is not a name: a name is letters, digits and _, not "
                            "a keyword")
    if ir.Func.by_name(new) is not None:
        raise RenameRefused(f"`{new}` is a built-in function")
    taken = [f for f in a.files.values() if new in f.defs]
    if taken:
        raise RenameRefused(f"`{new}` is already defined in {taken[0].path}")
    # a macro's parameter of the new name would capture the renamed name in its body
    formals = {(owner, name) for f in a.files.values() for owner, name in f.formals}
    if (occ.formal_of, new) in formals or \
            occ.formal_of is None and any(name == new for _, name in formals):
        raise RenameRefused(f"`{new}` is the name of a macro's parameter")
    out: dict[Path, list[Range]] = {}
    for loc in references(ws, a, line, column):
        out.setdefault(loc.path, []).append(loc.range)
    return out


# ------------------------------------------------------------------ hover
def _number(v: float) -> str:
    return str(int(v)) if float(v).is_integer() and abs(v) < 1e15 else repr(v)


def _horizon_text(h: float) -> str:
    return "unbounded" if math.isinf(h) else f"{_number(h)} sample{'s' if h != 1 else ''}"


def _statement(stmt: A.Stmt, lines: int = 8) -> str:
    text = format_module(A.Module((stmt,))).rstrip("\n").split("\n")
    return "\n".join(text[:lines] + (["..."] if len(text) > lines else []))


def _describe(a: Analysis, d: Def) -> list[str]:
    el = a.elab
    if d.kind == "formal":
        return [f"parameter `{d.name}` of macro `{d.owner}`"]
    if d.kind == "signal":
        decl = el.signals.get(d.name) if el else None
        if decl is None:
            return ["signal"]
        bounds = "" if decl.lo is None else f", bounds [{_number(decl.lo)}, {_number(decl.hi)}]"
        return [f"{decl.type.value} signal{bounds}"]
    if d.kind in ("const", "param"):
        value = el.numbers.get(d.name) if el else None
        return [d.kind + ("" if value is None else f" = {_number(value)}")]
    if d.kind == "let":
        formals = getattr(d.stmt, "formals", None)
        if formals:
            return [f"macro of {len(formals)} parameter{'s' if len(formals) != 1 else ''}: "
                    "its kind is that of its body at each use"]
        value = el.lets.get(d.name) if el else None
        if value is None:
            return ["let"]
        return [f"let: {value.kind.value}", *_formula_horizon(value)]
    if d.kind == "tbt":
        tree = el.trees.get(d.name) if el else None
        body = getattr(d.stmt, "body", None)
        root = MEANING.get(body.kind.value) if isinstance(body, A.TreeCall) else None
        return ["tree" + ("" if tree is None else f" of {_tree_size(tree)} nodes"),
                *([root] if root else [])]
    return [d.kind]


def _tree_size(tree: ir.Tree) -> int:
    """Distinct tree nodes (a shared subtree counts once)."""
    seen, stack = set(), [tree]
    while stack:
        n = stack.pop()
        if id(n) not in seen:
            seen.add(id(n))
            stack.extend(tree_children(n))
    return len(seen)


def _formula_horizon(value) -> list[str]:
    if value.kind in (Kind.FORMULA, Kind.BOOLSIG):
        return [f"horizon: {_horizon_text(horizon(value.node))}"]
    return []


def hover(a: Analysis, line: int, column: int) -> tuple[str, Range] | None:
    """Markdown for the name or operator under the cursor, and the range it covers."""
    occ = _occurrence(a, line, column)
    source = a.index.source
    if occ is not None:
        d = _def_of(a, occ)
        rng = source.span_range(occ.span)
        if d is None:
            func = ir.Func.by_name(occ.name)
            if func is None:
                return None
            return f"built-in function `{func.fname}`", rng
        head = f"```tbt\n{_statement(d.stmt)}\n```" if d.kind != "formal" else ""
        where = f"defined at {Path(d.span.file).name}:{d.span.line}:{d.span.column}"
        return "\n\n".join(x for x in (head, *_describe(a, d), where) if x), rng
    word = word_at(source, line, column)
    if word is None or word[0] not in MEANING:
        return None
    text, start = word
    rng = source.span_range(Span(str(a.path), line, start, line, start + len(text)))
    lines = [f"**{text}**: {MEANING[text]}"]
    node = _innermost(a, line, column, text)
    if node is not None and a.elab is not None:
        lines += _node_horizon(a, node)
    return "\n\n".join(lines), rng


def _innermost(a: Analysis, line: int, column: int, word: str):
    best = None
    for span, node, owner in a.index.nodes:
        if owner is not None or not node_matches(node, word):
            continue
        if (span.line, span.column) <= (line, column) <= (span.end_line, span.end_column):
            if best is None or (span.line, span.column) >= (best[0].line, best[0].column):
                best = (span, node)
    return best[1] if best else None


def _node_horizon(a: Analysis, node) -> list[str]:
    assert a.elab is not None
    try:
        value = a.elab.value(node, {})
    except (Fail, RecursionError):
        return []
    return _formula_horizon(value)


# ------------------------------------------------------------------ completion, symbols
def completions(a: Analysis, line: int) -> list[tuple[str, str, str]]:
    """(label, kind, detail) of every name in scope at ``line``, keyword and built-in."""
    out: list[tuple[str, str, str]] = []
    for f in a.files.values():
        for d in f.defs.values():
            out.append((d.name, d.kind, f"{d.kind} ({Path(d.span.file).name})"))
    for stmt in a.index.module.stmts:
        if isinstance(stmt, A.LetStmt) and stmt.formals and stmt.span and \
                stmt.span.line <= line <= stmt.span.end_line:
            out.extend((n, "formal", f"parameter of {stmt.name}") for n in stmt.formals)
    out.extend((f.fname, "function", "built-in function") for f in ir.Func)
    out.extend((k, "keyword", MEANING.get(k, "keyword")) for k in sorted(KEYWORDS))
    out.extend((k, "operator", MEANING.get(k, "operator")) for k in
               ("<", "<=", ">", ">=", "==", "!=", "+", "-", "*", "/", "^", "->", "<->"))
    return out


def symbols(a: Analysis) -> list[tuple[str, str, Range, Range]]:
    """(name, kind, whole statement, name) of the document's definitions, in order."""
    out = []
    source = a.index.source
    for d in sorted(a.index.defs.values(), key=lambda d: (d.span.line, d.span.column)):
        out.append((d.name, d.kind, source.span_range(d.stmt.span or d.span),
                    source.span_range(d.span)))
    return out


def formatted(a: Analysis) -> str | None:
    """The document as ``tbtc fmt`` prints it; None when it does not parse."""
    if not a.parsed:
        return None
    try:
        return format_module(parse(a.index.source.text, str(a.path)))   # comments too
    except TbtError:
        return None


# ------------------------------------------------------------------ semantic tokens
def _token_class(a: Analysis, occ: Occurrence | None, text: str) -> tuple[str, int] | None:
    if occ is not None:
        d = _def_of(a, occ)
        kind = d.kind if d is not None else None
        mods = 1 if occ.is_def else 0
        if kind == "formal":
            return "parameter", mods
        if kind == "signal":
            return "variable", mods
        if kind in ("const", "param"):
            return "variable", mods | 2
        if kind == "let":
            return "function", mods
        if kind == "tbt":
            return "class", mods
        if ir.Func.by_name(text) is not None:
            return "function", 4
        return "variable", mods
    if text in _TYPES:
        return "type", 0
    if text in KEYWORDS or text in FUTURE_KEYWORDS:
        return "keyword", 0
    return None


def semantic_tokens(a: Analysis) -> list[int]:
    """The protocol's relative encoding: (Δline, Δstart, length, type, modifiers) per token."""
    source = a.index.source
    at = {(o.span.line, o.span.column): o for o in a.index.occurrences}
    classes: dict[tuple, tuple[int, int] | None] = {}      # a name's class, found once
    fixed = {kind: (TOKEN_TYPES.index(kind), 0)
             for kind in ("comment", "string", "number", "operator")}
    data: list[int] = []
    prev_line, prev_start = 0, 0
    for tok in tokens(source.text):
        cls = fixed.get(tok.kind)
        if cls is None:
            if tok.kind != "name":
                continue
            occ = at.get((tok.line, tok.column))
            key = (tok.text, occ.key, occ.is_def) if occ is not None else (tok.text,)
            if key in classes:
                cls = classes[key]
            else:
                got = _token_class(a, occ, tok.text)
                cls = classes[key] = None if got is None else (TOKEN_TYPES.index(got[0]),
                                                               got[1])
            if cls is None:
                continue
        if source.ascii:
            line, start, end = tok.line - 1, tok.column - 1, tok.column - 1 + len(tok.text)
        else:
            (line, start) = source.to_lsp(tok.line, tok.column)
            end = source.to_lsp(tok.line, tok.column + len(tok.text))[1]
        data += [line - prev_line, start - (prev_start if line == prev_line else 0),
                 end - start, cls[0], cls[1]]
        prev_line, prev_start = line, start
    return data
