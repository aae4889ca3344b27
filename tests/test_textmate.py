"""The TextMate grammar (editors/vscode/syntaxes/tbt.tmLanguage.json), tokenized as VS Code
tokenizes it (vscode-textmate with oniguruma, from npm; editors/vscode/test/), agrees with
tbtc's own lexer on every token of every spec in specs/."""
from __future__ import annotations

import fcntl
import json
import shutil
import subprocess
from pathlib import Path

import pytest

from tbtc.ir import Func
from tbtc.lsp.index import Source, tokens

ROOT = Path(__file__).resolve().parents[1]
VSCODE = ROOT / "editors" / "vscode"
TOOL = VSCODE / "test"
GRAMMAR = VSCODE / "syntaxes" / "tbt.tmLanguage.json"
SPECS = sorted((ROOT / "specs").rglob("*.tbt"))

STATEMENTS = {"import": "keyword.control.import", "signal": "storage.type",
              "const": "storage.type", "param": "storage.type", "let": "storage.type",
              "tbt": "storage.type"}
WORDS = {
    **{w: "support.type.primitive" for w in ("real", "int", "bool")},
    **{w: "keyword.operator.temporal.future" for w in
       ("G", "F", "U", "X", "R", "always", "eventually", "until", "next", "release")},
    **{w: "keyword.operator.temporal.past" for w in
       ("Y", "O", "H", "S", "previous", "once", "historically", "since")},
    **{w: "keyword.operator.logical" for w in ("not", "and", "or", "implies", "iff")},
    **{w: "keyword.control.tree" for w in
       ("seq", "fallback", "par", "parallel", "timeout", "repeat", "leaf")},
    **{w: "keyword.other.quantifier" for w in ("all", "any", "sum", "period")},
    "in": "keyword.other.in",
    **{w: "constant.language" for w in ("true", "false", "inf")},
}
KINDS = {"comment": "comment.line.number-sign", "string": "string.quoted.double",
         "number": "constant.numeric", "operator": "keyword.operator"}


def _install() -> None:
    if (TOOL / "node_modules" / "vscode-textmate").is_dir():
        return
    if shutil.which("npm") is None:
        pytest.skip("npm is not installed: the grammar test needs vscode-textmate from npm")
    with open(TOOL / "package.json") as held:          # one installer among test workers
        fcntl.flock(held, fcntl.LOCK_EX)
        if not (TOOL / "node_modules" / "vscode-textmate").is_dir():
            subprocess.run(["npm", "ci", "--no-audit", "--no-fund"], cwd=TOOL, check=True,
                           capture_output=True, timeout=600)


def tokenize(*files: Path) -> dict[str, list[list]]:
    if shutil.which("node") is None:
        pytest.skip("node is not installed: the grammar test runs vscode-textmate on node")
    _install()
    done = subprocess.run(["node", str(TOOL / "tokenize.js"), str(GRAMMAR), *map(str, files)],
                          capture_output=True, text=True, check=True, timeout=120)
    return json.loads(done.stdout)


def scopes_at(found: list[list], source: Source) -> dict[tuple[int, int], tuple[str, list]]:
    """TextMate tokens by tbtc position (line, column); JS columns count UTF-16 units."""
    out = {}
    for line, start, _end, text, *scopes in found:
        k = 0
        units = 0
        for ch in source.line(line + 1):
            if units >= start:
                break
            units += 2 if ord(ch) > 0xFFFF else 1
            k += 1
        out[(line + 1, k + 1)] = (text, scopes[-1])
    return out


def expected(kind: str, text: str, after: str) -> tuple[str, ...]:
    if kind in KINDS:
        return (KINDS[kind],)
    if text in STATEMENTS:
        return (STATEMENTS[text],)
    if after in ("signal", "const", "param", "let", "tbt"):     # a name being defined
        return ("variable.other", "entity.name")
    if text in WORDS:
        return (WORDS[text],)
    if Func.by_name(text) is not None:
        return ("support.function.builtin",)
    return ("variable.other", "entity.name")


@pytest.fixture(scope="module")
def tokenized() -> dict[str, list[list]]:
    return tokenize(*SPECS)


@pytest.mark.parametrize("spec", SPECS, ids=lambda p: str(p.relative_to(ROOT / "specs")))
def test_every_token_of_a_spec_gets_the_scope_of_its_kind(spec: Path, tokenized) -> None:
    source = Source(spec.read_text())
    found = scopes_at(tokenized[str(spec)], source)
    checked, after = 0, ""
    for tok in tokens(source.text):
        if tok.kind == "punct":
            after = tok.text
            continue
        text, scope = found[(tok.line, tok.column)]
        assert text == tok.text, (tok, text)
        assert scope.startswith(expected(tok.kind, tok.text, after)), (spec.name, tok, scope)
        checked += 1
        after = tok.text if tok.kind != "comment" else after
    assert checked > 10


def test_definitions_are_scoped_by_what_they_define(tmp_path: Path) -> None:
    spec = tmp_path / "defs.tbt"
    spec.write_text('import "lib.tbt"  # shared\nsignal x, y : real in [-1, 1.5e2]\n'
                    "const c = 2\nparam p = .5\nlet m(a) = abs(a - x) < c\n"
                    "tbt main = seq(m(1), F[0, inf] y >= p)\n")
    source = Source(spec.read_text())
    found = {(line, text): scope for (line, _), (text, scope) in
             scopes_at(tokenize(spec)[str(spec)], source).items()}
    assert found[(1, '"lib.tbt"')] == "string.quoted.double.tbt"
    assert found[(1, "# shared")] == "comment.line.number-sign.tbt"
    assert found[(2, "x")] == found[(2, "y")] == "variable.other.signal.declaration.tbt"
    assert found[(2, "1.5e2")] == "constant.numeric.tbt"
    assert found[(3, "c")] == found[(4, "p")] == "variable.other.constant.declaration.tbt"
    assert found[(4, ".5")] == "constant.numeric.tbt"
    assert found[(5, "m")] == "entity.name.function.tbt"
    assert found[(5, "abs")] == "support.function.builtin.tbt"
    assert found[(6, "main")] == "entity.name.type.tree.tbt"
    assert found[(6, "m")] == "entity.name.function.call.tbt"
    assert found[(6, ">=")] == "keyword.operator.comparison.tbt"
    assert found[(6, "inf")] == "constant.language.tbt"


def test_the_keywords_on_their_way_into_the_grammar_are_highlighted_already(
        tmp_path: Path) -> None:
    spec = tmp_path / "future.tbt"
    spec.write_text("tbt a = H[0, 3] x > 0 S y > 1 and O Y z or previous once historically "
                    "since w R v release u\n"
                    "tbt b = all i in period sum any\n")
    found = {text: scope for (text, scope) in
             scopes_at(tokenize(spec)[str(spec)], Source(spec.read_text())).values()}
    for word in ("H", "S", "O", "Y", "previous", "once", "historically", "since"):
        assert found[word] == "keyword.operator.temporal.past.tbt", word
    assert found["R"] == found["release"] == "keyword.operator.temporal.future.tbt"
    for word in ("all", "sum", "any", "period"):
        assert found[word] == "keyword.other.quantifier.tbt", word
    assert found["in"] == "keyword.other.in.tbt"
    assert found["x"] == found["w"] == "variable.other.tbt"
