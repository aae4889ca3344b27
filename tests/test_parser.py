"""Syntax errors: each labelled mistake gives its message, position and hint."""
from __future__ import annotations

import pytest

from tbtc.errors import TbtSyntaxError
from tbtc.syntax import ast as A
from tbtc.syntax.parser import parse

HEAD = "signal x, y : real\n"

# (source line 2, message fragment, hint fragment or None, column of the caret)
LABELLED = [
    ("tbt main = G x >", "missing operand after `>`", "write a formula", 16),
    ("tbt main = x > 0 and", "missing operand after `and`", None, 18),
    ("tbt main = G", "missing operand after `G`", None, 12),
    ("tbt main = G[0, 5]", "missing operand after the interval", "G[0, 5] x > 0", 18),
    ("tbt main = (and x > 0)", "missing operand before `and`", None, 13),
    ("tbt main = G (x > 0 and y < 3", "the `(` at line 2, column 14 is never closed",
     "add the missing `)`", 14),
    ("tbt main = G x > 0)", "this `)` has no matching `(`", None, 19),
    ("tbt main = alway x > 0", "unknown operator `alway`", "did you mean `always`?", 12),
    ("tbt main = eventualy x > 0", "unknown operator `eventualy`", "did you mean `eventually`?", 12),
    ("tbt main = x > 0 untill y > 0", "unknown operator `untill`", "did you mean `until`?", 18),
    ("tbt main = Always x > 0", "unknown operator `Always`", "did you mean `always`?", 12),
    ("tbt main = x > 0 && y > 0", "`&&` is not an operator", "write `and`", 18),
    ("tbt main = x > 0 || y > 0", "`||` is not an operator", "write `or`", 18),
    ("tbt main = x = 0", "`=` is not a comparison", "write `==`", 14),
    ("tbt main = x > 0 => y > 0", "`=>` is not an operator", "`->` or `implies`", 18),
    ("tbt main = G[0,] x > 0", "missing interval upper bound", "`inf`", 16),
    ("tbt main = G[,3] x > 0", "missing interval lower bound", "[a, b]", 14),
    ("tbt main = G[5] x > 0", "an interval needs two bounds", "[0, 5]", 15),
    ("tbt main = G[] x > 0", "empty interval", None, 14),
    ("tbt main = G[inf, 3] x > 0", "only allowed as an interval's upper bound", None, 14),
    ("tbt main = par(F x > 0, F y > 0)", "`par` needs the number M", "par[M]", 12),
    ("tbt main = parallel(F x > 0)", "`parallel` needs the number M", "parallel[M]", 12),
    ("tbt main = timeout(F x > 0)", "`timeout` needs a time bound", "timeout[t]", 12),
    ("tbt main = repeat(F x > 0)", "`repeat` needs the bounds", "repeat[a, b]", 12),
    ("tbt main = x y", "missing operator between `x` and `y`", None, 14),
    ("tbt main = G x > 0 @", "unexpected character `@`", None, 20),
    ("tbt G = x > 0", "`G` is a reserved keyword", "choose another name", 5),
]


@pytest.mark.parametrize("line,message,hint,column", LABELLED)
def test_labelled_syntax_error_names_the_mistake(line, message, hint, column):
    with pytest.raises(TbtSyntaxError) as info:
        parse(HEAD + line, "spec.tbt")
    diag = info.value.diagnostics[0]
    assert message in diag.message
    if hint is not None:
        assert diag.hint is not None and hint in diag.hint
    assert (diag.span.file, diag.span.line, diag.span.column) == ("spec.tbt", 2, column)


def test_misspelt_statement_keyword_suggests_the_right_one():
    with pytest.raises(TbtSyntaxError) as info:
        parse("sgnal x : real\n")
    d = info.value.diagnostics[0]
    assert "expected a statement" in d.message and "`signal`" in d.hint
    assert (d.span.line, d.span.column) == (1, 1)


def test_unknown_type_lists_the_types():
    with pytest.raises(TbtSyntaxError) as info:
        parse("signal x : float\n")
    d = info.value.diagnostics[0]
    assert d.message == "unknown type `float`" and "`real`, `int` or `bool`" in d.hint


def test_every_broken_statement_is_reported():
    src = HEAD + "tbt a = G x >\ntbt b = x > 0\ntbt c = F (y > 0\ntbt d = alway x > 0\n"
    with pytest.raises(TbtSyntaxError) as info:
        parse(src, "s.tbt")
    lines = [d.span.line for d in info.value.diagnostics]
    assert lines == [2, 4, 5]


def test_keywords_inside_names_are_names():
    m = parse("signal always_on, Gx, notice : bool\ntbt main = always_on and Gx and notice")
    assert m.stmts[0].names == ("always_on", "Gx", "notice")


def test_numbers_in_every_spelling():
    m = parse("const a = 3\nconst b = 3.5\nconst c = .5\nconst d = 1e-3\nconst e = 2.E+2")
    assert [s.value.value for s in m.stmts] == [3.0, 3.5, 0.5, 0.001, 200.0]


def test_symbol_and_word_spellings_parse_alike():
    words = parse("tbt main = always (not a and b or c implies d iff eventually next e until f)")
    symbols = parse("tbt main = G (!a & b | c -> d <-> F X e U f)")
    assert words == symbols


def test_precedence_loosest_first():
    m = parse("tbt main = a iff b implies c or d and e U f")
    body = m.stmts[0].body
    assert body.op is A.BinKind.IFF
    assert body.right.op is A.BinKind.IMPLIES
    assert body.right.right.op is A.BinKind.OR
    assert body.right.right.right.op is A.BinKind.AND
    assert isinstance(body.right.right.right.right, A.UntilNode)


def test_implies_is_right_associative_and_arithmetic_left():
    m = parse("tbt main = a -> b -> c\nconst k = 1 - 2 - 3")
    imp = m.stmts[0].body
    assert imp.op is A.BinKind.IMPLIES and imp.right.op is A.BinKind.IMPLIES
    sub = m.stmts[1].value
    assert sub.op is A.BinKind.SUB and sub.left.op is A.BinKind.SUB


def test_unary_minus_binds_looser_than_power():
    m = parse("const k = -2 ^ 2")
    assert isinstance(m.stmts[0].value, A.Unary) and m.stmts[0].value.arg.op is A.BinKind.POW


def test_semicolons_separate_statements_and_trees_span_lines():
    m = parse("signal x : real; const c = 1;\ntbt main = seq(\n  F x > c,\n  G x < c\n)\n")
    assert len(m.stmts) == 3 and m.stmts[2].span.line == 2


def test_comments_are_kept_with_their_lines():
    m = parse("# head\nsignal x : real  # trailing\n")
    assert [(c.text, c.line, c.own_line) for c in m.comments] == \
        [("# head", 1, True), ("# trailing", 2, False)]
