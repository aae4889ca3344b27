"""The printer: parse(print(ir)) == ir, and `fmt` is a fixed point that keeps comments."""
from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest
from hypothesis import given, settings

from budget import examples
from tbtc import ir
from tbtc.check import check_text
from tbtc.syntax.parser import parse
from tbtc.syntax.printer import format_module, print_spec
from tbtc.testing import specs

SPECS = sorted(Path(__file__).resolve().parents[1].joinpath("specs").rglob("*.tbt"))


def _fold_negated_numbers(node):
    """The checker folds `-3` to Num(-3); generated IR may hold Neg(Num(3))."""
    if not dataclasses.is_dataclass(node) or isinstance(node, ir.Span):
        return node
    changes = {}
    for f in dataclasses.fields(node):
        v = getattr(node, f.name)
        if isinstance(v, tuple):
            changes[f.name] = tuple(_fold_negated_numbers(x) for x in v)
        elif dataclasses.is_dataclass(v):
            changes[f.name] = _fold_negated_numbers(v)
    node = dataclasses.replace(node, **changes)
    if isinstance(node, ir.Neg) and isinstance(node.arg, ir.Num):
        return ir.Num(-node.arg.value)
    return node


@settings(max_examples=examples(600, 100))
@given(specs(max_depth=4, max_trees=2, labels=True))
def test_print_then_check_gives_back_the_same_ir(spec):
    spec = _fold_negated_numbers(spec)
    text = print_spec(spec)
    assert check_text(text) == spec, text


@pytest.mark.parametrize("path", SPECS, ids=lambda p: p.name)
def test_format_then_parse_gives_back_the_same_module(path):
    module = parse(path.read_text(), str(path))
    assert parse(format_module(module), str(path)) == module


@pytest.mark.parametrize("path", SPECS, ids=lambda p: p.name)
def test_bundled_specs_are_formatted(path):
    text = path.read_text()
    assert format_module(parse(text, str(path))) == text


def test_format_is_idempotent_and_keeps_every_comment():
    src = ("# header\n\n\nsignal x:real in[0,10] # bounds\n"
           "tbt main = seq(F x>1, # inside\n   G x<2)  # end\n# tail\n")
    once = format_module(parse(src))
    assert format_module(parse(once)) == once
    for comment in ("# header", "# bounds", "# inside", "# end", "# tail"):
        assert comment in once
    assert once.startswith("# header\n\nsignal x : real in [0, 10]  # bounds\n")
    assert "tbt main = seq(F x > 1, G x < 2)  # end\n" in once


def test_minimal_parentheses():
    spec = check_text("signal x : real\nsignal a, b : bool\n"
                      "tbt main = (a or b) and not (a and b) and -(x ^ 2) > (-2) ^ 2 - -x "
                      "and (a implies b) implies a and (a U b) U a and a U (b U a)")
    text = print_spec(spec)
    assert "(a or b) and not (a and b)" in text
    assert "-x ^ 2 > (-2) ^ 2 - -x" in text
    assert "(a implies b) implies" in text
    assert "(a U b) U a and a U b U a" in text
    assert check_text(text) == spec


def test_long_trees_break_across_lines_and_still_parse():
    kids = ", ".join(f"F[0, {k}] x > {k}" for k in range(12))
    spec = check_text(f"signal x : real\ntbt main = seq({kids})")
    text = print_spec(spec)
    assert max(len(line) for line in text.splitlines()) <= 88
    assert check_text(text) == spec
