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
            pad = "".join(ch if ch == "\t" else " " for ch in line[:col - 1])
            out.append("  " + line)
            out.append("  " + pad + "^" + "~" * (width - 1))
    if diag.hint:
        out.append(f"  hint: {diag.hint}")
    for note in diag.notes:
        out.append(render(note, sources, "note"))
    return "\n".join(out)


def render_error(err: TbtError, sources: Mapping[str, str] = {}) -> str:
    """Every diagnostic of an error, separated by newlines."""
    return "\n".join(render(d, sources) for d in err.diagnostics)
