"""The fast parser builds what lark builds, spans included, and accepts nothing lark refuses."""
from __future__ import annotations

import dataclasses

from hypothesis import given, settings
from hypothesis import strategies as st
from lark.exceptions import UnexpectedInput

from budget import examples
from tbtc.deep import call_deep
from tbtc.syntax import parser as P
from tbtc.syntax.fastparse import KEYWORDS, PUNCTUATION, fast_parse


def _full(x):
    """A node as nested tuples with every field, spans too (node equality skips spans)."""
    if dataclasses.is_dataclass(x):
        return (type(x).__name__,) + tuple(_full(getattr(x, f.name))
                                           for f in dataclasses.fields(x))
    if isinstance(x, tuple):
        return tuple(_full(y) for y in x)
    return x


def _both(text: str) -> tuple[list, list]:
    """Per statement chunk: lark's nodes (or "error") and the fast parser's (or None)."""
    slow, fast = [], []
    lines = P._Lines(text)
    for start, end in P._chunks(text):
        line, col = lines.at(start)
        try:
            tree = P.lark_parser().parse(text[start:end])
            slow.append(_full(tuple(P._ToAst(P._where("f.tbt", line, col)).transform(tree))))
        except UnexpectedInput:
            slow.append(None)
        got = fast_parse(text[start:end], "f.tbt", line, col)
        fast.append(None if got is None else _full(tuple(got)))
    return slow, fast


_WS = st.sampled_from(["", " ", "  ", "\n", "\n    ", "\t", " # note\n"])


def _tok(text: str) -> st.SearchStrategy[str]:
    return st.tuples(_WS, st.just(text), _WS).map("".join)


def _seq(*parts: st.SearchStrategy[str]) -> st.SearchStrategy[str]:
    return st.tuples(*parts).map("".join)


def _grammar_exprs() -> st.SearchStrategy[str]:
    """Text drawn from the grammar's productions (leaves first, so shrinking ends small)."""
    leaf = st.sampled_from(["x", "y", "1", "2.5", ".5", "3e2", "1.e-2", "true", "false"]).flatmap(_tok)

    def grow(e: st.SearchStrategy[str]) -> st.SearchStrategy[str]:
        unit = st.sampled_from(["", "s", "ms", "x"]).flatmap(_tok)     # a duration's unit
        interval = _seq(_tok("["), e, unit, _tok(","), st.one_of(_seq(e, unit), _tok("inf")),
                        _tok("]"))
        op = st.sampled_from(["iff", "<->", "implies", "->", "or", "|", "and", "&", "U",
                              "until", "R", "release", "S", "since", "<", "<=", ">", ">=", "==",
                              "!=", "+", "-", "*", "/",
                              "^"]).flatmap(_tok)
        prefix = st.sampled_from(["not", "!", "X", "next", "Y", "previous", "-"]).flatmap(_tok)
        temporal = st.sampled_from(["G", "F", "always", "eventually", "O", "once", "H",
                                    "historically"]).flatmap(_tok)
        args = st.lists(e, max_size=3).map(",".join)
        return st.one_of(
            _seq(e, op, e),
            _seq(e, _tok("U"), interval, e),
            _seq(e, _tok("R"), interval, e),
            _seq(prefix, e),
            _seq(temporal, st.one_of(st.just(""), interval), e),
            _seq(_tok("("), e, _tok(")")),
            _seq(st.sampled_from(["seq", "fallback", "f"]).flatmap(_tok), _tok("("), args,
                 _tok(")")),
            _seq(st.sampled_from(["par", "parallel"]).flatmap(_tok), _tok("["), e, _tok("]"),
                 _tok("("), args, _tok(")")),
            _seq(_tok("timeout"), _tok("["), e, unit, _tok("]"), _tok("("), e, _tok(")")),
            _seq(_tok("repeat"), _tok("["), e, _tok(","), st.one_of(e, _tok("inf")),
                 _tok("]"), _tok("("), e, _tok(")")),
            _seq(_tok("leaf"), _tok("("), e, _tok(")")),
            _seq(st.sampled_from(["x", "hx", "f"]).flatmap(_tok), _tok("["), e, _tok("]")),
            _seq(st.sampled_from(["all", "any", "sum", "min", "max"]).flatmap(_tok),
                 st.sampled_from([" i", "\ni", " # c\n i", "(", " in"]), _tok("in"), e,
                 st.sampled_from(["..", " .. ", ".", "..."]), e, _tok(":"), e))
    return st.recursive(leaf, grow, max_leaves=12)


_HEADS = st.sampled_from(["tbt t =", "let m =", "let m() =", "let m(a, b) =", "const c =",
                          "param p =", ";tbt t ="])
_STATEMENTS = st.one_of(
    _seq(_HEADS, _grammar_exprs()),
    _seq(st.sampled_from(["signal x, y : ", "signal hx[3], y : ", "signal x[K + 1] : "]),
         st.sampled_from(["real", "int", "bool"]),
         st.one_of(st.just(""), _seq(_tok("in"), _tok("["), _grammar_exprs(), _tok(","),
                                     _grammar_exprs(), _tok("]")))),
    _seq(st.just("const g[2] ="), st.sampled_from(["[1, -2.5]", "[x]", "[]", "3", "[1,]"])),
    st.just('import "lib.tbt";'),
    _seq(_tok("period ="), _grammar_exprs(), st.sampled_from(["", "s", "ms"]).flatmap(_tok)))


@settings(max_examples=examples(3000, 400), deadline=None)
@given(st.lists(st.tuples(_WS, _STATEMENTS), min_size=1, max_size=3))
def test_fast_parser_builds_the_nodes_and_spans_lark_builds(stmts):
    slow, fast = _both("".join(ws + s + "\n" for ws, s in stmts))
    assert fast == [s if s is not None else None for s in slow]


_SOUP = st.lists(st.tuples(
    st.sampled_from(sorted(KEYWORDS) + list(PUNCTUATION) +
                    ["x", "f", "1", ".5", '"a"', "@", "min", "max"]),
    _WS), max_size=12).map(lambda ts: "".join(t + w for t, w in ts))


@settings(max_examples=examples(3000, 400), deadline=None)
@given(st.sampled_from(["tbt t = ", "let m(a) = ", "signal s : real in [", "", "const c = "]),
       _SOUP)
def test_fast_parser_refuses_every_token_soup_lark_refuses(head, soup):
    slow, fast = _both(head + soup)
    assert fast == slow


def test_fast_parser_knows_every_string_of_the_grammar():
    strings = {t.pattern.value for t in P.lark_parser().terminals if t.pattern.type == "str"}
    assert strings == set(KEYWORDS) | set(PUNCTUATION)


def test_nesting_past_a_thread_stack_is_parsed_on_the_deep_thread_as_lark_parses_it():
    text = "tbt t = " + "seq((" * 3000 + "x" + "))" * 3000
    assert fast_parse(text, "f.tbt") is not None
    same = call_deep(lambda: (lambda slow, fast: fast == slow and slow[0] is not None)(
        *_both(text)))
    assert same


def test_a_long_chain_parses_with_the_spans_lark_gives():
    text = "signal x : real\ntbt main = fallback(" + " or ".join(
        f"x > {i}" for i in range(300)) + ")\n"
    slow, fast = _both(text)
    assert fast == slow and all(s is not None for s in slow)
