"""The language server's incremental check (tbtc/lsp/recheck.py) is `tbtc check`: after
every edit of a sequence, on specs written in different ways (imports, indexed signals and
quantifiers, a period, deep formulas, many trees, the specs in specs/), the document's
diagnostics are those a check of the text from scratch gives, and so is what hover reads
from the elaborator."""
from __future__ import annotations

import sys
import tempfile
from pathlib import Path

from hypothesis import given, settings
from hypothesis import strategies as st

from budget import examples
from tbtc.check import check_file, check_module
from tbtc.elaborate import Elaborator
from tbtc.errors import TbtError
from tbtc.lsp.analysis import Workspace
from tbtc.syntax.parser import parse

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
from lsp_specs import SHAPES  # noqa: E402

SPECS = {p.name: (p.read_text(), {}) for p in sorted((ROOT / "specs").glob("*.tbt"))
         if "import" not in p.read_text()}
SPECS.update({name: fn(40) for name, fn in SHAPES.items()})
PIECES = [" ", "\n", "x", "y", "1", "0", "(", ")", ",", " and ", " or not ", "G[0, 3] ",
          "F ", " U[0, 2] ", "seq(", "leaf(", "#", "-", "* 2", "ms", " s", "[", "]",
          "let q = x > 0\n", "tbt t = leaf(q)\n", "signal z : real\n", "signal x : bool\n",
          "const K = 3\n", "param eps = -1\n", "period = 0.5 s\n", "let near = 1\n",
          "let p1 = 2\n", "t1", "p1", "q1", "K", "hx[", "all i in 0..2: ", "sum j in 0..K: ",
          "clear(", "inside1(", "r1", "d0", "abs", "lo", "import \"lib.tbt\"\n"]


@st.composite
def edits(draw, text: str) -> list[str]:
    """The texts an editor holds after each of a few edits of ``text``."""
    out = []
    for _ in range(draw(st.integers(1, 5))):
        at = draw(st.integers(0, len(text)))
        if draw(st.booleans()):
            text = text[:at] + draw(st.sampled_from(PIECES)) + text[at:]
        else:
            text = text[:at] + text[at + draw(st.integers(1, 15)):]
        out.append(text)
    return out


def _fresh(path: Path) -> tuple[tuple, Elaborator | None]:
    """`tbtc check` of the file (what check_file does): its diagnostics and its elaborator."""
    seen: list[Elaborator] = []
    text = path.read_text()
    try:
        check_module(parse(text, str(path)), None, path.parent, {str(path): text}, path,
                     observe=seen.append)
        diags: tuple = ()
    except TbtError as err:
        diags = err.diagnostics
    assert diags == _check_file(path)
    return diags, seen[0] if seen else None


def _check_file(path: Path) -> tuple:
    try:
        check_file(path)
    except TbtError as err:
        return err.diagnostics
    return ()


def _reads(el: Elaborator | None):
    """What hover shows of the elaborator: numbers, signals, kinds, horizons, trees."""
    if el is None:
        return None
    return (dict(dict.items(el.numbers)),
            {k: (d.type, d.lo, d.hi) for k, d in dict.items(el.signals)},
            {k: (v.kind, v.node) for k, v in dict.items(el.lets)},
            dict(dict.items(el.trees)), sorted(el.failed), el.period)


@settings(max_examples=examples(150, 40), deadline=None)
@given(st.data())
def test_every_check_of_an_edit_sequence_is_a_check_from_scratch(data) -> None:
    name = data.draw(st.sampled_from(sorted(SPECS)))
    text, libs = SPECS[name]
    texts = [text, *data.draw(edits(text))]
    with tempfile.TemporaryDirectory() as folder:
        root = Path(folder).resolve()
        for lib, lib_text in libs.items():
            (root / lib).write_text(lib_text)
        path = root / "doc.tbt"
        ws = Workspace()
        for now in texts:
            path.write_text(now)
            ws.open(path, now)
            a = ws.analyse(path)
            diags, el = _fresh(path)
            assert a.diagnostics == diags
            if a.parsed:
                assert _reads(a.elab) == _reads(el)


@settings(max_examples=examples(60, 15), deadline=None)
@given(st.data())
def test_an_edit_of_an_imported_file_is_seen_by_the_next_check(data) -> None:
    text, libs = SHAPES["imported"](40)
    lib_texts = data.draw(edits(libs["lib.tbt"]))
    with tempfile.TemporaryDirectory() as folder:
        root = Path(folder).resolve()
        path = root / "doc.tbt"
        path.write_text(text)
        (root / "lib.tbt").write_text(libs["lib.tbt"])
        ws = Workspace()
        ws.open(path, text)
        ws.analyse(path)
        for lib in lib_texts:
            (root / "lib.tbt").write_text(lib)
            a = ws.analyse(path)
            diags, el = _fresh(path)
            assert a.diagnostics == diags
            assert _reads(a.elab) == _reads(el)


def test_an_edit_lowers_only_the_statements_that_read_what_it_changed() -> None:
    text, _ = SHAPES["blocks"](400)
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder).resolve() / "doc.tbt"
        ws = Workspace()
        ws.open(path, text)
        ws.analyse(path)
        checker = ws._checkers[path]
        assert checker.replayed == 0
        ws.open(path, text.replace("y < 7\n", "y < 8\n", 1))        # q7 and t7 read it
        ws.analyse(path)
        assert checker.lowered <= 3 and checker.replayed > 250
        middle = text.index("\n", len(text) // 2) + 1
        ws.open(path, text[:middle] + "# a new line\n" + text[middle:])   # the rest moves
        ws.analyse(path)
        assert checker.lowered <= 5 and checker.replayed > 250    # q7 and t7 back, ...


def test_the_servers_workspace_freezes_what_a_check_keeps_and_collects_when_asked() -> None:
    import gc
    text, _ = SHAPES["blocks"](40)
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder).resolve() / "doc.tbt"
        path.write_text(text)
        ws = Workspace(freeze_gc=True)
        try:
            ws.open(path, text)
            first = ws.analyse(path).diagnostics
            assert gc.get_freeze_count() > 0 and gc.isenabled()
            ws.collect()
            ws.open(path, text + "tbt bad = G nope > 0\n")
            [diag] = ws.analyse(path).diagnostics
            assert first == () and diag.message.startswith("unknown name `nope`")
            assert gc.get_freeze_count() > 0 and gc.isenabled()
        finally:
            gc.unfreeze()
