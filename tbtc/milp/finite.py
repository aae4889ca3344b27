"""Exact repair on a finite-state model: a shortest path through cells × the tree's automaton.

On a model whose states per step are a finite set with fixed moves between them
(a grid world: ``domain()`` and ``steps()``), the optimal repair

    argmin Σ_t d_t(c_t)   s.t.  c_0 … c_{n−1} follows the moves,  ρ(T, σ(c)) ≥ δ

is a shortest path in a layered graph.  ρ ≥ δ is a regular property of the
sequence of atom valuations (:mod:`tbtc.milp.automaton`), and each cell fixes the
valuation of the atoms over the model's signals (atoms that read recorded,
ungoverned signals also depend on t).  So the layer t holds the pairs
(cell, automaton state) and

    V_0(c, q)  = d_0(c)                    for q ∈ δ(start, L_0(c)), c the recorded start
    V_t(c, q)  = d_t(c) + min { V_{t−1}(c', q') : c' → c a move, q ∈ δ(q', L_t(c)) }

with the answer the least V_{n−1}(c, q) over accepting q: exact for any metric
that is a sum over steps (l1, linf, l2), in O(n · (cells · moves · Q + edges))
time, vectorised per layer, and O(n · cells · Q) bytes of back-pointers (one
move index and one state index per pair) — a 10⁴-step demo on a 20×20 map with a
reach-avoid tree is a few seconds and tens of MB.  No MILP solver is involved;
which trees qualify is decided before the search, from the automaton's size
(:class:`~tbtc.milp.automaton.TooLarge` past the budgets).
"""
from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from tbtc import ir
from tbtc.eval.expr import eval_expr
from tbtc.milp.automaton import TooLarge, TreeAutomaton, atoms_of
from tbtc.milp.deadline import TimeUp
from tbtc.milp.encode_stl import atom_rho
from tbtc.passes import signals_of

__all__ = ["FiniteResult", "finite_repair", "TooLarge", "InstanceTooLarge", "TimeUp",
           "MAX_STATES", "MAX_BYTES"]

MAX_STATES = 20000
"""Automaton states past which a tree is left to the MILP."""
MAX_BYTES = 1 << 30
"""Back-pointer memory past which an instance is left to the MILP."""


class InstanceTooLarge(TooLarge):
    """The trace × cells × states product is over the memory budget (no method can help:
    the MILP of such an instance is larger still)."""


@dataclass(frozen=True)
class FiniteResult:
    """The optimal governed columns (None: no trace under the model satisfies the tree)."""

    columns: dict[str, np.ndarray] | None
    cost: float
    states: int
    letters: int
    reason: str = ""


def step_costs(domain: Mapping[str, np.ndarray], original: Mapping[str, np.ndarray],
               governed: tuple[str, ...], metric: str) -> np.ndarray:
    """d_t(c): the distance of cell c to the recorded sample t, (n, cells)."""
    out = None
    for s in governed:
        d = np.abs(np.asarray(domain[s], float)[None, :] - np.asarray(original[s], float)[:, None])
        if metric == "l2":
            np.square(d, out=d)
        if out is None:
            out = d
        elif metric == "linf":
            np.maximum(out, d, out=out)
        else:
            out += d
    return out


def start_cell(domain: Mapping[str, np.ndarray], original: Mapping[str, np.ndarray],
               governed: tuple[str, ...]) -> int | None:
    """The cell of the recorded first sample, None when it is not one of the model's."""
    at = np.ones(len(next(iter(domain.values()))), dtype=bool)
    for s in governed:
        at &= np.asarray(domain[s], float) == float(np.asarray(original[s])[0])
    hits = np.flatnonzero(at)
    return int(hits[0]) if hits.size else None


def propositional_values(phi: ir.Formula, columns: Mapping[str, np.ndarray],
                         size: int) -> np.ndarray:
    """ρ of a propositional NNF formula at every sample (min for and, max for or)."""
    match phi:
        case ir.BoolConst(value=v):
            return np.full(size, np.inf if v else -np.inf)
        case ir.And(left=a, right=b):
            return np.minimum(propositional_values(a, columns, size),
                              propositional_values(b, columns, size))
        case ir.Or(left=a, right=b):
            return np.maximum(propositional_values(a, columns, size),
                              propositional_values(b, columns, size))
    rho = atom_rho(phi)
    if rho is None:
        raise TypeError(f"not a propositional NNF formula: {type(phi).__name__}")
    return eval_expr(rho, columns, size)


def _valuations(atoms: list[ir.Formula], domain: Mapping[str, np.ndarray],
                fixed: Mapping[str, np.ndarray], n: int, margin: float) -> np.ndarray:
    """[ρ(atom) ≥ δ] per atom: (cells, atoms) when no atom reads a recorded signal, else
    (n, cells, atoms)."""
    f = len(next(iter(domain.values())))
    dynamic = any(signals_of(a) & fixed.keys() for a in atoms)
    shape = (n, f) if dynamic else (f,)
    out = np.empty(shape + (len(atoms),), dtype=bool)
    if dynamic:
        cols = {k: np.tile(np.asarray(v, float), n) for k, v in domain.items()}
        cols.update({k: np.repeat(np.asarray(v, float), f) for k, v in fixed.items()})
    else:
        cols = {k: np.asarray(v, float) for k, v in domain.items()}
    size = n * f if dynamic else f
    for j, atom in enumerate(atoms):
        missing = signals_of(atom) - cols.keys()
        if missing:
            raise TooLarge(f"an atom reads {', '.join(sorted(missing))}, which neither the "
                           "model nor the recording gives")
        with np.errstate(invalid="ignore"):
            ok = propositional_values(atom, cols, size) >= margin           # NaN: fails
        out[..., j] = ok.reshape(shape)
    return out


def _letters(valuations: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(letter id per cell or per (t, cell), one valuation row per letter)."""
    if valuations.shape[-1] == 0:
        return np.zeros(valuations.shape[:-1], dtype=np.int64), np.zeros((1, 0), dtype=bool)
    flat = valuations.reshape(-1, valuations.shape[-1])
    packed = np.packbits(flat, axis=1)
    table, ids = np.unique(packed, axis=0, return_inverse=True)
    rows = np.unpackbits(table, axis=1, count=flat.shape[1]).astype(bool)
    return ids.reshape(valuations.shape[:-1]), rows


class _Edges:
    """The automaton's moves of one layer as flat (state, cell) index arrays, sorted by
    destination, so that a layer is one gather and one ``minimum.reduceat``."""

    def __init__(self, edges: list[dict[int, tuple[int, ...]]], row: np.ndarray, f: int) -> None:
        srcs, dsts = [], []
        for letter in np.unique(row):
            cells = np.flatnonzero(row == letter)
            pairs = [(q, r) for q, out in enumerate(edges) for r in out.get(int(letter), ())]
            if not pairs:
                continue
            p = np.asarray(pairs, dtype=np.int64)
            srcs.append((p[:, :1] * f + cells[None, :]).ravel())
            dsts.append((p[:, 1:] * f + cells[None, :]).ravel())
        if not srcs:
            self.src = self.dst = self.starts = np.zeros(0, dtype=np.int64)
            return
        src, dst = np.concatenate(srcs), np.concatenate(dsts)
        order = np.argsort(dst, kind="stable")
        self.src, dst = src[order], dst[order]
        self.starts = np.r_[0, np.flatnonzero(np.diff(dst)) + 1].astype(np.int64)
        self.dst = dst[self.starts]
        self.cells = self.dst % f
        self.counts = np.diff(np.r_[self.starts, src.size])


def finite_repair(tree: ir.Tree, decls: Mapping[str, ir.SignalDecl],
                  original: Mapping[str, np.ndarray], domain: Mapping[str, np.ndarray],
                  pred: np.ndarray, governed: tuple[str, ...], metric: str, margin: float,
                  free_start: bool = False, deadline: float | None = None,
                  max_states: int = MAX_STATES, max_bytes: int = MAX_BYTES) -> FiniteResult:
    """The optimal repair of ``original`` on the model (``domain`` columns per cell,
    ``pred[c]`` the cells that may precede c, padded with the number of cells), as in
    the module docstring.  Raises :class:`TooLarge` when the tree or the instance is
    over budget (take the MILP), :class:`TimeUp` past ``deadline``."""
    domain = {k: np.asarray(v, dtype=np.float64) for k, v in domain.items()}
    n = len(next(iter(original.values())))
    f = len(next(iter(domain.values())))
    pred = np.asarray(pred, dtype=np.int64)
    fixed = {k: np.asarray(v, dtype=np.float64) for k, v in original.items() if k not in governed}
    if n * f * 11 > max_bytes:               # step costs (8 bytes) and the least back-pointers
        raise InstanceTooLarge(f"{n} steps × {f} cells need more than {max_bytes >> 20} MB")
    cost = step_costs(domain, original, governed, metric)
    inside = np.ones(f, dtype=bool)
    for name, col in domain.items():
        if name in decls:
            lo, hi = decls[name].bounds or (-np.inf, np.inf)
            inside &= (col >= lo) & (col <= hi)
    cost[:, ~inside] = np.inf
    start = None if free_start else start_cell(domain, original, governed)
    atoms = atoms_of(tree)
    letter, rows = _letters(_valuations(atoms, domain, fixed, n, margin))
    auto = TreeAutomaton(tree, n, atoms, rows, max_states)
    edges, accepting = auto.explore(range(len(rows)))
    q = len(edges)
    qtype = np.uint16 if q < 1 << 16 else np.int32
    if n * q * f * (1 + np.dtype(qtype).itemsize) > max_bytes:
        raise InstanceTooLarge(f"{n} steps × {f} cells × {q} automaton states need more than "
                       f"{max_bytes >> 20} MB of back-pointers")
    if not free_start and start is None:
        at = ", ".join(f"{s} = {float(np.asarray(original[s])[0]):g}" for s in governed)
        return FiniteResult(None, np.inf, q, len(rows), f"the recording starts at {at}, "
                            "which is not a free cell of the model (off the map or on an "
                            "obstacle); repair with a free start, or fix the first sample")
    if n == 0:
        return FiniteResult(None, np.inf, q, len(rows), "the recording has no samples")
    found = _search(edges, np.asarray(accepting), letter, cost, pred, start, deadline, qtype)
    if found is None:
        why = ""
        if letter.ndim == 1:         # atoms of the cell alone: lengths can be compared
            why = _why_infeasible(tree, atoms, rows, letter, pred, inside, start, n,
                                  max_states, deadline)
        return FiniteResult(None, np.inf, q, len(rows), why)
    path, total = found
    return FiniteResult({k: v[path] for k, v in domain.items()}, total, q, len(rows))


def _shortest(edges, accepting: np.ndarray, letter: np.ndarray, pred: np.ndarray,
              inside: np.ndarray, starts: np.ndarray, limit: int,
              deadline: float | None) -> int | None:
    """The fewest samples of a path from ``starts`` that the automaton accepts (breadth
    first over cells × states), None when there is none of at most ``limit``."""
    f = letter.size
    q = len(edges)
    e = _Edges(edges, letter, f)
    pred_t = np.ascontiguousarray(pred.T)
    seen = np.zeros(q * f, dtype=bool)
    reach = np.zeros((q, f + 1), dtype=bool)
    reach[0, :f] = starts & inside
    frontier = reach[:, :f]
    for length in range(1, limit + 1):
        if deadline is not None and time.perf_counter() > deadline:
            return None
        if length > 1:
            frontier = reach[:, pred_t].any(axis=1) & inside
        nxt = np.zeros(q * f, dtype=bool)
        if e.src.size:
            nxt[e.dst] = np.logical_or.reduceat(frontier.ravel()[e.src], e.starts)
        nxt &= ~seen
        if not nxt.any():
            return None
        if nxt.reshape(q, f)[accepting].any():
            return length
        seen |= nxt
        reach[:, :f] = nxt.reshape(q, f)
    return None


def _why_infeasible(tree: ir.Tree, atoms, rows, letter: np.ndarray, pred: np.ndarray,
                    inside: np.ndarray, start: int | None, n: int, max_states: int,
                    deadline: float | None) -> str:
    """Why no repair exists, where a search of lengths can tell cheaply: the tree needs
    more samples than the recording has (the goal is too far), or it cannot be satisfied
    from the recorded start, or on this model at all."""
    f = letter.size
    limit = max(4 * n, 4 * f)
    try:
        auto = TreeAutomaton(tree, 10 ** 9, atoms, rows, max_states)
        edges, accepting = auto.explore(range(len(rows)))
    except TooLarge:
        return ""
    accepting = np.asarray(accepting)
    here = np.zeros(f, dtype=bool)
    if start is None:
        here[:] = True
    else:
        here[start] = True
    m = _shortest(edges, accepting, letter, pred, inside, here, limit, deadline)
    if m is not None and m > n:
        return (f"from the recorded start the tree needs at least {m} samples (the goal is "
                f"farther than the recording is long: it has {n})")
    if m is not None:
        return (f"no trace of exactly {n} samples satisfies the tree, though one of {m} "
                "would (a move or a stay the model lacks?)")
    if start is not None and _shortest(edges, accepting, letter, pred, inside,
                                       np.ones(f, dtype=bool), limit, deadline) is not None:
        return ("no trace from the recorded start satisfies the tree, of any length up to "
                f"{limit}; from another start one does")
    return (f"no trace on this model satisfies the tree, from any start and of any length up "
            f"to {limit}: the tree is unsatisfiable here (check its atoms against the map)")


def _search(edges, accepting: np.ndarray, letter: np.ndarray, cost: np.ndarray,
            pred: np.ndarray, start: int | None, deadline: float | None, qtype):
    n, f = cost.shape
    q = len(edges)
    static = letter.ndim == 1
    cache: dict[bytes, _Edges] = {}

    def layer_edges(t: int) -> _Edges:
        row = letter if static else letter[t]
        key = b"" if static else row.tobytes()
        e = cache.get(key)
        if e is None:
            if len(cache) > 64:
                cache.clear()
            e = cache[key] = _Edges(edges, row, f)
        return e

    pred_t = np.ascontiguousarray(pred.T)      # moves first: reductions run over rows
    moves = np.empty((n, q, f), dtype=np.uint8)
    back = np.zeros((n, q, f), dtype=qtype)
    best = np.full((q, f + 1), np.inf)        # column f: the padding of pred, always +∞
    if start is None:
        best[0, :f] = 0.0
    else:
        best[0, start] = 0.0
    value = best[:, :f]
    nxt = np.empty(q * f)
    for t in range(n):
        if deadline is not None and time.perf_counter() > deadline:
            raise TimeUp(f"the finite-state search passed its deadline at step {t} of {n}")
        if t > 0:
            options = best[:, pred_t]                                # (q, moves, f)
            options.argmin(axis=1, out=moves[t])
            value = options.min(axis=1)
        e = layer_edges(t)
        nxt.fill(np.inf)
        if e.src.size:
            vals = value.ravel()[e.src]
            mins = np.minimum.reduceat(vals, e.starts)
            nxt[e.dst] = mins + cost[t, e.cells]
            hit = np.flatnonzero(vals == np.repeat(mins, e.counts))
            back[t].ravel()[e.dst] = e.src[hit[np.searchsorted(hit, e.starts)]] // f
        best[:, :f] = nxt.reshape(q, f)
        value = best[:, :f]
    final = np.where(accepting[:, None], value, np.inf)
    end = int(np.argmin(final))
    total = float(final.ravel()[end])
    if not np.isfinite(total):
        return None
    state, cell = divmod(end, f)
    path = np.empty(n, dtype=np.int64)
    for t in range(n - 1, -1, -1):
        path[t] = cell
        state = int(back[t, state, cell])
        if t > 0:
            cell = int(pred[cell, moves[t, state, cell]])
    return path, total
