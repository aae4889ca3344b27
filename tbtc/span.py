"""A place in a source file: the one type that the IR, the syntax and the errors share."""
from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Span"]


@dataclass(frozen=True, slots=True)
class Span:
    """A place in a source file (1-based line and column).

    >>> str(Span("task.tbt", 3, 7))
    'task.tbt:3:7'
    """

    file: str
    line: int
    column: int
    end_line: int = 0
    end_column: int = 0

    def __str__(self) -> str:
        return f"{self.file}:{self.line}:{self.column}"
