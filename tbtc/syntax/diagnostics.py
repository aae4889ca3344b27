"""Render diagnostics as ``FILE:LINE:COL: error: MESSAGE``, the source line and a caret."""
from __future__ import annotations

from pathlib import Path
from typing import Mapping

from tbtc.errors import Diagnostic, TbtError

__all__ = ["render", "render_error"]


def _source_line(span, sources: Mapping[str, str]) -> str | None:
    text = sources.get(span.file)
    if text is None:
        try:
            text = Path(span.file).read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError):
            return None
    lines = text.split("\n")
    if 1 <= span.line <= len(lines):
        return lines[span.line - 1].rstrip("\r")
    return None


EXCERPT_WIDTH = 100
"""Characters of a source line that a diagnostic shows; a longer line is cut to a window
around the caret, ``…`` marking each cut (a 10⁴-deep one-line spec would print 40 KB)."""

_CONTEXT = 40
"""Characters kept before the caret when the line is cut."""


def _excerpt(line: str, col: int, width: int) -> list[str]:
    """The source line and its caret line, cut to :data:`EXCERPT_WIDTH` characters.

    >>> src, caret = _excerpt("x" * 50 + "@" + "y" * 200, 51, 1)
    >>> len(src) - 2, src[2], src[-1], src.index("@") == caret.index("^")
    (102, '…', '…', True)
    """
    start, end = 0, len(line)
    if len(line) > EXCERPT_WIDTH:
        start = max(0, min(col - 1 - _CONTEXT, len(line) - EXCERPT_WIDTH))
        end = start + EXCERPT_WIDTH
        width = max(1, min(width, end - (col - 1)))
    shown = ("…" if start else "") + line[start:end] + ("…" if end < len(line) else "")
    pad = (" " if start else "") + "".join(ch if ch == "\t" else " "
                                           for ch in line[start:col - 1])
    return ["  " + shown, "  " + pad + "^" + "~" * (width - 1)]


def render(diag: Diagnostic, sources: Mapping[str, str] = {}, severity: str = "error") -> str:
    """One diagnostic (and its notes) as text, without a trailing newline.

    >>> from tbtc.ir import Span
    >>> print(render(Diagnostic("unknown name `y`", Span("a.tbt", 1, 12, 1, 13), "declare it"),
    ...              {"a.tbt": "tbt main = y > 0"}))
    a.tbt:1:12: error: unknown name `y`
      tbt main = y > 0
                 ^
      hint: declare it
    """
    span = diag.span
    head = f"{span}: {severity}: {diag.message}" if span else f"tbtc: {severity}: {diag.message}"
    out = [head]
    if span is not None:
        line = _source_line(span, sources)
        if line is not None:
            col = max(span.column, 1)
            width = 1
            if span.end_line == span.line and span.end_column > span.column:
                width = span.end_column - span.column
            width = max(1, min(width, len(line) - col + 1)) if line else 1
            out.extend(_excerpt(line, col, width))
    if diag.hint:
        out.append(f"  hint: {diag.hint}")
    for note in diag.notes:
        out.append(render(note, sources, "note"))
    return "\n".join(out)


def render_error(err: TbtError, sources: Mapping[str, str] = {}) -> str:
    """Every diagnostic of an error, separated by newlines."""
    return "\n".join(render(d, sources) for d in err.diagnostics)
