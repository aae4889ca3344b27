r"""Text from a spec (its path, names) as safe parts of generated Python source.

Whatever the text holds — backslashes (``\N``, ``\x``), quotes, three quotes in a row,
control characters, or the lone surrogates of a file name that is not UTF-8 — the
generated module parses and its docstring reads back the same text.

>>> text = 'from C:\\new\\x41 ' + chr(34) * 3 + "'s"
>>> eval(docstring(text)) == text
True
"""
from __future__ import annotations

__all__ = ["docstring"]


def _escape(ch: str) -> str:
    if ch == "\\":
        return "\\\\"
    if ch == '"':
        return '\\"'                       # no run of quotes can end the literal early
    if ch == "\n" or ch.isprintable():
        return ch
    return ch.encode("unicode_escape").decode("ascii")


def docstring(text: str) -> str:
    """A triple-quoted string literal whose value is ``text``."""
    return '"""' + "".join(map(_escape, text)) + '"""'
