"""Turn lark's parse errors into messages a user can act on.

Each rule below looks at the tokens around the error and, when it recognises a
common mistake, names it and says what to write instead; otherwise the message
lists what the grammar expected there.
"""
from __future__ import annotations

import difflib
from typing import Callable

from lark import Lark, Token
from lark.exceptions import UnexpectedCharacters, UnexpectedInput, UnexpectedToken

from tbtc.errors import Diagnostic
from tbtc.ir import Span

__all__ = ["explain_unexpected", "KEYWORDS", "OPERATOR_WORDS"]

KEYWORDS = frozenset(
    "signal const param let tbt import real int bool seq fallback par parallel timeout repeat "
    "leaf not and or implies iff true false inf G F U R X always eventually until release next "
    "in all any sum Y O H S previous once historically since period".split())
OPERATOR_WORDS = ("always", "eventually", "until", "release", "next", "previous", "once",
                  "historically", "since", "not", "and", "or", "implies",
                  "iff", "seq", "fallback", "par", "parallel", "timeout", "repeat", "leaf")
STATEMENT_WORDS = ("signal", "const", "param", "let", "tbt", "import", "period")
_PARAM_TREES = {"par": "par[M](T1, ..., Tn), e.g. `par[2](a, b, c)`",
                "parallel": "parallel[M](T1, ..., Tn), e.g. `parallel[2](a, b, c)`",
                "timeout": "timeout[t](T), e.g. `timeout[50](reach)`",
                "repeat": "repeat[a, b](T), e.g. `repeat[1, inf](T)`"}
_BINARY = {"and", "&", "or", "|", "implies", "->", "iff", "<->", "U", "until", "R", "release",
           "S", "since", "<", "<=", ">", ">=", "==", "!=", "+", "-", "*", "/", "^"}
_PREFIX = {"not", "!", "G", "always", "F", "eventually", "X", "next", "Y", "previous", "H",
           "historically", "O", "once"}
_OPERAND_END = {"NAME", "NUMBER"}
_NO_OPERAND = {")", ",", "]", "", ";", "="} | _BINARY - {"-"}


def _tspan(file: str, tok: Token, text: str) -> Span:
    if tok.type == "$END" or tok.line is None:
        line = text.count("\n") + 1
        col = len(text) - text.rfind("\n")
        stripped = text.rstrip()
        line = stripped.count("\n") + 1
        col = len(stripped) - stripped.rfind("\n")
        return Span(file, line, col, line, col + 1)
    return Span(file, tok.line, tok.column, tok.end_line or tok.line,
                tok.end_column or tok.column + len(tok))


def _tokens(parser: Lark, text: str) -> list[Token]:
    out: list[Token] = []
    try:
        for tok in parser.lex(text):
            out.append(tok)
    except UnexpectedInput:
        pass
    return out


def _shown(tok: Token) -> str:
    return "end of statement" if tok.type == "$END" else f"`{tok}`"


def _expected_words(parser: Lark, expected) -> str:
    names = []
    for term in sorted(expected or ()):
        if term == "NAME":
            names.append("a name")
        elif term == "NUMBER":
            names.append("a number")
        elif term == "STRING":
            names.append('a quoted path like "other.tbt"')
        elif term == "$END":
            names.append("the end of the statement")
        else:
            try:
                pattern = parser.get_terminal(term).pattern
            except KeyError:
                continue
            names.append(f"`{pattern.value}`" if pattern.type == "str" else term.lower())
    names = sorted(set(names))
    if len(names) > 8:
        names = names[:8] + ["..."]
    return ", ".join(names)


class _Ctx:
    """The tokens around a parse error."""

    def __init__(self, err: UnexpectedToken, text: str, file: str, parser: Lark) -> None:
        self.err, self.text, self.file, self.parser = err, text, file, parser
        self.tok: Token = err.token
        toks = _tokens(parser, text)
        if self.tok.type == "$END":
            self.before = toks
            self.after: list[Token] = []
        else:
            idx = next((i for i, t in enumerate(toks) if t.start_pos == self.tok.start_pos),
                       len(toks))
            self.before, self.after = toks[:idx], toks[idx + 1:]
        self.prev: Token | None = self.before[-1] if self.before else None
        self.cur = "" if self.tok.type == "$END" else str(self.tok)

    def diag(self, message: str, hint: str | None = None, tok: Token | None = None) -> Diagnostic:
        return Diagnostic(message, _tspan(self.file, tok or self.tok, self.text), hint)

    def unmatched(self, open_: str, close: str) -> Token | None:
        stack: list[Token] = []
        for t in self.before:
            if str(t) == open_:
                stack.append(t)
            elif str(t) == close and stack:
                stack.pop()
        return stack[-1] if stack else None


def _reserved_name(c: _Ctx) -> Diagnostic | None:
    if c.cur in KEYWORDS and "NAME" in (c.err.expected or ()):
        if c.prev is not None and str(c.prev) in STATEMENT_WORDS + (",",) or \
                c.cur in STATEMENT_WORDS:
            return c.diag(f"`{c.cur}` is a reserved keyword and cannot be used as a name",
                          f"choose another name, e.g. `{c.cur.lower()}_`")
    return None


def _misspelt_operator(c: _Ctx) -> Diagnostic | None:
    if c.prev is None or c.prev.type != "NAME" or c.cur in _BINARY or c.cur in (")", ",", "]", ""):
        return None
    word = str(c.prev)
    close = difflib.get_close_matches(word.lower(), OPERATOR_WORDS, n=1, cutoff=0.75)
    if word.lower() in OPERATOR_WORDS:
        close = [word.lower()]
    if not close:
        return None
    return c.diag(f"unknown operator `{word}`", f"did you mean `{close[0]}`?", c.prev)


def _doubled_symbol(c: _Ctx) -> Diagnostic | None:
    pair = (str(c.prev) if c.prev is not None else "") + c.cur
    if pair in ("&&", "||"):
        word = "and" if pair == "&&" else "or"
        return c.diag(f"`{pair}` is not an operator", f"write `{word}` (or `{pair[0]}`)", c.prev)
    if c.cur == "=" or (c.prev is not None and str(c.prev) == "=" and c.cur in (">", "<")):
        if c.cur == "=" and c.after and str(c.after[0]) == ">":
            return c.diag("`=>` is not an operator", "write `->` or `implies`")
        if c.cur == "=":
            return c.diag("`=` is not a comparison", "write `==` to compare for equality")
    if c.prev is not None and str(c.prev) == "==" and c.cur == ">":
        return c.diag("`==>` is not an operator", "write `->` or `implies`", c.prev)
    return None


def _parameterised_tree(c: _Ctx) -> Diagnostic | None:
    if c.prev is not None and str(c.prev) in _PARAM_TREES and c.cur == "(":
        word = str(c.prev)
        what = {"par": "the number M of children that must succeed",
                "parallel": "the number M of children that must succeed",
                "timeout": "a time bound t", "repeat": "the bounds [a, b] of the repetitions"}
        return c.diag(f"`{word}` needs {what[word]}", f"write {_PARAM_TREES[word]}", c.prev)
    return None


def _interval(c: _Ctx) -> Diagnostic | None:
    bracket = c.unmatched("[", "]")
    if bracket is None or c.prev is None:
        return None
    prev = str(c.prev)
    if c.cur == "inf" and prev in ("[", "("):
        return c.diag("`inf` is only allowed as an interval's upper bound",
                      "write `[a, inf]`, e.g. `G[0, inf]`")
    if prev == "[" and c.cur == ",":
        return c.diag("missing interval lower bound", "write `[a, b]`, e.g. `[0, 10]`")
    if prev == "," and c.cur == "]":
        return c.diag("missing interval upper bound", "write a number or `inf`, e.g. `[0, 10]`")
    if prev == "[" and c.cur == "]":
        return c.diag("empty interval", "write `[a, b]`, e.g. `[0, 10]`")
    if c.cur == "]" and "COMMA" in (c.err.expected or ()):
        return c.diag("an interval needs two bounds", "write `[a, b]`: `[0, 5]` means the "
                      "samples 0 to 5 from now")
    return None


def _parenthesis(c: _Ctx) -> Diagnostic | None:
    if c.cur == ")" and c.unmatched("(", ")") is None:
        return c.diag("unbalanced parenthesis: this `)` has no matching `(`",
                      "remove it or add the `(` it closes")
    if c.cur == "]" and c.unmatched("[", "]") is None:
        return c.diag("unbalanced bracket: this `]` has no matching `[`", None)
    opened = c.unmatched("(", ")")
    if opened is not None and (c.tok.type == "$END" or c.cur == ";"):
        return Diagnostic(f"unbalanced parenthesis: the `(` at line {opened.line}, column "
                          f"{opened.column} is never closed",
                          _tspan(c.file, opened, c.text), "add the missing `)`")
    return None


def _missing_operand(c: _Ctx) -> Diagnostic | None:
    if c.prev is None:
        return None
    prev = str(c.prev)
    if (prev in _BINARY or prev in _PREFIX) and c.cur in _NO_OPERAND:
        return c.diag(f"missing operand after `{prev}`",
                      "write a formula or expression after it, e.g. `x > 0`", c.prev)
    if prev == "]" and c.cur in _NO_OPERAND:
        return c.diag("missing operand after the interval",
                      "write the formula it applies to, e.g. `G[0, 5] x > 0`", c.prev)
    if prev == "=" and c.cur in _NO_OPERAND:
        return c.diag("missing definition after `=`", None, c.prev)
    if prev in ("(", ",", "=") and c.cur in _BINARY:
        return c.diag(f"missing operand before `{c.cur}`", None)
    return None


def _statement(c: _Ctx) -> Diagnostic | None:
    if c.before:
        if str(c.before[0]) == "signal" and c.tok.type == "NAME" and prev_is(c, ":"):
            return c.diag(f"unknown type `{c.cur}`", "use `real`, `int` or `bool`")
        return None
    close = difflib.get_close_matches(c.cur.lower(), STATEMENT_WORDS, n=1, cutoff=0.6)
    hint = f"did you mean `{close[0]}`?" if close else \
        "every statement starts with `signal`, `const`, `param`, `let`, `tbt` or `import`"
    return c.diag(f"expected a statement, found {_shown(c.tok)}", hint)


def prev_is(c: _Ctx, text: str) -> bool:
    return c.prev is not None and str(c.prev) == text


def _juxtaposed(c: _Ctx) -> Diagnostic | None:
    if c.prev is None:
        return None
    if c.tok.type == "NAME":
        close = difflib.get_close_matches(c.cur.lower(), OPERATOR_WORDS, n=1, cutoff=0.75)
        if close:
            return c.diag(f"unknown operator `{c.cur}`", f"did you mean `{close[0]}`?")
    ends = c.prev.type in _OPERAND_END or str(c.prev) in (")", "true", "false")
    starts = c.tok.type in ("NAME", "NUMBER") or c.cur in ("(", "true", "false") or \
        c.cur in _PREFIX
    if ends and starts:
        return c.diag(f"missing operator between `{c.prev}` and `{c.cur}`",
                      "combine formulas with `and` / `or`, or expressions with `+ - * /`")
    return None


_RULES: tuple[Callable[[_Ctx], Diagnostic | None], ...] = (
    _statement, _reserved_name, _doubled_symbol, _parameterised_tree, _misspelt_operator,
    _interval, _parenthesis, _missing_operand, _juxtaposed)


def explain_unexpected(err: UnexpectedInput, text: str, file: str, parser: Lark) -> Diagnostic:
    """One diagnostic for a lark error, labelled when the mistake is a common one."""
    if isinstance(err, UnexpectedCharacters):
        ch = text[err.pos_in_stream] if err.pos_in_stream < len(text) else ""
        span = Span(file, err.line, err.column, err.line, err.column + 1)
        hints = {"'": 'a path is written in double quotes: import "other.tbt"',
                 "{": "group with parentheses `( )`", "}": "group with parentheses `( )`",
                 "~": "write `not`", "%": "there is no modulo operator"}
        return Diagnostic(f"unexpected character `{ch}`", span, hints.get(ch))
    if isinstance(err, UnexpectedToken):
        ctx = _Ctx(err, text, file, parser)
        for rule in _RULES:
            diag = rule(ctx)
            if diag is not None:
                return diag
        expected = _expected_words(parser, err.expected)
        return ctx.diag(f"unexpected {_shown(ctx.tok)}",
                        f"expected {expected}" if expected else None)
    return Diagnostic(f"syntax error: {err}", None)
