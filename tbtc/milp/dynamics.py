"""System models that constrain a repaired trace: grid worlds, integrators, Dubins cars, LTI.

The encoder creates one model variable per signal and time step (with the signal's declared
bounds) and calls ``dynamics.constrain(m, states, original, length, free_start)``; the
dynamics adds its own variables and rows.  Signals it does not govern stay fixed to the
original trace (the encoder's job).  Unless ``free_start``, the first state equals the
original trace's first sample.

>>> from tbtc.milp.model import Model
>>> m = Model(); x = m.add_vars(3, 0, 9, name="x")
>>> SingleIntegrator(v=1.0, dt=1.0, signals=("x",)).constrain(
...     m, {"x": x}, {"x": np.array([0.0, 1.0, 2.0])}, 3, free_start=False)
>>> m.num_rows
3
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Mapping, Protocol, Sequence

import numpy as np

from tbtc.errors import EncodingError, ModelError, UsageError
from tbtc.milp.model import INF, Model, VarType
from tbtc.milp.model_files import LTI_FORM, read_lti, read_map

__all__ = ["Dynamics", "Grid", "SingleIntegrator", "Dubins", "LTI"]


class Dynamics(Protocol):
    """What the encoder needs from a system model.

    A model with finitely many states per step may also define ``domain() ->
    {signal: column}`` listing them (:meth:`Grid.domain`); repair passes it to the
    encoder, which then decides the atoms that hold on every state or on none.
    """

    signals: tuple[str, ...]

    def constrain(self, m: Model, states: Mapping[str, np.ndarray],
                  original: Mapping[str, np.ndarray], length: int, free_start: bool) -> None:
        ...


def _columns(signals: Sequence[str], states: Mapping[str, np.ndarray], length: int,
             who: str) -> list[np.ndarray]:
    out = []
    for s in signals:
        if s not in states:
            raise EncodingError(f"{who} governs signal {s!r}, which the spec does not declare",
                                None, f"declare `signal {s}` or pass signals=... to the model")
        idx = np.asarray(states[s], dtype=np.int64)
        if idx.shape != (length,):
            raise EncodingError(f"{who}: signal {s!r} has {idx.size} state variables, "
                                f"expected {length}")
        out.append(idx)
    return out


def _fix_start(m: Model, cols: list[np.ndarray], signals: Sequence[str],
               original: Mapping[str, np.ndarray], name: str) -> None:
    x0 = np.array([float(np.asarray(original[s])[0]) for s in signals])
    m.add_rows(np.arange(len(cols)), [c[0] for c in cols], 1.0, x0, x0, name=f"{name}_start")


def _differences(m: Model, a: np.ndarray, b: np.ndarray, lo, hi, name: str) -> None:
    """Rows ``lo <= a[t+1] - b[t] <= hi`` for every step (a, b state index arrays)."""
    k = a.size - 1
    t = np.arange(k)
    m.add_rows(np.r_[t, t], np.r_[a[1:], b[:-1]], np.r_[np.ones(k), -np.ones(k)],
               np.broadcast_to(lo, (k,)), np.broadcast_to(hi, (k,)), name=name)


# ----------------------------------------------------------------------------- grid world
class Grid:
    """A gym-simplegrid world: integer cells, x = column, y = row, origin top-left.

    Each step moves to one of the 4 neighbours or stays (unless ``stay=False``), never onto an
    obstacle or off the map.  Exact MILP formulation, x and y integer (integer copies are
    added for real-valued states):

    * moves: the diamond ``-1 <= (x_{t+1} - x_t) ± (y_{t+1} - y_t) <= 1``, whose integer points
      are exactly the stays and the 4 neighbour moves and which is their convex hull, so no
      move binaries; without stay, ``Δx + Δy = 2 p_t - 1`` with one binary p_t per step;
    * cells: a disjoint cover of the free cells by rectangles (:meth:`boxes`, 13 for the
      10×10 grid world), one-hot binaries ``z[t,k]`` per step and
      ``Σ_k x_lo,k z[t,k] <= x_t <= Σ_k x_hi,k z[t,k]`` (the same for y).  A map without
      obstacles needs no box binaries, only the bounds.

    Measured with HiGHS on the grid-world spec, 50-step demos (benchmarks/repair.py): one-hot
    cell occupancy with reachability rows is over 14× slower (time limits), row runs instead
    of boxes 1.2× (milp) to 1.5× (landmark), four move binaries per step about 2×, and
    box-adjacency cuts z[t+1,k] <= Σ_{k' ~ k} z[t,k'] about 2× slower too.
    """

    def __init__(self, obstacles: np.ndarray, stay: bool = True,
                 signals: tuple[str, str] = ("x", "y")) -> None:
        obstacles = np.asarray(obstacles, dtype=bool)
        if obstacles.ndim != 2 or 0 in obstacles.shape:
            raise ModelError("a grid map must be a non-empty rows × columns array")
        if obstacles.all():
            raise ModelError("a grid map needs at least one free cell")
        if len(signals) != 2:
            raise UsageError(f"a grid governs two signals (column, row), got {signals!r}")
        self.obstacles = obstacles
        self.stay = bool(stay)
        self.signals = tuple(signals)
        self._boxes: np.ndarray | None = None

    @classmethod
    def from_file(cls, path: str | Path, stay: bool = True,
                  signals: tuple[str, str] = ("x", "y")) -> "Grid":
        """Read a map: rows of 0/1 (1 = obstacle), digits separated by spaces or not
        (:func:`tbtc.milp.model_files.read_map`)."""
        return cls(read_map(path), stay, signals)

    def boxes(self) -> np.ndarray:
        """Free rectangles ``(x_lo, x_hi, y_lo, y_hi)`` whose union is the free cells.

        Greedy: the largest free rectangle of cells not yet covered, until none is left; a
        partition, because overlapping boxes make equivalent choices that slow branching.
        13 boxes for the grid-world map instead of 90 cells or 17 row runs.
        """
        if self._boxes is None:
            self._boxes = self._cover()
        return self._boxes

    def _cover(self) -> np.ndarray:
        free = ~self.obstacles
        rows, cols = free.shape
        if rows * cols > 1024:                       # the enumeration below is (rows·cols)²
            return self._row_runs()
        r0, r1, c0, c1 = (a.ravel() for a in np.meshgrid(
            np.arange(rows), np.arange(rows), np.arange(cols), np.arange(cols), indexing="ij"))
        keep = (r0 <= r1) & (c0 <= c1)
        r0, r1, c0, c1 = r0[keep], r1[keep] + 1, c0[keep], c1[keep] + 1

        def count(mask: np.ndarray) -> np.ndarray:
            p = np.zeros((rows + 1, cols + 1), dtype=np.int64)
            p[1:, 1:] = mask.cumsum(0).cumsum(1)
            return p[r1, c1] - p[r0, c1] - p[r1, c0] + p[r0, c0]
        area = (r1 - r0) * (c1 - c0)
        ok = count(self.obstacles) == 0
        r0, r1, c0, c1, area = r0[ok], r1[ok], c0[ok], c1[ok], area[ok]
        uncovered, out = free.copy(), []
        while uncovered.any():
            gain = np.where(count(uncovered) == area, area, -1)     # disjoint: no symmetry
            k = int(np.argmax(gain))
            out.append((c0[k], c1[k] - 1, r0[k], r1[k] - 1))
            uncovered[r0[k]:r1[k], c0[k]:c1[k]] = False
        return np.array(out, dtype=np.int64)

    def _row_runs(self) -> np.ndarray:
        out = []
        for y, cells in enumerate(~self.obstacles):
            padded = np.r_[False, cells, False]
            starts = np.flatnonzero(~padded[:-1] & padded[1:])
            stops = np.flatnonzero(padded[:-1] & ~padded[1:]) - 1
            out.extend((a, b, y, y) for a, b in zip(starts, stops))
        return np.array(out, dtype=np.int64)

    def domain(self) -> dict[str, np.ndarray]:
        """Every state of a step: the free cells, as columns (x, y) — for the encoder,
        which decides atoms that hold on all of them or on none (the obstacle atoms)."""
        ys, xs = np.nonzero(~self.obstacles)
        return {self.signals[0]: xs.astype(np.float64), self.signals[1]: ys.astype(np.float64)}

    def steps(self) -> np.ndarray:
        """Predecessors of each free cell (in :meth:`domain` order), padded with the
        number of cells: its neighbours, and itself unless ``stay=False``."""
        rows, cols = self.obstacles.shape
        ys, xs = np.nonzero(~self.obstacles)
        f = xs.size
        where = np.full((rows + 2, cols + 2), f, dtype=np.int64)    # a border of "none"
        where[ys + 1, xs + 1] = np.arange(f)
        moves = ((0, 1), (0, -1), (1, 0), (-1, 0)) + (((0, 0),) if self.stay else ())
        return np.stack([where[ys + 1 + dy, xs + 1 + dx] for dy, dx in moves], axis=1)

    def constrain(self, m: Model, states: Mapping[str, np.ndarray],
                  original: Mapping[str, np.ndarray], length: int, free_start: bool) -> None:
        xs, ys = _columns(self.signals, states, length, "the grid model")
        rows, cols = self.obstacles.shape
        m.set_bounds(xs, lb=np.maximum(m.bounds()[0][xs], 0),
                     ub=np.minimum(m.bounds()[1][xs], cols - 1))
        m.set_bounds(ys, lb=np.maximum(m.bounds()[0][ys], 0),
                     ub=np.minimum(m.bounds()[1][ys], rows - 1))
        self._integral(m, xs, cols - 1, "grid_cell_x")
        self._integral(m, ys, rows - 1, "grid_cell_y")
        if not free_start:
            self._check_start(original)
            _fix_start(m, [xs, ys], self.signals, original, "grid")
        if length > 1:
            self._moves(m, xs, ys, length)
        self._free_cells(m, xs, ys, length)

    def _check_start(self, original: Mapping[str, np.ndarray]) -> None:
        x0, y0 = (float(np.asarray(original[s])[0]) for s in self.signals)
        rows, cols = self.obstacles.shape
        if not (x0.is_integer() and y0.is_integer() and 0 <= x0 < cols and 0 <= y0 < rows):
            raise EncodingError(f"the trace starts at ({x0:g}, {y0:g}), not a cell of the "
                                f"{cols}×{rows} map", None, "repair with free_start=True")
        if self.obstacles[int(y0), int(x0)]:
            raise EncodingError(f"the trace starts on the obstacle ({x0:g}, {y0:g})", None,
                                "repair with free_start=True")

    def _moves(self, m: Model, xs: np.ndarray, ys: np.ndarray, length: int) -> None:
        # |Δx| + |Δy| <= 1 is the diamond -1 <= Δx ± Δy <= 1: integer points are exactly the
        # stays and the 4 neighbour moves, and it is the convex hull of those moves.
        k = length - 1
        t = np.repeat(np.arange(k), 4)
        for sign, name in ((1.0, "grid_step_sum"), (-1.0, "grid_step_diff")):
            cols = np.c_[xs[1:], xs[:-1], ys[1:], ys[:-1]].ravel()
            vals = np.tile([1.0, -1.0, sign, -sign], k)
            if sign > 0 and not self.stay:
                # Δx + Δy = 2 odd_t − 1 in {−1, 1}: no standing still
                odd = m.add_vars(k, vtype=VarType.BINARY, name="grid_parity")
                m.add_rows(np.r_[t, np.arange(k)], np.r_[cols, odd],
                           np.r_[vals, np.full(k, -2.0)], -np.ones(k), -np.ones(k), name=name)
            else:
                m.add_rows(t, cols, vals, -np.ones(k), np.ones(k), name=name)

    def _integral(self, m: Model, idx: np.ndarray, hi: int, name: str) -> None:
        """Integer copies of continuous states (an int signal's states already are)."""
        cont = idx[m.vtypes()[idx] == VarType.CONTINUOUS]
        if cont.size:
            copy = m.add_vars(cont.size, 0, hi, VarType.INTEGER, name=name)
            r = np.arange(cont.size)
            m.add_rows(np.r_[r, r], np.r_[cont, copy], np.r_[np.ones(r.size), -np.ones(r.size)],
                       np.zeros(r.size), np.zeros(r.size), name=name)

    def _free_cells(self, m: Model, xs: np.ndarray, ys: np.ndarray, length: int) -> None:
        if not self.obstacles.any():
            return
        boxes = self.boxes().astype(float)
        n = len(boxes)
        z = m.add_vars(length * n, vtype=VarType.BINARY, name="grid_box").reshape(length, n)
        t = np.arange(length)
        zt = np.repeat(t, n)
        m.add_rows(zt, z.ravel(), 1.0, np.ones(length), np.ones(length), name="grid_one_box")
        rows = np.r_[zt, t]
        for j, (name, target, lo, hi) in enumerate((("x_lo", xs, -INF, 0), ("x_hi", xs, 0, INF),
                                                    ("y_lo", ys, -INF, 0), ("y_hi", ys, 0, INF))):
            # Σ_k lo_k z[t,k] <= x_t <= Σ_k hi_k z[t,k]
            m.add_rows(rows, np.r_[z.ravel(), target],
                       np.r_[np.tile(boxes[:, j], length), -np.ones(length)],
                       np.full(length, lo, dtype=float), np.full(length, hi, dtype=float),
                       name=f"grid_box_{name}")


# ----------------------------------------------------------------------------- continuous
class SingleIntegrator:
    """``|p_{t+1} − p_t| <= v·dt`` on every governed axis."""

    def __init__(self, v: float, dt: float, signals: tuple[str, ...] = ("x", "y")) -> None:
        if not (v >= 0 and dt > 0 and math.isfinite(v) and math.isfinite(dt)):
            raise UsageError(f"integrator needs v >= 0 and dt > 0, got v={v}, dt={dt}")
        self.v, self.dt, self.signals = float(v), float(dt), tuple(signals)

    def constrain(self, m: Model, states: Mapping[str, np.ndarray],
                  original: Mapping[str, np.ndarray], length: int, free_start: bool) -> None:
        cols = _columns(self.signals, states, length, "the integrator model")
        if not free_start:
            _fix_start(m, cols, self.signals, original, "integrator")
        step = self.v * self.dt
        for s, c in zip(self.signals, cols):
            if length > 1:
                _differences(m, c, c, -step, step, name=f"integrator_{s}")


class Dubins:
    """Linearized Dubins car: the headings are data, only the speeds are decided.

    With θ_t fixed, ``x_{t+1} = x_t + v_t cos θ_t dt``, ``y_{t+1} = y_t + v_t sin θ_t dt``,
    ``0 <= v_t <= v`` is linear in (x, y, v_t).  θ_t is read from the ``heading`` column of the
    original trace, which must then respect ``|wrap(θ_{t+1} − θ_t)| <= w·dt`` (checked).  With
    ``heading=None`` θ_t is estimated from the original positions (atan2 of each step; a
    standing step keeps the previous heading) and then rate-limited to ``w·dt`` per step,
    so the fixed headings always satisfy the turn-rate bound.  The linearization is exactly
    this freezing of θ: a repair cannot turn the car differently from the demonstration.

    ``steer=δ`` (radians, > 0) lets the repair turn: θ_t is decided too, within δ of the
    fixed θ̄_t and with ``|θ_{t+1} − θ_t| <= w·dt``, and each step is the first-order
    expansion of ``v cos θ``, ``v sin θ`` around the recording's own step (speed v̄_t, θ̄_t):
    ``x_{t+1} − x_t = dt (cos θ̄_t v_t − v̄_t sin θ̄_t (θ_t − θ̄_t))`` and the same for y with
    sin, cos.  Exact for δ → 0; its error in a step is O(v δ² dt), so keep δ small (a few
    tenths of a radian).  A path around an obstacle on the recorded line needs it.

    ``reverse=True`` lets the car back up: ``-v <= v_t <= v``, and with ``steer`` v̄_t is the
    recorded step's signed component along θ̄_t (negative where the recording drives
    backwards, as a car agent may), so the expansion is around the motion the recording
    made.  Without it a recording that backs up cannot be followed (v_t ≥ 0).

    ``exact=True`` (with ``steer``) repairs under the car itself, not its linearization:
    a repaired trace is a rollout ``x_{t+1} = x_t + v_t cos θ_t dt`` (and y) of speeds and
    headings within the bounds, ``|θ_{t+1} − θ_t| <= w·dt``, the first heading within δ of
    the recorded one, and the trace's heading column holds the θ_t (wrapped to (−π, π]).  Each
    LP linearizes around a point, first the recording; :meth:`project` rolls its solution's
    controls out exactly, and the rollout is what repair verifies.  The landmark's rounds
    (:mod:`tbtc.milp.convexify`) re-linearize around each rollout (:meth:`around`),
    sequential convex programming with δ as the trust region, so the car may turn away from
    the recording a little each round.  The heading column is required.
    """

    def __init__(self, v: float, w: float, dt: float, signals: tuple[str, str] = ("x", "y"),
                 heading: str | None = "heading", steer: float | None = None,
                 reverse: bool = False, exact: bool = False) -> None:
        if not (v >= 0 and w >= 0 and dt > 0 and all(map(math.isfinite, (v, w, dt)))):
            raise UsageError(f"dubins needs v >= 0, w >= 0 and dt > 0, got v={v}, w={w}, dt={dt}")
        if steer is not None and not (0 < steer <= math.pi and math.isfinite(steer)):
            raise UsageError(f"dubins needs 0 < steer <= pi (radians), got steer={steer}")
        if len(signals) != 2:
            raise UsageError(f"dubins governs two signals (x, y), got {signals!r}")
        self.v, self.w, self.dt = float(v), float(w), float(dt)
        self.signals, self.heading = tuple(signals), heading
        if exact and (steer is None or heading is None):
            raise UsageError("dubins exact=true needs steer=RAD (how far each LP may turn from "
                             "its linearization point) and a heading column (heading=COLUMN): "
                             "the repaired trace carries the car's headings")
        self.steer = None if steer is None else float(steer)
        self.reverse = bool(reverse)
        self.exact = bool(exact)
        self._around: tuple[np.ndarray, np.ndarray] | None = None   # (θ̄, v̄): None, recorded
        self._trust, self._floor = 1.0, 0.0

    def headings(self, original: Mapping[str, np.ndarray], length: int) -> np.ndarray:
        """The fixed θ_t, t = 0 .. length-2."""
        limit = self.w * self.dt
        if self.heading is not None and self.heading in original:
            th = np.asarray(original[self.heading], dtype=float)[: length]
            turn = np.abs(_wrap(np.diff(th)))
            bad = np.flatnonzero(turn > limit + 1e-9)
            if bad.size:
                raise EncodingError(f"heading {self.heading!r} turns by {turn[bad[0]]:.4g} rad "
                                    f"at step {bad[0]}, more than w·dt = {limit:.4g}", None,
                                    "raise w" if self.exact else
                                    "raise w, or drop the heading column to estimate it")
            return th[:-1]
        if self.heading is not None and self.heading != "heading":
            raise EncodingError(f"the trace has no heading column {self.heading!r}")
        x, y = (np.asarray(original[s], dtype=float)[: length] for s in self.signals)
        dx, dy = np.diff(x), np.diff(y)
        raw = np.arctan2(dy, dx)
        moving = np.hypot(dx, dy) > 1e-12
        th = np.zeros(max(length - 1, 0))
        prev = raw[moving][0] if moving.any() else 0.0
        for t in range(th.size):        # a sequential clamp: each heading depends on the last
            target = raw[t] if moving[t] else prev
            prev = prev + float(np.clip(_wrap(target - prev), -limit, limit)) if t else target
            th[t] = prev
        return th

    def constrain(self, m: Model, states: Mapping[str, np.ndarray],
                  original: Mapping[str, np.ndarray], length: int, free_start: bool) -> None:
        xs, ys = _columns(self.signals, states, length, "the dubins model")
        if self.exact and self.heading not in original:
            raise EncodingError(f"dubins exact=true reads and writes the heading column "
                                f"{self.heading!r}, which the trace lacks", None,
                                "add the recorded heading (radians) as a column, or repair "
                                "without exact=true")
        if not free_start:
            _fix_start(m, [xs, ys], self.signals, original, "dubins")
        if length < 2:
            return
        th = self.headings(original, length)
        k = length - 1
        sp = m.add_vars(k, -self.v if self.reverse else 0.0, self.v, name="dubins_speed")
        t = np.arange(k)
        if self.steer is None:
            for s, coef in ((xs, np.cos(th)), (ys, np.sin(th))):
                m.add_rows(np.r_[t, t, t], np.r_[s[1:], s[:-1], sp],
                           np.r_[np.ones(k), -np.ones(k), -coef * self.dt], np.zeros(k),
                           np.zeros(k), name="dubins_step")
            return
        th, vbar = self.linearization(original, length, th)
        lo, hi = th - self.steer * self._trust, th + self.steer * self._trust
        if self._around is not None:    # the first heading stays within δ of the recorded
            first = float(np.unwrap(self.headings(original, length))[0]) if k else 0.0
            first += 2 * np.pi * round((th[0] - first) / (2 * np.pi))
            lo[0], hi[0] = max(lo[0], first - self.steer), min(hi[0], first + self.steer)
            if lo[0] > hi[0]:
                lo[0] = hi[0] = first
        hd = m.add_vars(k, lo, hi, name="dubins_heading")
        if self._around is not None and self._trust < 1.0:   # the speeds' trust region too
            span = self._trust * self.v
            m.set_bounds(sp, np.maximum(vbar - span, -self.v if self.reverse else 0.0),
                         np.minimum(vbar + span, self.v))
        # x_{t+1} - x_t - dt cos θ̄ v_t + dt v̄ sin θ̄ θ_t = dt v̄ sin θ̄ θ̄  (y: sin, -cos)
        for s, c, d in ((xs, np.cos(th), np.sin(th)), (ys, np.sin(th), -np.cos(th))):
            rhs = self.dt * vbar * d * th
            m.add_rows(np.r_[t, t, t, t], np.r_[s[1:], s[:-1], sp, hd],
                       np.r_[np.ones(k), -np.ones(k), -c * self.dt, self.dt * vbar * d],
                       rhs, rhs, name="dubins_step")
        if k > 1:
            r = np.arange(k - 1)
            turn = self.w * self.dt
            m.add_rows(np.r_[r, r], np.r_[hd[1:], hd[:-1]],
                       np.r_[np.ones(k - 1), -np.ones(k - 1)], np.full(k - 1, -turn),
                       np.full(k - 1, turn), name="dubins_turn")


    def linearization(self, original: Mapping[str, np.ndarray], length: int,
                      th: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(θ̄_t, v̄_t), t = 0 .. length-2, the point each step is expanded around: the
        recording's (unwrapped headings; speed, signed along θ̄ with ``reverse``), or the one
        :meth:`around` set."""
        if self._around is not None:
            th, vbar = self._around[0].copy(), self._around[1].copy()
        else:
            th = np.unwrap(self.headings(original, length) if th is None else th)
            x0, y0 = (np.asarray(original[s], dtype=float)[: length] for s in self.signals)
            if self.reverse:            # the signed speed along the fixed heading
                along = np.diff(x0) * np.cos(th) + np.diff(y0) * np.sin(th)
                vbar = np.clip(along / self.dt, -self.v, self.v)
            else:
                vbar = np.minimum(np.hypot(np.diff(x0), np.diff(y0)) / self.dt, self.v)
        if self._floor > 0:             # a standing car's expansion cannot turn it
            floor = self._floor * self.v
            vbar = np.where(np.abs(vbar) < floor, np.where(vbar < 0, -floor, floor), vbar)
        return th, vbar

    def project(self, found: Mapping[str, np.ndarray],
                original: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        """``exact``: the rollout of the controls of an LP solution's positions ``found``.

        The steps of the linearization (:meth:`linearization`) give each step's speed
        ``v_t = (Δx cos θ̄ + Δy sin θ̄)/dt`` and heading ``θ_t = θ̄ + (−Δx sin θ̄ + Δy cos θ̄)/(v̄ dt)``
        (θ̄ where v̄ = 0: there the step's sideways part is 0 and θ_t is not seen); they are
        clamped to the bounds (the LP met them up to its tolerance), the turn rate enforced in
        order, and rolled out from ``found``'s first sample.  The columns: the positions and
        the heading column (the last sample keeps the last step's heading).  Without
        ``exact`` the found columns are returned as they are."""
        if not self.exact:
            return dict(found)
        xs, ys = (np.asarray(found[s], dtype=float) for s in self.signals)
        n = xs.size
        if n < 2:
            return dict(found)
        th_bar, v_bar = self.linearization(original, n)
        c, s_ = np.cos(th_bar), np.sin(th_bar)
        dx, dy = np.diff(xs), np.diff(ys)
        v = np.clip((dx * c + dy * s_) / self.dt, -self.v if self.reverse else 0.0, self.v)
        lateral = (-dx * s_ + dy * c) / self.dt
        moving = np.abs(v_bar) > 1e-12
        th = th_bar + np.divide(lateral, v_bar, out=np.zeros_like(lateral), where=moving)
        th = np.clip(th, th_bar - self.steer, th_bar + self.steer)
        rx, ry, th = _track(xs, ys, th, self.v, -self.v if self.reverse else 0.0,
                            self.w * self.dt, self.dt)
        out = dict(found, **{self.signals[0]: rx, self.signals[1]: ry})
        out[self.heading] = _wrap(np.r_[th, th[-1]])
        return out

    def around(self, point: Mapping[str, np.ndarray] | None, trust: float = 1.0,
               floor: float | None = None) -> "Dubins":
        """This model linearized around ``point``, a rollout of it (:meth:`project`: its
        positions and heading column; None: where it is now), for the next round of
        sequential convexification: each heading within ``trust``·δ of the point's, with
        ``trust`` < 1 each speed within ``trust``·v of its, and each step expanded around a
        speed of at least ``floor``·v (None: as before)."""
        new = Dubins.__new__(Dubins)
        new.__dict__.update(self.__dict__)
        if point is not None:
            length = np.asarray(point[self.signals[0]]).size
            th = np.unwrap(np.asarray(point[self.heading], dtype=float)[: length])[:-1]
            x0, y0 = (np.asarray(point[s], dtype=float)[: length] for s in self.signals)
            along = (np.diff(x0) * np.cos(th) + np.diff(y0) * np.sin(th)) / self.dt
            new._around = (th, np.clip(along, -self.v if self.reverse else 0.0, self.v))
        new._trust = float(trust)
        if floor is not None:
            new._floor = float(floor)
        return new


EXPANSION_SPEED = 0.25
"""``exact``: the least speed (× v) a step is expanded around once the rounds stalled
(:mod:`tbtc.milp.convexify`).  At speed 0 the first-order step has no sideways term, so an
LP linearized at a standing car could never turn it; the rollout (:meth:`Dubins.project`),
not the expansion, is what repair verifies.  Not from the first round: on the Racecar demos
it cost more repairs than it gained there (benchmarks/README.md, "exact")."""


def _track(xs: np.ndarray, ys: np.ndarray, th: np.ndarray, vmax: float, vmin: float,
           turn: float, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The car's rollout that follows the positions (xs, ys) of an LP solution whose
    headings were ``th``: step by step, the heading is ``th[t]`` moved by at most ``turn``
    from the last (the first kept), the speed the one within [vmin, vmax] that brings the
    car closest to the next LP position along it.  Each step's error is the linearization's
    at that step; it does not add up along the trace as an open-loop rollout's would."""
    n = xs.size
    rx, ry, hd = np.empty(n), np.empty(n), np.empty(n - 1)
    rx[0], ry[0] = xs[0], ys[0]
    cos, sin, lo, hi = math.cos, math.sin, vmin * dt, vmax * dt
    prev = float(th[0])
    for t in range(n - 1):
        a = float(th[t]) if t == 0 else prev + min(max(float(th[t]) - prev, -turn), turn)
        c, s = cos(a), sin(a)
        step = min(max((float(xs[t + 1]) - rx[t]) * c + (float(ys[t + 1]) - ry[t]) * s, lo), hi)
        rx[t + 1], ry[t + 1] = rx[t] + step * c, ry[t] + step * s
        hd[t] = prev = a
    return rx, ry, hd


def _wrap(a: np.ndarray | float) -> np.ndarray:
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


class LTI:
    """``x_{t+1} = A x_t + B u_t`` with ``u_min <= u_t <= u_max``; x is the governed signals."""

    def __init__(self, A, B, u_lo, u_hi, signals: Sequence[str]) -> None:
        self.signals = tuple(signals)
        n = len(self.signals)
        try:
            self.A = np.atleast_2d(np.asarray(A, dtype=float))
            self.B = np.asarray(B, dtype=float)
            if self.B.ndim == 1:
                self.B = self.B.reshape(n, -1) if n and self.B.size % n == 0 else \
                    self.B.reshape(1, -1)
            self.u_lo = np.atleast_1d(np.asarray(u_lo, dtype=float))
            self.u_hi = np.atleast_1d(np.asarray(u_hi, dtype=float))
        except (TypeError, ValueError) as e:      # ragged or not numbers
            raise ModelError(f"LTI model: {e}", None, LTI_FORM) from None
        k = self.B.shape[1] if self.B.ndim == 2 else -1
        problems = []
        if n == 0:
            problems.append("no signals")
        if self.A.shape != (n, n):
            problems.append(f"A is {_shape(self.A)}, expected {n}×{n} for {n} signals")
        if self.B.ndim != 2 or self.B.shape[0] != n:
            problems.append(f"B is {_shape(self.B)}, expected {n} rows")
        if self.u_lo.shape != (k,) or self.u_hi.shape != (k,):
            problems.append(f"u_min and u_max need {k} entries (B's columns), got "
                            f"{self.u_lo.size} and {self.u_hi.size}")
        elif np.any(self.u_lo > self.u_hi):
            problems.append("u_min exceeds u_max")
        for name, arr in (("A", self.A), ("B", self.B), ("u_min", self.u_lo),
                          ("u_max", self.u_hi)):
            if not np.isfinite(arr).all():     # NaN makes HiGHS run past its time limit
                problems.append(f"{name} has entries that are not finite numbers")
        if problems:
            raise ModelError("LTI model: " + "; ".join(problems), None, LTI_FORM)

    @classmethod
    def from_file(cls, path: str | Path) -> "LTI":
        """Read JSON ``{"signals", "A", "B", "u_min", "u_max"}`` or an .npz with those keys
        (:func:`tbtc.milp.model_files.read_lti`: finite numbers, rectangular arrays)."""
        d = read_lti(path)
        return cls(d["A"], d["B"], d["u_min"], d["u_max"], d["signals"])

    def constrain(self, m: Model, states: Mapping[str, np.ndarray],
                  original: Mapping[str, np.ndarray], length: int, free_start: bool) -> None:
        cols = _columns(self.signals, states, length, "the LTI model")
        if not free_start:
            _fix_start(m, cols, self.signals, original, "lti")
        if length < 2:
            return
        k, (n, p) = length - 1, self.B.shape
        u = m.add_vars(k * p, np.tile(self.u_lo, k), np.tile(self.u_hi, k),
                       name="lti_input").reshape(k, p)
        x = np.stack(cols, axis=1)                                 # length × n indices
        rows, cc, vals = [], [], []
        # row (t, i): x_{t+1,i} − Σ_j A_ij x_{t,j} − Σ_l B_il u_{t,l} = 0
        for i in range(n):
            r = np.arange(k) * n + i
            rows += [r, np.repeat(r, n), np.repeat(r, p)]
            cc += [x[1:, i], x[:-1].ravel(), u.ravel()]
            vals += [np.ones(k), np.tile(-self.A[i], k), np.tile(-self.B[i], k)]
        m.add_rows(np.concatenate(rows), np.concatenate(cc), np.concatenate(vals),
                   np.zeros(k * n), np.zeros(k * n), name="lti_step")


def _shape(a: np.ndarray) -> str:
    return "×".join(map(str, a.shape)) or "a scalar"
