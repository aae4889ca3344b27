"""Landmarks: every discrete choice of an encoding fixed from a trace's witnesses.

A landmark assigns each binary group of an :class:`~tbtc.milp.encode.Encoding`
the choice a given trace makes (the trace-repair "landmarks" of the seed
paper): the tree's split points, fallback start and child, par choice and
repetition counts from a witness segmentation (:mod:`tbtc.eval.segments`),
and every disjunction, eventually/until witness and abs/min/max/polygon side
from the argmax on the trace (ties to the first, for an eventually to the last).  Groups of tree nodes off
the witness path get no choice (all zero).  With all binaries fixed the
model is an LP over the continuous states (integer states, e.g. grid cells,
stay integral).

Fixing a disjunction inside an inactive leaf is harmless: every one-sided max
variable has the lower bound min_k lo(a_k), so any single choice is feasible.
"""
from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterable, Mapping

import numpy as np

from tbtc.eval.segments import Segment
from tbtc.eval.stl import Signals
from tbtc.milp.encode_expr import Group

__all__ = ["TREE_KINDS", "EXPR_KINDS", "fixings", "witnesses"]

TREE_KINDS = frozenset({"seq", "fallback", "par", "repeat", "pow"})
EXPR_KINDS = frozenset({"max", "norm"})

_Index = dict[str, list[tuple[int, int, float]]]


def _normal_path(path: str) -> str:
    """The encoder's path of a segment: every repetition of a repeat is child 0."""
    parts = path.split(".")
    for i, tok in enumerate(parts[:-1]):
        if tok == "repeat" and parts[i + 1].isdigit():
            parts[i + 1] = "0"
    return ".".join(parts)


def _index(segments: Iterable[Segment]) -> _Index:
    out: _Index = defaultdict(list)
    for s in segments:
        out[_normal_path(s.path)].append((s.lower, s.upper, s.robustness))
    return out


def _segment(key: tuple) -> tuple[int, int]:
    """The segment [l, u] of a tree group's key."""
    return (key[3], key[4]) if key[0] in ("seq", "pow") else (key[2], key[3])


def _tree_choice(key: tuple, idx: _Index):
    """The option a segmentation takes for a tree group, None when the group is inactive."""
    kind, path = key[0], key[1]
    match kind:
        case "seq":     # the chain from child s on [l, u]: child s starts at l
            _, _, s, l, u, first = key
            segs = idx.get(path, ())
            if s == 0 and (l, u) not in {(lo, hi) for lo, hi, _ in segs}:
                return None
            if s > 0 and not any(hi == u and lo < l for lo, hi, _ in segs):
                return None
            ends = [hi for lo, hi, _ in idx.get(first, ()) if lo == l and hi <= u]
            if ends:
                return ends[0]
            return KeyError if s == 0 else None
        case "fallback":
            _, _, l, u, kids = key
            if (l, u) not in {(lo, hi) for lo, hi, _ in idx.get(path, ())}:
                return None
            for j, kid in enumerate(kids):
                for lo, hi, _ in idx.get(kid, ()):
                    if hi == u and l <= lo:
                        return (lo, j)
            return KeyError
        case "par":
            _, _, l, u, kids, m = key
            if (l, u) not in {(lo, hi) for lo, hi, _ in idx.get(path, ())}:
                return None
            values = []
            for j, kid in enumerate(kids):
                v = [r for lo, hi, r in idx.get(kid, ()) if (lo, hi) == (l, u)]
                values.append(v[0] if v else -np.inf)
            return frozenset(sorted(range(len(kids)), key=lambda j: (-values[j], j))[:m])
        case "repeat":
            _, _, l, u, kid = key
            if (l, u) not in {(lo, hi) for lo, hi, _ in idx.get(path, ())}:
                return None
            return sum(1 for lo, hi, _ in idx.get(kid, ()) if l <= lo and hi <= u)
        case "pow":
            _, _, k, l, u, kid = key
            if not any(hi == u and lo <= l for lo, hi, _ in idx.get(path, ())):
                return None
            inside = [(lo, hi) for lo, hi, _ in idx.get(kid, ()) if l <= lo and hi <= u]
            starts = [hi for lo, hi in inside if lo == l]
            return starts[0] if starts and len(inside) == k else None
    raise ValueError(f"not a tree choice: {kind!r}")


def witnesses(groups: Iterable[Group], columns: Mapping[str, np.ndarray],
              expressions: bool = True) -> dict[int, float]:
    """Binary values of the formula (and, with ``expressions``, abs/min/max/polygon)
    choices: the argmax option on the trace, ties to the first."""
    cols = {k: np.asarray(v, dtype=np.float64) for k, v in columns.items()}
    sig = Signals(cols, len(next(iter(cols.values()))) if cols else 0)   # shares atom vectors
    out: dict[int, float] = {}
    for g in groups:
        kind = str(g.key[0])
        if kind in TREE_KINDS or (kind in EXPR_KINDS and not expressions) or g.values is None:
            continue
        values = g.values(cols if kind in EXPR_KINDS else sig)[list(g.options)]
        best = _latest_argmax(values) if kind == "F" else int(np.argmax(values))
        for k, j in enumerate(g.binaries):   # a two-way max has one binary: option 0 at 1
            out[int(j)] = 1.0 if k == best else 0.0
    return out


def _latest_argmax(values: np.ndarray) -> int:
    """The last of the best options: an eventually's witness among equal samples is the
    latest, which leaves a repair the most samples to get there (a demonstration that
    stops short of the goal ties on every sample after it stops; the first of them would
    make the repair reach the goal by the moment it stopped)."""
    return int(values.size - 1 - np.argmax(values[::-1]))


def fixings(groups: Iterable[Group], segments: Iterable[Segment],
            witness: Mapping[int, float]) -> dict[int, float] | None:
    """Values for the binaries of ``groups``: tree choices from a segmentation, the
    others from ``witness`` (:func:`witnesses`; binaries it lacks stay free).

    None when the segmentation does not fit the encoding (a choice the
    encoding pruned as impossible).
    """
    idx = _index(segments)
    out: dict[int, float] = dict(witness)
    dropped: list[tuple[str, int, int]] = []     # par children left out: their subtrees idle
    for g in groups:                             # (a parent's group precedes its subtree's)
        if str(g.key[0]) not in TREE_KINDS:
            continue
        l, u = _segment(g.key)
        if any((g.key[1] == p or g.key[1].startswith(p + ".")) and a <= l and u <= b
               for p, a, b in dropped):
            choice = None
        else:
            choice = _tree_choice(g.key, idx)
        if choice is KeyError:
            return None
        if isinstance(choice, frozenset):
            chosen = [k in choice for k in g.options]
            dropped.extend((kid, l, u) for k, kid in enumerate(g.key[4]) if k not in choice)
        else:
            chosen = [opt == choice for opt in g.options]
            if choice is not None and not any(chosen):
                return None
        for j, c in zip(g.binaries, chosen):
            out[int(j)] = 1.0 if c else 0.0
    return out
