"""Windowed landmark repair: only the samples around the violations are variables.

The violations of a recorded demo are local (a pass through a hazard, a goal missed by a
bit), but the landmark LP (:mod:`tbtc.milp.convexify`) has variables and dynamics rows for
every sample.  :func:`windowed` solves it on *windows* instead: the samples where one of the
landmark's atoms is below the level at the recording, each padded by ``pad`` samples on
both sides, overlapping windows merged.  Inside a window the samples are variables under the
dynamics; the first and last :data:`EDGE` samples of a window (or just its first sample at
the trace's start, unless ``free_start``) are pinned to the recording, so the steps into and
out of the window are dynamics rows between a variable and a recorded sample; samples outside
every window are the recording, not variables.  Windows are independent programs (the atoms
are per sample, the distance is a sum over samples, the dynamics only link neighbours), so
each is solved on its own, by the same convexification, and their traces are spliced in.

What the product promises for the result is what the full repair promises:

* the spliced trace reaches ρ ≥ margin per the offline evaluator, on the whole trace;
* it follows the dynamics at every step: checked on the whole trace by a feasibility LP
  (the governed samples fixed, the model's own variables free — Dubins' speeds and headings),
  :func:`follows`.  A recording that does not follow the model is not windowed at all (the
  full repair changes those steps too, so a window would have to cover them): it goes to the
  full program.

When a window's program fails, or the splice does not verify or follow the model, the pad
doubles, until the windows cover the trace; then :func:`windowed` returns None and the caller
solves the full program (the method before windows).  A windowed repair is an upper bound on
the full landmark's cost: its feasible set is the full one's with samples fixed.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tbtc.milp.convexify import _needs, convexified
from tbtc.milp.dynamics import Dubins, SingleIntegrator
from tbtc.milp.encode import solve_exact
from tbtc.milp.model import Model
from tbtc.milp.problem import Declined, Outcome, RepairProblem, Status
from tbtc.models import Product
from tbtc.trace import Trace

__all__ = ["windowed", "windows", "follows", "PAD", "EDGE"]

PAD = 16
"""Samples added on each side of a violating stretch in the first round (doubled per round)."""
EDGE = 1
"""Samples at each inner end of a window pinned to the recording (ties the model's own
variables, such as a steered heading, to the recording across the boundary)."""
TOL = 1e-6
"""Feasibility tolerance of :func:`follows` (a solver's rows hold to about 1e-7)."""


@dataclass
class _Window(RepairProblem):
    """The sub-problem of one window: its trace is the window's slice; ``pin`` samples at
    its head and tail are the recording; it is verified by the window's atoms (the whole
    trace is verified once every window is in)."""

    pin: tuple[int, int] = (0, 0)
    atoms: dict | None = None

    def verified(self, out: Trace) -> bool:
        need = _needs(self.atoms, {k: out[k] for k in out.names}, self.margin, all_of=True)
        return all(not (g > 0).any() for g in need.values())

    def pinned(self) -> tuple[int, int]:
        return self.pin


def windows(bad: np.ndarray, pad: int, n: int) -> list[tuple[int, int]]:
    """The merged intervals [a, b] (inclusive) of ``bad`` samples ± ``pad``, within [0, n)."""
    out: list[list[int]] = []
    for t in np.unique(bad):
        a, b = max(int(t) - pad, 0), min(int(t) + pad, n - 1)
        if out and a <= out[-1][1] + 1:
            out[-1][1] = max(out[-1][1], b)
        else:
            out.append([a, b])
    return [(a, b) for a, b in out]


def follows(p: RepairProblem, cols: dict) -> bool:
    """Whether the governed columns ``cols`` follow ``p.model`` (as the repair's rows have it,
    linearized around the recording) at every step: an LP with the samples fixed and only
    the model's own variables free (no model: always)."""
    if p.model is None or p.trace.length < 2:
        return True
    fast = _follows(p.model, cols, p.columns)
    if fast is not None:
        return fast
    m = Model("follows")
    n = p.trace.length
    states = {}
    for s in p.governed:
        v = np.asarray(cols[s], dtype=float)
        states[s] = m.add_vars(n, v, v, name=s)
    # the model as the repair sees it: linearized around the recording (Dubins' v̄, θ̄)
    p.model.constrain(m, states, p.columns, n, True)
    if m.num_rows == 0:
        return True
    sol = solve_exact(m, p.solver, time_limit=p.left())
    return sol.status.has_solution


def _follows(model, cols: dict, original: dict) -> bool | None:
    """:func:`follows` without a solver for the models whose steps can be read off (None:
    ask the LP).  Dubins with ``steer``: each step's speed and heading solve a 2×2 system;
    the turn-rate chain is checked by propagating the interval of reachable headings."""
    if isinstance(model, Product):
        found = [_follows(m, cols, original) for m in model.models]
        return None if None in found else all(found)
    if isinstance(model, SingleIntegrator):
        step = model.v * model.dt * (1 + TOL) + TOL
        return all(np.abs(np.diff(np.asarray(cols[s], float))).max(initial=0.0) <= step
                   for s in model.signals)
    if not isinstance(model, Dubins) or model.steer is None:
        return None
    n = len(np.asarray(cols[model.signals[0]]))
    th = np.unwrap(model.headings(original, n))
    x0, y0 = (np.asarray(original[s], dtype=float)[:n] for s in model.signals)
    c, s = np.cos(th), np.sin(th)
    if model.reverse:
        vbar = np.clip((np.diff(x0) * c + np.diff(y0) * s) / model.dt, -model.v, model.v)
    else:
        vbar = np.minimum(np.hypot(np.diff(x0), np.diff(y0)) / model.dt, model.v)
    dx, dy = (np.diff(np.asarray(cols[k], dtype=float)) for k in model.signals)
    v = (c * dx + s * dy) / model.dt
    lateral = (-s * dx + c * dy) / model.dt
    lo_v = -model.v if model.reverse else 0.0
    if (v < lo_v - TOL).any() or (v > model.v + TOL).any():
        return False
    moving = np.abs(vbar) > 1e-12
    if (~moving & (np.abs(lateral) > TOL)).any():
        return False
    with np.errstate(divide="ignore", invalid="ignore"):
        dth = np.where(moving, lateral / np.where(moving, vbar, 1.0), 0.0)
    slack = TOL / np.maximum(np.abs(vbar), TOL)
    lo = np.maximum(np.where(moving, th + dth - slack, -np.inf), th - model.steer - TOL)
    hi = np.minimum(np.where(moving, th + dth + slack, np.inf), th + model.steer + TOL)
    if (lo > hi).any():
        return False
    turn = model.w * model.dt + TOL
    a, b = lo[0], hi[0]
    for t in range(1, lo.size):         # reachable headings at t, within the turn rate
        a, b = max(a - turn, lo[t]), min(b + turn, hi[t])
        if a > b:
            return False
    return True


def _atoms_in(atoms: dict, a: int, b: int) -> dict:
    out = {}
    for k, (phi, rho, s) in atoms.items():
        s = np.asarray(s)
        inside = s[(s >= a) & (s <= b)] - a
        if inside.size:
            out[k] = (phi, rho, inside)
    return out


def _window(p: RepairProblem, atoms: dict, a: int, b: int, base: dict) -> Outcome:
    """Repair samples a..b of ``base`` (the rest fixed) with the window's atoms."""
    n = p.trace.length
    tr = p.trace
    sliced = Trace({k: (np.asarray(base[k]) if k in base else np.asarray(tr[k]))[a:b + 1]
                    for k in tr.names}, b - a + 1, tr.source)
    head = 0 if (a == 0 and p.free_start) else (1 if a == 0 else EDGE)
    tail = 0 if b == n - 1 else EDGE
    sub = _atoms_in(atoms, a, b)
    w = _Window(p.node, p.signals, sliced, p.governed, p.model, p.metric, p.solver, p.margin,
                a == 0 and p.free_start, p.sides, p.alternatives, p.deadline, p.started,
                pin=(head, tail), atoms=sub)
    if not sub:
        return Outcome(Status.REPAIRED, sliced, {}, tried=0)
    return convexified(w, sub)


def windowed(p: RepairProblem, atoms: dict) -> Outcome | None:
    """The landmark of ``atoms`` repaired on windows round its violations (see the module):
    REPAIRED with a verified trace that follows the model, TIME_LIMIT at the deadline, None
    when the windows grew to the whole trace (or the recording breaks the model, or nothing
    is violated): solve the full program."""
    n = p.trace.length
    cols = p.columns
    gaps = _needs(atoms, cols, p.level, all_of=True)
    bad = np.concatenate([np.asarray(atoms[k][2])[g > 0] for k, g in gaps.items()]) \
        if gaps else np.empty(0, dtype=np.int64)
    if bad.size == 0 or n < 4 * (PAD + EDGE):
        return None
    if not follows(p, cols):
        return None
    pad, rounds, stats = PAD, 0, {}
    while True:
        spans = windows(bad, pad, n)
        if sum(b - a + 1 for a, b in spans) >= n // 2:
            return None                  # as large as the trace: the full program
        rounds += 1
        base = {s: np.array(cols[s], dtype=float) for s in p.governed}
        ok = True
        for a, b in spans:
            try:
                out = _window(p, atoms, a, b, base)
            except Declined:            # the window's program solved but did not verify
                ok = False
                break
            stats = dict(out.stats, windows=len(spans), window_samples=sum(
                b - a + 1 for a, b in spans), window_rounds=rounds, window_pad=pad)
            if out.status is Status.TIME_LIMIT or p.expired():
                return Outcome(Status.TIME_LIMIT, stats=stats, tried=1, message=(
                    "no landmark verified within the time limit (1 tried, windowed)"))
            if out.status is not Status.REPAIRED:
                ok = False
                break
            for s in p.governed:
                base[s][a:b + 1] = np.asarray(out.trace[s], dtype=float)
        if ok:
            full = p.with_columns(base)
            if p.verified(full) and follows(p, base):
                return Outcome(Status.REPAIRED, full, stats, tried=1)
        if p.expired():
            return Outcome(Status.TIME_LIMIT, stats=stats, tried=1, message=(
                "no landmark verified within the time limit (1 tried, windowed)"))
        pad *= 2
