"""Typed errors.  Library code raises these; the CLI turns them into messages.

Every error carries one or more :class:`Diagnostic` (a span, a message and an
optional hint) so that several problems in one file are reported together.
"""
from __future__ import annotations

import importlib
from dataclasses import dataclass, field
from types import ModuleType
from typing import Iterable

from tbtc.span import Span

__all__ = [
    "Diagnostic",
    "TbtError",
    "TbtSyntaxError",
    "TbtCheckError",
    "TraceError",
    "EvaluationError",
    "UsageError",
    "SolverUnavailable",
    "RepairFailed",
    "EncodingError",
    "ModelError",
    "optional_import",
]


@dataclass(frozen=True, slots=True)
class Diagnostic:
    """One problem: where, what, and (optionally) what to write instead."""

    message: str
    span: Span | None = None
    hint: str | None = None
    notes: tuple["Diagnostic", ...] = field(default=())


class TbtError(Exception):
    """Base of every error tbtc raises on bad input."""

    def __init__(self, message: str | Iterable[Diagnostic], span: Span | None = None,
                 hint: str | None = None) -> None:
        if isinstance(message, str):
            diags = (Diagnostic(message, span, hint),)
        else:
            diags = tuple(message)
        self.diagnostics: tuple[Diagnostic, ...] = diags
        super().__init__(self._summary())

    def _summary(self) -> str:
        parts = []
        for d in self.diagnostics:
            where = f"{d.span}: " if d.span is not None else ""
            parts.append(where + d.message + (f" ({d.hint})" if d.hint else ""))
        return "; ".join(parts)

    @property
    def message(self) -> str:
        return self.diagnostics[0].message

    @property
    def span(self) -> Span | None:
        return self.diagnostics[0].span

    @property
    def hint(self) -> str | None:
        return self.diagnostics[0].hint


class TbtSyntaxError(TbtError):
    """The text is not a well-formed .tbt file."""


class TbtCheckError(TbtError):
    """The file parses but is not a valid specification (names, kinds, intervals, ...)."""


class UsageError(TbtError):
    """A bad option or argument from the caller (CLI exit status 2)."""


class TraceError(TbtError):
    """A trace file or array does not fit the spec.  Carries file, row and column."""

    def __init__(self, message: str, file: str | None = None, row: int | None = None,
                 column: str | None = None, hint: str | None = None) -> None:
        self.file, self.row, self.column = file, row, column
        where = []
        if file is not None:
            where.append(str(file))
        if row is not None:
            where.append(f"row {row}")
        if column is not None:
            where.append(f"column {column!r}")
        text = (", ".join(where) + ": " if where else "") + message
        super().__init__(text, None, hint)


class EvaluationError(TraceError):
    """A predicate of the spec is NaN at a sample of the trace (LANGUAGE.md §6).

    Carries the sample index (``row``, ``sample``), the stream of a batch monitor
    (``stream``, else ``None``) and the predicate's text; the span is the predicate's.
    """

    def __init__(self, message: str, span: Span | None = None, hint: str | None = None,
                 sample: int = 0, stream: int | None = None, predicate: str = "") -> None:
        TbtError.__init__(self, message, span, hint)
        self.file, self.row, self.column = None, sample, None
        self.sample, self.stream, self.predicate = sample, stream, predicate

    def __reduce__(self):     # keep the fields across processes (batch --jobs)
        return (type(self), (self.message, self.span, self.hint, self.sample, self.stream,
                             self.predicate))


class EncodingError(TbtError):
    """A spec cannot be encoded as a linear program (non-linear predicate, unbounded signal)."""


class ModelError(TbtError):
    """A dynamics model's file or data is not valid (a grid map, an LTI system)."""


class SolverUnavailable(TbtError):
    """The requested solver is not installed, not licensed, or cannot handle the model."""


class RepairFailed(TbtError):
    """No repaired trace could be found and verified."""


def optional_import(module: str, needs: str, hint: str, error: type[TbtError] = UsageError,
                    roots: tuple[str, ...] = ()) -> ModuleType:
    """Import an optional dependency: when ``module`` (or, if given, one of ``roots``: the
    packages a module of tbtc's own needs) is missing, ``error`` says "NEEDS (X is not installed)" with ``hint``;
    any other import failure is a bug and propagates."""
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        if (exc.name or "").split(".")[0] not in (roots or (module.split(".")[0],)):
            raise
        raise error(f"{needs} ({exc.name} is not installed)", None, hint) from None
