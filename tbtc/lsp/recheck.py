"""Checking a document again after an edit, lowering only the statements it changed.

:func:`tbtc.lowering.lower_statement` lowers one statement into the elaborator's tables
(numbers, signals, trees, lets, macro expansions, ...).  What it writes and whether it
fails are a function of the statement's text and of what it reads from those tables,
nothing else: the elaborator reads no clock, no file and no global.  So while it lowers
a statement, the elaborator here records every entry the statement reads (the first
value it saw, before the statement itself wrote the entry) and every entry it writes.
On the next check a statement of the same text whose recorded reads all give what the
tables hold now would write what it wrote then: its writes are replayed, and it is not
lowered.  Every other statement is lowered again and recorded anew.  This is the
"early cutoff" of a build system: an edit costs the statements that read something it
changed, transitively, and a replay (a few dictionary lookups) for the others.

What is not replayed:

* A statement that failed: its diagnostic names places, and it is lowered again each
  time (an editor shows few errors at once).
* A statement that walked a whole table (the "did you mean" of an unknown name) or that
  would now pass the elaborator's node budget (it counts the nodes of every statement: a
  replayed one adds what it counted).

The reads of ``canonical`` (the hash-consing of macro arguments) are not recorded: it
answers with the first value equal to the one asked for, so what it answers changes which
object a node shares, never what any value is.

A statement is known by its text (:meth:`tbtc.lsp.incremental.IncrementalParser.key_of`),
not its place: a statement that moved because a line was added above it is replayed too.
The IR it wrote keeps the old lines in its spans; no diagnostic is built from an IR span
(they come from the syntax tree being lowered), and the server reads only numbers, kinds,
horizons and tree sizes from the elaborator, so what a document shows is what a check
from scratch shows (tests/test_lsp_recheck.py draws edit sequences and compares).
"""
from __future__ import annotations

from dataclasses import dataclass
from itertools import repeat
from operator import is_
from typing import Callable, Hashable, Mapping

from tbtc import ir
from tbtc.lowering import Lowered, Program, lower_statement, symbol_table
from tbtc.elaborate import Elaborator, Symbol
from tbtc.limits import MAX_NODES

__all__ = ["Rechecker"]

_MISSING = object()
_get = dict.get
_Key = tuple[int, Hashable]                 # (table, entry)


class _Log:
    """The reads and writes of the statement being lowered (``on`` while one is)."""

    __slots__ = ("on", "reads", "writes", "written", "opaque")

    def __init__(self) -> None:
        self.on = False
        self.reads: dict[_Key, object] = {}
        self.writes: list[tuple[int, Hashable, object]] = []
        self.written: set[_Key] = set()
        self.opaque = False

    def start(self) -> None:
        self.on, self.reads, self.writes, self.written, self.opaque = True, {}, [], set(), False


class _Table(dict):
    """A table of the elaborator that logs its entries' reads and writes."""

    __slots__ = ("log", "tag", "digest")

    def __init__(self, log: _Log, tag: int, digest: Callable[[object], object] | None,
                 items=()) -> None:
        super().__init__(items)
        self.log, self.tag, self.digest = log, tag, digest

    def _read(self, k, v) -> None:
        log = self.log
        if log.on and self.tag != _CANON:
            key = (self.tag, k)
            if key not in log.reads and key not in log.written:
                log.reads[key] = v if self.digest is None or v is _MISSING else self.digest(v)

    def __getitem__(self, k):
        v = dict.get(self, k, _MISSING)
        self._read(k, v)
        if v is _MISSING:
            raise KeyError(k)
        return v

    def get(self, k, default=None):
        v = dict.get(self, k, _MISSING)
        self._read(k, v)
        return default if v is _MISSING else v

    def __contains__(self, k) -> bool:
        v = dict.get(self, k, _MISSING)
        self._read(k, v)
        return v is not _MISSING

    def __setitem__(self, k, v) -> None:
        log = self.log
        if log.on:
            log.writes.append((self.tag, k, v))
            log.written.add((self.tag, k))
        dict.__setitem__(self, k, v)

    def setdefault(self, k, default=None):
        v = dict.get(self, k, _MISSING)
        if v is _MISSING:
            self._read(k, v)
            self[k] = default
            return default
        self._read(k, v)
        return v

    def _whole(self, *args):
        self.log.opaque = self.log.on or self.log.opaque
        return args

    def __iter__(self):
        self._whole()
        return dict.__iter__(self)

    def keys(self):
        self._whole()
        return dict.keys(self)

    def values(self):
        self._whole()
        return dict.values(self)

    def items(self):
        self._whole()
        return dict.items(self)

    def __len__(self) -> int:
        self._whole()
        return dict.__len__(self)

    def __delitem__(self, k) -> None:
        self._whole()
        dict.__delitem__(self, k)

    def pop(self, *args):
        self._whole()
        return dict.pop(self, *args)


class _Set(_Table):
    """The elaborator's set of failed names, as a table of ``name -> True``."""

    __slots__ = ()

    def add(self, k) -> None:
        self[k] = True

    def update(self, names) -> None:
        for k in names:
            self[k] = True

    def discard(self, k) -> None:
        self._whole()
        dict.pop(self, k, None)


_TABLES = ("symbols", "numbers", "signals", "trees", "lets", "expansions", "tree_refs",
           "canonical", "sizes", "arrays", "macro_costs", "failed", "period")
_CANON = _TABLES.index("canonical")
_PERIOD = _TABLES.index("period")           # one entry, None -> the period


class _Recording(Elaborator):
    """An elaborator whose tables log what the statement being lowered does with them."""

    def __init__(self, symbols: Mapping[str, Symbol], stmt_key: Callable[[object], object],
                 interned: dict[object, object]):
        self.log = _Log()
        self._when = _Table(self.log, _PERIOD, None, {None: None})
        super().__init__(symbols)

        def symbol(s: Symbol) -> object:       # a statement of the same text is the same
            k = stmt_key(s.stmt)
            if k is None:
                return s
            digest = (s.name, k)               # the same object from check to check
            return interned.setdefault(digest, digest)
        self.tables: list[_Table] = []
        for tag, name in enumerate(_TABLES[:_PERIOD]):
            if name == "failed":
                table: _Table = _Set(self.log, tag, None, dict.fromkeys(self.failed, True))
            else:
                table = _Table(self.log, tag, symbol if tag == 0 else None, getattr(self, name))
            setattr(self, name, table)
            self.tables.append(table)
        self.tables.append(self._when)
        # what a read is compared with: the tables, but each symbol's digest for a symbol
        # (the symbols are fixed while the statements are lowered)
        self.lookups: list[dict] = [{k: symbol(v) for k, v in dict.items(self.tables[0])},
                                    *self.tables[1:]]

    @property                                # type: ignore[override]
    def period(self) -> float | None:
        return self._when[None]

    @period.setter
    def period(self, v: float | None) -> None:
        self._when[None] = v

    def put(self, tag: int, k, v) -> None:
        if tag == _CANON:                    # the first of equal values stays
            dict.setdefault(self.tables[tag], k, v)
        else:
            dict.__setitem__(self.tables[tag], k, v)


@dataclass(frozen=True)
class _Entry:
    """One statement lowered without failing: what it read, wrote and declared."""

    reads: tuple[tuple[int, ...], tuple[Hashable, ...], tuple[object, ...]]  # table, key, value
    writes: tuple[tuple[int, Hashable, object], ...]
    steps: int
    signals: tuple[ir.SignalDecl, ...]
    tbts: tuple[ir.TreeDecl, ...]
    params: tuple[tuple[str, float], ...]


def _grouped(reads: dict[_Key, object]
             ) -> tuple[tuple[int, ...], tuple[Hashable, ...], tuple[object, ...]]:
    return (tuple(t for t, _ in reads), tuple(k for _, k in reads), tuple(reads.values()))


def _same(a: object, b: object) -> bool:
    if a is b:
        return True
    try:
        return bool(a == b)
    except Exception:                        # noqa: BLE001 - e.g. a NaN-holding array
        return False


class Rechecker:
    """One per document: the statements of its last check, to replay on the next."""

    def __init__(self) -> None:
        self._memo: dict[Hashable, _Entry] = {}
        self._interned: dict[object, object] = {}     # symbol digests, one object each
        self.replayed = 0                    # statements of the last check replayed
        self.lowered = 0                     # ... and lowered

    def lower(self, prog: Program, stmt_key: Callable[[object], Hashable | None]
              ) -> tuple[Elaborator, Lowered]:
        """Lower ``prog`` as :func:`tbtc.check.check_module` does (no param overrides):
        its diagnostics go to ``prog.diags``."""
        symbols, refused = symbol_table(prog)
        elab = _Recording(symbols, stmt_key, self._interned)
        elab.failed.update(refused)
        out, log, memo, seen = Lowered(), elab.log, {}, {}
        self.replayed = self.lowered = 0
        for stmt, _ in prog.stmts:
            text = stmt_key(stmt)
            key = None
            if text is not None:
                nth = seen[text] = seen.get(text, -1) + 1
                key = (text, nth)
                entry = self._memo.get(key)
                if entry is not None and self._valid(entry, elab):
                    self._replay(entry, elab, out)
                    memo[key] = entry
                    self.replayed += 1
                    continue
            self.lowered += 1
            steps = elab.steps
            marks = len(out.signals), len(out.tbts), len(out.params)
            log.start()
            try:
                ok = lower_statement(stmt, elab, {}, out, prog.diags)
            finally:
                log.on = False
            if ok and key is not None and not log.opaque and elab.steps <= MAX_NODES:
                memo[key] = _Entry(_grouped(log.reads), tuple(log.writes), elab.steps - steps,
                                   tuple(out.signals[marks[0]:]), tuple(out.tbts[marks[1]:]),
                                   tuple(out.params[marks[2]:]))
        self._memo = memo
        if len(self._interned) > 4 * len(symbols) + 64:         # renamed ones, dropped
            self._interned = {d: d for d in elab.lookups[0].values()}
        return elab, out

    @staticmethod
    def _valid(entry: _Entry, elab: _Recording) -> bool:
        if elab.steps + entry.steps > MAX_NODES:
            return False
        tags, keys, values = entry.reads
        # the entries as they are now, looked up and compared at C speed: most are the very
        # objects recorded (a replayed statement writes the objects it wrote)
        now = list(map(_get, map(elab.lookups.__getitem__, tags), keys, repeat(_MISSING)))
        return all(map(is_, now, values)) or all(map(_same, now, values))

    @staticmethod
    def _replay(entry: _Entry, elab: _Recording, out: Lowered) -> None:
        put = elab.put
        for t, k, v in entry.writes:
            put(t, k, v)
        elab.steps += entry.steps
        out.signals.extend(entry.signals)
        out.tbts.extend(entry.tbts)
        out.params.extend(entry.params)

