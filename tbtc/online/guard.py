"""The NaN rule online (:mod:`tbtc.eval.nan`): each new sample's predicates are checked
before any operator steps, so a monitor raises at exactly the sample where the offline
evaluator of that prefix does, with the same error, and keeps its state (the sample is
refused, as a sample with a bad value is).

The operators do not see NaN then, whatever they skip (a settled root, a timeout past
its bound, ``repeat[0, 0]``).  Samples are finite, so only :func:`~tbtc.eval.nan.nan_prone`
predicates can be NaN: the usual specs (signals compared with numbers or each other)
have none and pay nothing; the others pay one generated function of those predicates per
sample (their minimum, NaN when any is: ``_fmin`` and ``np.minimum`` propagate it).
"""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from tbtc import ir
from tbtc.eval.nan import Atom, first_nan_row, nan_error, nan_prone, predicates
from tbtc.online.compile import compile_atom

__all__ = ["Guard", "guard"]


def _all(atoms: Sequence[Atom]) -> ir.Formula:
    """The conjunction of ``atoms``, balanced so that its depth is logarithmic."""
    if len(atoms) == 1:
        return atoms[0]
    mid = len(atoms) // 2
    return ir.And(_all(atoms[:mid]), _all(atoms[mid:]))


class Guard:
    """The NaN check of one sample for ``n`` streams of ``tree`` (signals ``names``)."""

    def __init__(self, tree: ir.Tree, names: Sequence[str], n: int,
                 prone: Sequence[Atom]) -> None:
        self.atoms, self.names, self.n = predicates(tree), tuple(names), n
        self.prone = tuple(prone)
        self.value = compile_atom(_all(prone), n, {name: i for i, name in enumerate(names)})

    def floats(self, vals: Sequence[float], sample: int) -> None:
        """One stream's sample, floats in ``names`` order."""
        v = self.value(vals)
        if v != v:
            raise self._error([vals], 0, sample, None)

    def rows(self, rows: np.ndarray, counts: np.ndarray, mask: np.ndarray | None,
             named: bool) -> None:
        """One sample per stream, ``(n, signals)``; ``mask``: the streams that take it."""
        if self.n == 1:
            v = self.value(rows[0].tolist())
            if v == v:
                return
            bad = np.array([True])
        else:
            with np.errstate(all="ignore"):
                v = self.value(rows.T)                  # row[j]: signal j of every stream
                square = np.dot(v, v)                   # NaN iff some v is: a sum of v²
            if square == square:
                return
            bad = np.isnan(v)
        if mask is not None:
            bad &= mask
        if bad.any():
            s = int(np.argmax(bad))
            raise self._error(rows, s, int(counts[s]), s if named else None)

    def _error(self, rows, stream: int, sample: int, named: int | None):
        row = {name: np.array([float(rows[stream][j])]) for j, name in enumerate(self.names)}
        found = first_nan_row(self.atoms, row, 1)
        atom = found[1] if found is not None else self.prone[0]
        return nan_error(atom, sample, named)


def guard(tree: ir.Tree, names: Sequence[str], n: int = 1) -> Guard | None:
    """The guard of ``tree``, or ``None`` when none of its predicates can be NaN."""
    prone = [a for a in predicates(tree) if nan_prone(a)]
    return Guard(tree, names, n, prone) if prone else None
