"""The checker: names, imports, macros, kinds, intervals and tree selection."""
from __future__ import annotations

import pytest

import tbtc
from tbtc import ir
from tbtc.check import check_file, check_text
from tbtc.errors import TbtCheckError, UsageError

HEAD = "signal x, y : real in [0, 10]\nsignal b : bool\n"


def error(src: str, **kw):
    with pytest.raises(TbtCheckError) as info:
        check_text(HEAD + src, "s.tbt", **kw)
    return info.value.diagnostics


@pytest.mark.parametrize("src,message,hint,col", [
    ("tbt main = G z > 0", "unknown name `z`", "declare it, e.g. `signal z : real`", 14),
    ("tbt main = G xx > 0", "unknown name `xx`", "did you mean `x`?", 14),
    ("tbt main = G x", "`x` is a real signal, not a formula", "compare it, e.g. `x > 0`", 14),
    ("tbt main = x + 1", "expected a formula, found an expression", "compare it", 12),
    ("tbt main = G[10, 0] x > 0", "interval [10, 0] is reversed", "write [0, 10]", 13),
    ("tbt main = G[0.5, 2] x > 0", "must be a whole number", "write 0 or 1", 14),
    ("tbt main = G[-1, 2] x > 0", "must be at least 0", None, 14),
    ("tbt main = G[0, x] x > 0", "must be a constant", None, 17),
    ("tbt main = par[3](F x > 0, F y > 0)", "`par[3]` needs at least 3 children, it has 2",
     "between 1 and 2", 16),
    ("tbt main = par[0](F x > 0)", "must be at least 1", None, 16),
    ("tbt main = timeout[0](F x > 0)", "must be at least 1", None, 20),
    ("tbt main = repeat[3, 1](F x > 0)", "interval [3, 1] is reversed", None, 12),
    ("tbt main = seq(F x > 0)", "`seq` needs at least two children", None, 12),
    ("tbt main = not seq(F x > 0, b)", "a tree cannot be used inside a formula", None, 16),
    ("tbt main = G Always", "unknown name `Always`", "did you mean `always`?", 14),
    ("tbt main = b\nlet abs = 3", "built-in function and cannot be redefined", None, 5),
    ("let f(a) = x > a\ntbt main = f(1, 2)", "macro `f` takes 1 argument, given 2", "f(a)", 12),
    ("let f(a) = x > a\ntbt main = f", "macro `f` takes 1 argument", "f(a)", 12),
    ("tbt main = abs(x, y) > 0", "`abs` takes 1 argument, given 2", None, 12),
    ("tbt main = x(1) > 0", "`x` is signal, not something to call", None, 12),
])
def test_check_error_message_hint_and_position(src, message, hint, col):
    diag = error(src)[0]
    assert message in diag.message
    if hint:
        assert hint in (diag.hint or "")
    assert diag.span.line == 3 + src.count("\n")
    assert diag.span.column == col


def test_several_errors_are_all_reported():
    diags = error("tbt t1 = G z > 0\ntbt t2 = F x\ntbt t3 = G[3, 1] x > 0\n")
    assert [d.span.line for d in diags] == [3, 4, 5]


def test_name_defined_twice_names_both_places():
    diag = error("let a = x > 0\nlet a = x > 1\ntbt main = a")[0]
    assert diag.message == "`a` is defined twice" and diag.span.line == 4
    assert diag.notes[0].span.line == 3 and "first defined here" in diag.notes[0].message


def test_redefining_a_builtin_is_one_error_and_its_uses_stay_silent():
    diags = error("let abs = 3\ntbt main = x > abs")
    assert [(d.message, d.span.line, d.span.column) for d in diags] == [
        ("`abs` is a built-in function and cannot be redefined", 3, 5)]
    assert diags[0].hint == "choose another name, e.g. `my_abs`"


@pytest.mark.parametrize("name,call", [("abs", "abs(x)"), ("max", "max(x, y)"),
                                       ("atan2", "atan2(x, y)")])
def test_a_builtin_used_as_a_value_says_so_without_suggesting_itself(name, call):
    diag, = error(f"tbt main = x > {name}")
    assert diag.message == f"`{name}` is a built-in function, not a value"
    assert f"`{call}`" in diag.hint and "did you mean" not in diag.hint
    assert (diag.span.line, diag.span.column) == (3, 16)


def test_recursive_macro_is_an_error_reported_once():
    diags = error("let p = q\nlet q = p\ntbt main = p")
    assert len(diags) == 1 and "recursive" in diags[0].message and "p -> q -> p" in \
        diags[0].message or "q -> p -> q" in diags[0].message


def test_bool_signal_is_an_atom_with_2b_minus_1():
    spec = check_text(HEAD + "tbt main = G b")
    assert spec.tree().formula == ir.Always(0, None, ir.BoolVar("b"))


def test_bool_signal_in_arithmetic_is_its_value():
    spec = check_text(HEAD + "tbt main = b + x > 1")
    cmp = spec.tree().formula
    assert cmp.left == ir.BinOp(ir.ArithOp.ADD, ir.Var("b"), ir.Var("x"))


def test_bool_signal_takes_no_bounds_and_bounds_must_be_ordered():
    with pytest.raises(TbtCheckError, match="a bool signal takes no bounds"):
        check_text("signal b : bool in [0, 1]")
    with pytest.raises(TbtCheckError, match=r"bounds \[10, 0\] are reversed"):
        check_text("signal x : real in [10, 0]")


def test_intervals_accept_const_and_param_expressions():
    spec = check_text(HEAD + "const k = 2\nparam h = 3\ntbt main = G[k, k * h + 1] x > 0")
    assert spec.tree().formula == ir.Always(2, 7, ir.Compare(ir.Cmp.GT, ir.Var("x"), ir.Num(0)))


def test_inf_upper_bound_is_unbounded():
    spec = check_text(HEAD + "tbt main = F[2, inf] x > 0\ntbt t2 = repeat[1, inf](b)")
    assert spec.tree("main").formula.hi is None and spec.tree("main").formula.lo == 2
    assert spec.tree("t2").hi is None


def test_params_override_by_name_and_unknown_override_is_an_error():
    src = HEAD + "param eps = 0.5\ntbt main = x > eps"
    assert check_text(src).tree().formula.right == ir.Num(0.5)
    assert check_text(src, params={"eps": 2}).tree().formula.right == ir.Num(2.0)
    with pytest.raises(UsageError, match="unknown param `epz`") as info:
        check_text(src, params={"epz": 2})
    assert info.value.hint == "did you mean `eps`?"
    with pytest.raises(UsageError, match="not a param"):
        check_text(HEAD + "const c = 1\ntbt main = x > c", params={"c": 2})


def test_macro_substitution_is_hygienic():
    # the formal `x` of `shift` must not capture the signal x used by the argument
    spec = check_text(HEAD + "let above(x, lvl) = y > lvl + x\n"
                             "let pos = x > 1\n"
                             "tbt main = seq(above(x, 2), pos)")
    first, second = spec.tree().children
    assert first.formula == ir.Compare(ir.Cmp.GT, ir.Var("y"),
                                       ir.BinOp(ir.ArithOp.ADD, ir.Num(2), ir.Var("x")))
    assert second.formula == ir.Compare(ir.Cmp.GT, ir.Var("x"), ir.Num(1))


def test_macro_body_does_not_see_callers_formals():
    diags = error("let inner = q > 0\nlet outer(q) = inner\ntbt main = outer(x)")
    assert "unknown name `q`" in diags[0].message


def test_let_names_label_tree_nodes():
    spec = check_text(HEAD + "let reach = F x > 9\nlet safe = G not b\n"
                             "let both = par[2](reach, safe)\ntbt main = seq(both, reach)")
    tree = spec.tree()
    assert tree.label is None
    assert tree.children[0].label == "both"
    assert [c.label for c in tree.children[0].children] == ["reach", "safe"]
    assert tree.children[1] == ir.Leaf(ir.Eventually(0, None, ir.Compare(
        ir.Cmp.GT, ir.Var("x"), ir.Num(9))), "reach")


def test_trees_may_refer_to_earlier_trees():
    spec = check_text(HEAD + "tbt a = F x > 1\ntbt main = seq(a, G b)")
    assert spec.tree().children[0].label == "a"


def test_tree_selection():
    assert check_text(HEAD + "tbt only = b").default_tree_name() == "only"
    two = check_text(HEAD + "tbt a = b\ntbt main = b\n")
    assert two.default_tree_name() == "main"
    many = check_text(HEAD + "tbt a = b\ntbt c = b\n")
    with pytest.raises(UsageError, match="choose one with tree=NAME"):
        many.tree()
    with pytest.raises(UsageError, match="no tree called `zz`"):
        many.tree("zz")
    assert many.tree("c") == ir.Leaf(ir.BoolVar("b"))


def test_imports_are_relative_and_read_once(tmp_path):
    (tmp_path / "lib").mkdir()
    (tmp_path / "lib" / "defs.tbt").write_text('import "base.tbt"\nlet at(v) = x == v\n')
    (tmp_path / "lib" / "base.tbt").write_text("signal x : real in [0, 1]\n")
    (tmp_path / "main.tbt").write_text('import "lib/defs.tbt"\nimport "lib/base.tbt"\n'
                                       "tbt main = F at(1)\n")
    spec = check_file(tmp_path / "main.tbt")
    assert spec.signal_names == ["x"] and spec.trees == ["main"]


def test_import_cycle_is_an_error_naming_both_places(tmp_path):
    (tmp_path / "a.tbt").write_text('import "b.tbt"\nsignal x : real\n')
    (tmp_path / "b.tbt").write_text('import "a.tbt"\n')
    with pytest.raises(TbtCheckError) as info:
        check_file(tmp_path / "a.tbt")
    diag = info.value.diagnostics[0]
    assert "import cycle: a.tbt -> b.tbt -> a.tbt" in diag.message
    assert diag.span.file.endswith("b.tbt") and diag.notes[0].span.file.endswith("a.tbt")


def test_duplicate_across_imports_names_both_files(tmp_path):
    (tmp_path / "lib.tbt").write_text("signal x : real\n")
    (tmp_path / "main.tbt").write_text('import "lib.tbt"\nsignal x : real\n')
    with pytest.raises(TbtCheckError) as info:
        check_file(tmp_path / "main.tbt")
    diag = info.value.diagnostics[0]
    assert diag.span.file.endswith("main.tbt") and diag.notes[0].span.file.endswith("lib.tbt")


def test_missing_import_says_where_it_looked(tmp_path):
    (tmp_path / "main.tbt").write_text('import "nope.tbt"\n')
    with pytest.raises(TbtCheckError, match='cannot import "nope.tbt"'):
        check_file(tmp_path / "main.tbt")


def test_syntax_errors_in_imports_are_reported_in_that_file(tmp_path):
    (tmp_path / "lib.tbt").write_text("let a = x >\n")
    (tmp_path / "main.tbt").write_text('import "lib.tbt"\n')
    with pytest.raises(tbtc.TbtError) as info:
        check_file(tmp_path / "main.tbt")
    assert info.value.diagnostics[0].span.file.endswith("lib.tbt")


def test_api_load_and_loads(tmp_path):
    path = tmp_path / "t.tbt"
    path.write_text(HEAD + "param eps = 1\ntbt main = F x > eps\n")
    assert tbtc.load(path, params={"eps": 3}).params == (("eps", 3.0),)
    assert tbtc.loads(HEAD + "tbt main = b").trees == ["main"]
    with pytest.raises(UsageError, match="no such file"):
        tbtc.load(tmp_path / "missing.tbt")
