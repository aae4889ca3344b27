"""A solver-neutral mixed-integer linear (or convex quadratic) model.

Variables and constraints are added in blocks from numpy arrays, never one
Python object per coefficient:

    m = Model()
    x = m.add_vars(n, lb=0, ub=10, name="x")                  # indices, an int array
    z = m.add_vars(n, vtype=VarType.BINARY, name="z")
    m.add_rows(rows, cols, vals, lo, hi, name="dyn")          # lo <= A x <= hi, COO triplets
    m.set_objective(cols, vals)                               # minimise c·x (+ constant)

A solver adapter reads :meth:`Model.csr` (or :meth:`Model.csc`) and the bound
and type arrays; nothing here knows about any solver.  Block names map a
variable or row index back to what it means, for diagnostics and export.
"""
from __future__ import annotations

import enum
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from tbtc.errors import EncodingError
from tbtc.limits import MILP_SIZE, too_large

__all__ = ["VarType", "Model", "Status", "Solution", "INF"]

INF = np.inf


def _room(count: int, what: str) -> None:
    """"spec too large" before a model grows past :data:`~tbtc.limits.MILP_SIZE`."""
    if count > MILP_SIZE:
        raise EncodingError([too_large(f"the MILP needs more than {MILP_SIZE:,} {what}",
                                       MILP_SIZE, None, "repair or compile a shorter trace, "
                                       "or a spec with fewer atoms")])


class VarType(enum.IntEnum):
    CONTINUOUS = 0
    INTEGER = 1
    BINARY = 2


_BINARY = VarType.BINARY


class Status(enum.Enum):
    """Outcome of a solve, the same for every solver."""

    OPTIMAL = "optimal"
    FEASIBLE = "feasible"            # a solution, not proven optimal (time limit, gap)
    INFEASIBLE = "infeasible"
    UNBOUNDED = "unbounded"
    TIME_LIMIT = "time limit"        # stopped with no solution
    ERROR = "error"

    @property
    def has_solution(self) -> bool:
        return self in (Status.OPTIMAL, Status.FEASIBLE)


@dataclass(frozen=True)
class Solution:
    status: Status
    x: np.ndarray | None
    objective: float | None
    solver: str
    runtime: float = 0.0
    stats: dict = field(default_factory=dict)   # mip_gap, nodes, iterations, ...
    basis: object = None    # the solver's final LP basis (HiGHS), for Model.start; or None


@dataclass(frozen=True)
class _Block:
    name: str
    start: int
    stop: int


class Model:
    """min c·x + ½ xᵀQx + constant  s.t.  lo ≤ A x ≤ hi,  lb ≤ x ≤ ub,  x_j integral for j ∈ I."""

    def __init__(self, name: str = "tbtc") -> None:
        self.name = name
        self._lb: list[np.ndarray] = []
        self._ub: list[np.ndarray] = []
        self._vtype: list[np.ndarray] = []
        self._rows: list[np.ndarray] = []
        self._cols: list[np.ndarray] = []
        self._vals: list[np.ndarray] = []
        self._lo: list[np.ndarray] = []
        self._hi: list[np.ndarray] = []
        self.num_vars = 0
        self.num_rows = 0
        self.var_blocks: list[_Block] = []
        self.row_blocks: list[_Block] = []
        self.objective = np.zeros(0)
        self.objective_constant = 0.0
        self.quadratic: sp.coo_matrix | None = None
        self._cache: dict[str, object] = {}
        self._scalars: list[tuple[float, float, int]] = []   # add_var's, not yet in _lb …
        self.start: object = None
        """A :attr:`Solution.basis` of a model with the same variables and rows (other
        coefficients, bounds or costs) to warm-start this LP from; a solver that does not
        know it, or a basis of another shape, is ignored."""

    def __copy__(self) -> "Model":
        """A copy that shares the arrays but not the lists, so either may grow or be fixed."""
        out = object.__new__(Model)
        out.__dict__.update(self.__dict__)
        for key, value in self.__dict__.items():
            if isinstance(value, (list, dict)):
                setattr(out, key, type(value)(value))
        return out

    # ------------------------------------------------------------------ variables
    def add_vars(self, n: int, lb=0.0, ub=INF, vtype: VarType = VarType.CONTINUOUS,
                 name: str = "x") -> np.ndarray:
        """``n`` new variables; ``lb``/``ub`` scalars or arrays of length n. Returns their indices."""
        n = int(n)
        _room(self.num_vars + n, "variables")
        if n <= 16 and isinstance(lb, (int, float)) and isinstance(ub, (int, float)):
            return np.array([self.add_var(lb, ub, vtype, name) for _ in range(n)], dtype=np.int64)
        self._join_scalars()
        lb = np.broadcast_to(np.asarray(lb, dtype=np.float64), (n,)).copy()
        ub = np.broadcast_to(np.asarray(ub, dtype=np.float64), (n,)).copy()
        if vtype is VarType.BINARY:
            lb, ub = np.maximum(lb, 0.0), np.minimum(ub, 1.0)
        if np.any(lb > ub):
            raise ValueError(f"variable block {name!r}: a lower bound exceeds its upper bound")
        self._lb.append(lb)
        self._ub.append(ub)
        self._vtype.append(np.full(n, int(vtype), dtype=np.int8))
        idx = np.arange(self.num_vars, self.num_vars + n)
        self.var_blocks.append(_Block(name, self.num_vars, self.num_vars + n))
        self.num_vars += n
        self._cache.clear()
        return idx

    def add_var(self, lb=0.0, ub=INF, vtype: VarType = VarType.CONTINUOUS, name: str = "x") -> int:
        """One new variable; its index.

        The encoders add tens of thousands of these one at a time, so scalar bounds are
        buffered as Python floats and joined into the arrays on the next view (an array
        per call costs ~30 µs: half of a 1000-step encoding), and a variable named like
        the block just before it extends that block.
        """
        if not (isinstance(lb, (int, float)) and isinstance(ub, (int, float))):
            return int(self.add_vars(1, lb, ub, vtype, name)[0])
        lb, ub = float(lb), float(ub)
        if vtype == _BINARY:
            lb, ub = max(lb, 0.0), min(ub, 1.0)
        if lb > ub:
            raise ValueError(f"variable block {name!r}: a lower bound exceeds its upper bound")
        j = self.num_vars
        if j >= MILP_SIZE:
            _room(j + 1, "variables")
        self._scalars.append((lb, ub, int(vtype)))
        last = self.var_blocks[-1] if self.var_blocks else None
        if last is not None and last.name == name and last.stop == j:
            self.var_blocks[-1] = _Block(name, last.start, j + 1)
        else:
            self.var_blocks.append(_Block(name, j, j + 1))
        self.num_vars = j + 1
        if self._cache:
            self._cache.clear()
        return j

    def _join_scalars(self) -> None:
        """Move the buffered add_var bounds into the block arrays."""
        if not self._scalars:
            return
        a = np.array(self._scalars, dtype=np.float64).reshape(-1, 3)
        self._lb.append(a[:, 0])
        self._ub.append(a[:, 1])
        self._vtype.append(a[:, 2].astype(np.int8))
        self._scalars = []

    def fix(self, idx, value) -> None:
        """Fix variables to values (lb = ub = value)."""
        lb, ub = self.bounds()
        lb[np.asarray(idx)] = value
        ub[np.asarray(idx)] = value
        self._lb, self._ub = [lb], [ub]
        self._vtype = [self.vtypes()]
        self._cache.clear()

    def set_bounds(self, idx, lb=None, ub=None) -> None:
        lbs, ubs = self.bounds()
        if lb is not None:
            lbs[np.asarray(idx)] = lb
        if ub is not None:
            ubs[np.asarray(idx)] = ub
        self._lb, self._ub = [lbs], [ubs]
        self._vtype = [self.vtypes()]
        self._cache.clear()

    # ------------------------------------------------------------------ constraints
    def add_rows(self, rows, cols, vals, lo, hi, name: str = "c") -> np.ndarray:
        """Rows ``lo[r] <= sum vals[k] * x[cols[k]] (rows[k] == r) <= hi[r]``.

        ``rows`` are local (0 .. m-1, m = len(lo)); returns the global row indices.
        ``lo``/``hi`` may be ±inf.  Duplicate (row, col) entries are summed.
        """
        lo = np.atleast_1d(np.asarray(lo, dtype=np.float64))
        hi = np.broadcast_to(np.asarray(hi, dtype=np.float64), lo.shape).copy()
        m = lo.shape[0]
        _room(self.num_rows + m, "constraint rows")
        rows = np.asarray(rows, dtype=np.int64)
        cols = np.asarray(cols, dtype=np.int64)
        vals = np.broadcast_to(np.asarray(vals, dtype=np.float64), rows.shape).copy()
        if rows.size and (rows.min() < 0 or rows.max() >= m):
            raise ValueError(f"constraint block {name!r}: a row index is out of range")
        if cols.size and (cols.min() < 0 or cols.max() >= self.num_vars):
            raise ValueError(f"constraint block {name!r}: a column index is out of range")
        self._rows.append(rows + self.num_rows)
        self._cols.append(cols)
        self._vals.append(vals)
        self._lo.append(lo)
        self._hi.append(hi)
        out = np.arange(self.num_rows, self.num_rows + m)
        self.row_blocks.append(_Block(name, self.num_rows, self.num_rows + m))
        self.num_rows += m
        self._cache.clear()
        return out

    def add_row(self, cols, vals, lo=-INF, hi=INF, name: str = "c") -> int:
        cols = np.atleast_1d(np.asarray(cols, dtype=np.int64))
        return int(self.add_rows(np.zeros(cols.size, dtype=np.int64), cols, vals, [lo], [hi],
                                 name)[0])

    # ------------------------------------------------------------------ objective
    def set_objective(self, cols, vals, constant: float = 0.0) -> None:
        """Minimise ``sum vals[k] * x[cols[k]] + constant`` (duplicates summed)."""
        c = np.zeros(self.num_vars)
        np.add.at(c, np.asarray(cols, dtype=np.int64), np.asarray(vals, dtype=np.float64))
        self.objective = c
        self.objective_constant = float(constant)

    def set_quadratic(self, rows, cols, vals) -> None:
        """The ½ xᵀQx term, Q given as symmetric COO triplets (both triangles)."""
        self.quadratic = sp.coo_matrix((np.asarray(vals, float), (np.asarray(rows),
                                        np.asarray(cols))), shape=(self.num_vars,) * 2)

    # ------------------------------------------------------------------ views for adapters
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Fresh arrays (a caller may change them)."""
        self._join_scalars()
        if not self._lb:
            return np.zeros(0), np.zeros(0)
        if len(self._lb) > 1:          # joined once, not on every view
            self._lb, self._ub = [np.concatenate(self._lb)], [np.concatenate(self._ub)]
        return self._lb[0].copy(), self._ub[0].copy()

    def vtypes(self) -> np.ndarray:
        """A fresh array of :class:`VarType` codes."""
        self._join_scalars()
        if not self._vtype:
            return np.zeros(0, dtype=np.int8)
        if len(self._vtype) > 1:
            self._vtype = [np.concatenate(self._vtype)]
        return self._vtype[0].copy()

    def row_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        lo = np.concatenate(self._lo) if self._lo else np.zeros(0)
        hi = np.concatenate(self._hi) if self._hi else np.zeros(0)
        return lo, hi

    def coo(self) -> sp.coo_matrix:
        if "coo" not in self._cache:
            rows = np.concatenate(self._rows) if self._rows else np.zeros(0, dtype=np.int64)
            cols = np.concatenate(self._cols) if self._cols else np.zeros(0, dtype=np.int64)
            vals = np.concatenate(self._vals) if self._vals else np.zeros(0)
            self._cache["coo"] = sp.coo_matrix((vals, (rows, cols)),
                                               shape=(self.num_rows, self.num_vars))
        return self._cache["coo"]  # type: ignore[return-value]

    def csr(self) -> sp.csr_matrix:
        m = self.coo().tocsr()
        m.sum_duplicates()
        return m

    def csc(self) -> sp.csc_matrix:
        m = self.coo().tocsc()
        m.sum_duplicates()
        return m

    def cost(self) -> np.ndarray:
        c = np.zeros(self.num_vars)
        c[: self.objective.size] = self.objective
        return c

    @property
    def is_mip(self) -> bool:
        return bool(np.any(self.vtypes() != VarType.CONTINUOUS))

    @property
    def has_free_integers(self) -> bool:
        """Whether some integer variable is not fixed to an integer (lb = ub = round(lb)):
        a model whose integers are all fixed (a landmark's binaries) is an LP in effect."""
        ints = self.vtypes() != VarType.CONTINUOUS
        if not ints.any():
            return False
        lb, ub = self.bounds()
        lb, ub = lb[ints], ub[ints]
        return bool(np.any((lb != ub) | (lb != np.round(lb))))

    @property
    def num_integer(self) -> int:
        return int(np.count_nonzero(self.vtypes() != VarType.CONTINUOUS))

    # ------------------------------------------------------------------ diagnostics
    def var_name(self, j: int) -> str:
        for b in self.var_blocks:
            if b.start <= j < b.stop:
                return f"{b.name}[{j - b.start}]"
        raise IndexError(j)

    def row_name(self, r: int) -> str:
        for b in self.row_blocks:
            if b.start <= r < b.stop:
                return f"{b.name}[{r - b.start}]"
        raise IndexError(r)

    def violation(self, x: np.ndarray, tol: float = 1e-6) -> list[str]:
        """Names of the bounds and rows that ``x`` violates by more than ``tol`` (for tests)."""
        out = []
        lb, ub = self.bounds()
        for j in np.flatnonzero((x < lb - tol) | (x > ub + tol)):
            out.append(self.var_name(int(j)))
        ints = self.vtypes() != VarType.CONTINUOUS
        for j in np.flatnonzero(ints & (np.abs(x - np.round(x)) > tol)):
            out.append(f"{self.var_name(int(j))} not integral")
        ax = self.csr() @ x
        lo, hi = self.row_bounds()
        for r in np.flatnonzero((ax < lo - tol) | (ax > hi + tol)):
            out.append(self.row_name(int(r)))
        return out

    def __repr__(self) -> str:
        return (f"Model({self.name!r}: {self.num_vars} vars ({self.num_integer} integer), "
                f"{self.num_rows} rows, {self.coo().nnz} nonzeros)")
