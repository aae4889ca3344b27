"""Time units (LANGUAGE.md §11): `period = 0.1 s`, durations in intervals and timeouts,
the whole-period check, `-D period=...`, and the `t`/`time` column of a trace."""
from __future__ import annotations

import pytest

import tbtc
from tbtc import ir
from tbtc.check import check_text
from tbtc.cli import main
from tbtc.errors import TbtCheckError, TraceError
from tbtc.syntax.parser import parse
from tbtc.syntax.printer import format_module, print_spec

SPEC = ("period = 100 ms\nsignal x : real\n"
        "tbt main = seq(F[0 s, 2.5 s] x > 0, timeout[3 s](G[0, (1 + 1) s] x > 1))\n")


def test_durations_are_whole_numbers_of_periods():
    tree = check_text(SPEC).tree()
    assert tree == ir.Sequence((ir.Leaf(ir.Eventually(0, 25, ir.Compare(
        ir.Cmp.GT, ir.Var("x"), ir.Num(0.0)))), ir.Timeout(30, ir.Leaf(ir.Always(0, 20, ir.Compare(
            ir.Cmp.GT, ir.Var("x"), ir.Num(1.0)))))))


def test_format_and_print_round_trip_with_units():
    module = parse(SPEC)
    assert parse(format_module(module)) == module
    spec = check_text(SPEC)
    assert check_text(print_spec(spec)) == spec
    assert dict(spec.params) == {"period": 0.1}


@pytest.mark.parametrize("text, message, col", [
    ("period = 0.1 s\ntbt main = F[0, 0.25 s] true", "`0.25 s` is 2.5 periods of 0.1 s", 17),
    ("tbt main = F[0, 2 s] true", "the spec has no period", 17),
    ("period = 0.1 s\ntbt main = F[0, 2 h] true", "unknown time unit `h`", 17),
    ("period = 0.1 s\ntbt main = repeat[0, 2 s](true)", "counts repetitions, not time", 22),
    ("period = 0 s\ntbt main = true", "the period must be positive", 10),
])
def test_a_bad_duration_is_a_check_error_at_the_bound(text, message, col):
    with pytest.raises(TbtCheckError, match=message) as err:
        check_text(text)
    assert err.value.span.column == col


def test_the_period_is_a_param_overridable_by_name():
    spec = tbtc.loads("period = 0.1 s\nsignal x : real\ntbt main = F[0, 1 s] x > 0",
                      params={"period": 0.5})
    assert spec.tree() == ir.Leaf(ir.Eventually(0, 2, ir.Compare(ir.Cmp.GT, ir.Var("x"),
                                                                 ir.Num(0.0))))


def test_period_is_reserved():
    with pytest.raises(tbtc.errors.TbtSyntaxError):
        check_text("param period = 1\ntbt main = true")


def test_a_time_column_off_the_period_is_an_error_naming_its_first_bad_row(tmp_path, capsys):
    (tmp_path / "s.tbt").write_text("period = 0.1 s\nsignal x : real\ntbt main = F x > 0\n")
    (tmp_path / "t.csv").write_text("t,x\n0,1\n0.1,0\n0.25,1\n0.35,1\n")
    assert main(["eval", str(tmp_path / "s.tbt"), str(tmp_path / "t.csv")]) == 1
    err = capsys.readouterr().err
    assert "row 4, column 't'" in err and "period is 0.1 s" in err
    spec = tbtc.load(tmp_path / "s.tbt")
    with pytest.raises(TraceError) as info:
        spec.robustness({"x": [1.0, 0.0, 1.0], "time": [0.0, 0.1, 0.3]})
    assert (info.value.row, info.value.column) == (3, "time")
    assert spec.robustness({"x": [1.0, 0.0, 1.0], "t": [5.0, 5.1, 5.2]}) == 1.0
    # -D period=... changes what the column is checked against
    assert main(["eval", str(tmp_path / "s.tbt"), str(tmp_path / "t.csv"),
                 "-D", "period=0.15"]) == 1
