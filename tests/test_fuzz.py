"""Fuzzing the front end: any text, however broken, raises only TbtError subclasses."""
from __future__ import annotations

from pathlib import Path

from hypothesis import given, settings, strategies as st

from budget import examples
from tbtc.check import check_text
from tbtc.errors import TbtError

ROOT = Path(__file__).resolve().parents[1]
SOURCES = [p.read_text() for p in sorted((ROOT / "specs").rglob("*.tbt"))
           if "import" not in p.read_text()]

TOKENS = ["signal", "const", "param", "let", "tbt", "import", "real", "int", "bool", "in",
          "seq", "fallback", "par", "timeout", "repeat", "leaf", "not", "and", "or", "implies",
          "iff", "true", "false", "inf", "G", "F", "U", "X", "x", "y", "b", "main", "(", ")",
          "[", "]", ",", ":", ";", "=", "==", "!=", "<", "<=", ">", ">=", "+", "-", "*", "/",
          "^", "->", "<->", "!", "&", "|", "0", "1", "2.5", ".5", "1e-3", "1e999", '"x.tbt"',
          "#c\n", "\n", " ", "@", "{", "'", "\t", "é", "\x00"]


def _only_tbt_errors(text: str) -> None:
    try:
        check_text(text, "fuzz.tbt")
    except TbtError as err:
        assert err.diagnostics and all(d.message for d in err.diagnostics)


@settings(max_examples=examples(1200, 150))
@given(st.lists(st.sampled_from(TOKENS), max_size=40).map(" ".join))
def test_random_token_soup_raises_only_tbt_errors(text):
    _only_tbt_errors(text)


@settings(max_examples=examples(300, 40))
@given(st.text(max_size=200))
def test_random_characters_raise_only_tbt_errors(text):
    _only_tbt_errors(text)


@st.composite
def mutated(draw):
    text = draw(st.sampled_from(SOURCES))
    for _ in range(draw(st.integers(1, 4))):
        pos = draw(st.integers(0, len(text)))
        match draw(st.sampled_from(["delete", "insert", "replace", "swap"])):
            case "delete":
                end = draw(st.integers(pos, min(len(text), pos + 8)))
                text = text[:pos] + text[end:]
            case "insert":
                text = text[:pos] + draw(st.sampled_from(TOKENS)) + text[pos:]
            case "replace":
                text = text[:pos] + draw(st.sampled_from(TOKENS)) + text[pos + 3:]
            case "swap":
                other = draw(st.integers(0, len(text)))
                a, b = sorted((pos, other))
                text = text[:a] + text[b:b + 5] + text[a + 5:b] + text[a:a + 5] + text[b + 5:]
    return text


@settings(max_examples=examples(1000, 120))
@given(mutated())
def test_mutated_specs_raise_only_tbt_errors(text):
    _only_tbt_errors(text)
