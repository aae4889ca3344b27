"""Windowed landmark repair: only the samples around the violations are variables.

The violations of a recorded demo are local (a pass through a hazard, a goal missed by a
bit), but the landmark LP (:mod:`tbtc.milp.convexify`) has variables and dynamics rows for
every sample.  :func:`windowed` solves it on *windows* instead: the samples where one of the
landmark's atoms is below the level at the recording, each padded by ``pad`` samples on
both sides, overlapping windows merged.  Inside a window the samples are variables under the
dynamics; a window's first sample (unless it starts the trace and the start is free) and its
last :data:`EDGE` samples (unless it ends the trace) are pinned to the recording, so the steps
into and out of the window are dynamics rows between a variable and a recorded sample;
samples outside every window are the recording, not variables.  The windows do not interact
(the atoms are per sample, the distance is a sum over samples, the dynamics only link
neighbours), so they are one program over their samples concatenated, the dynamics rows on
each window apart (:class:`_Pieces`), solved by the same convexification; its trace is spliced
into the recording.

What the product promises for the result is what the full repair promises:

* the spliced trace reaches ρ ≥ margin per the offline evaluator, on the whole trace;
* it follows the dynamics at every step, as the repair's rows have it: checked on the whole
  trace by :func:`follows` (a feasibility LP, the governed samples fixed and the model's own
  variables free — Dubins' speeds and headings —, or for the integrator and the
  steered Dubins car the same read off each step without a solver).  A recording that does
  not follow the model is not windowed at all (the full repair changes those steps too, so
  a window would have to cover them): it goes to the full program.

When a window's program fails, or the splice does not verify or follow the model, the pad
doubles, while the windows' samples over the rounds stay within :data:`WORK` of the trace's;
then :func:`windowed` returns None and the caller solves the full program (the method before
windows).  A windowed repair
is an upper bound on the full landmark's cost: its feasible set is the full one's with
samples fixed (at the same linearization).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tbtc.milp.convexify import _needs, convexified
from tbtc.milp.dynamics import Dubins, SingleIntegrator
from tbtc.milp.encode import solve_exact
from tbtc.milp.model import Model
from tbtc.milp.problem import Declined, Outcome, RepairProblem, Status
from tbtc.trace import Trace

__all__ = ["windowed", "windows", "follows", "PAD", "EDGE"]

PAD = 16
"""The least samples added on each side of a violating sample in the first round (more
for a larger shortfall, :func:`_reach`; doubled per round)."""
EDGE = 1
"""Samples at a window's inner end pinned to the recording (1: its last; more would ask the
recording to follow the model between pinned samples, which :func:`follows` checks anyway)."""
ROUNDS = 1
"""Linearizations per window: an LP at the windows that is infeasible mostly says they are
too short (their pinned ends hold the path), so the windows widen rather than go elastic
(the full program, last, has every round of :data:`tbtc.milp.convexify.ROUNDS`)."""
WORK = 0.5
"""The windows' samples, summed over the rounds tried, stay within this fraction of the
trace's; a round that would pass it gives way to the full program (a failed round costs
its LP, so windows never cost more than about half a full program)."""
TOL = 1e-6
"""Feasibility tolerance of :func:`follows` (a solver's rows hold to about 1e-7)."""


@dataclass
class _Window(RepairProblem):
    """The windows' sub-problem: its trace is their samples (``index`` in the trace), its
    model :class:`_Pieces`; it is verified by the windows' atoms (the whole trace is
    verified, by the offline evaluator, once their trace is spliced in)."""

    atoms: dict | None = None
    index: np.ndarray | None = None

    def verified(self, out: Trace) -> bool:
        need = _needs(self.atoms, {k: out[k] for k in out.names}, self.margin, all_of=True)
        return all(not (g > 0).any() for g in need.values())


def windows(bad: np.ndarray, pad, n: int) -> list[tuple[int, int]]:
    """The merged intervals [a, b] (inclusive) of ``bad`` samples ± ``pad`` (one number, or
    one per bad sample), within [0, n)."""
    bad = np.asarray(bad, dtype=np.int64)
    pads = np.broadcast_to(np.asarray(pad, dtype=np.int64), bad.shape)
    order = np.argsort(bad, kind="stable")
    out: list[list[int]] = []
    for t, r in zip(bad[order].tolist(), pads[order].tolist()):
        a, b = max(t - r, 0), min(t + r, n - 1)
        if out and a <= out[-1][1] + 1:
            out[-1][1] = max(out[-1][1], b)
        else:
            out.append([a, b])
    return [(a, b) for a, b in out]


def _reach(p: RepairProblem, bad: np.ndarray, gap: np.ndarray) -> np.ndarray:
    """The first pad of each bad sample: at least :data:`PAD`, and the samples the recording
    takes to travel the sample's shortfall (ρ of a distance atom is a length), so that a
    window is long enough to move the path that far at the recording's pace."""
    rec = np.stack([np.asarray(p.trace[s], dtype=float) for s in p.governed])
    step = float(np.median(np.abs(np.diff(rec, axis=1)).max(axis=0))) if rec.shape[1] > 1 else 0
    if not step > 0 or not np.isfinite(gap).all():
        return np.full(bad.shape, PAD)
    return np.maximum(PAD, np.ceil(gap / step)).astype(np.int64)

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
    parts = getattr(model, "models", None)      # a tbtc.models.Product (read, not imported:
    if isinstance(parts, tuple):                # the facade sits above the backends)
        found = [_follows(m, cols, original) for m in parts]
        return None if None in found else all(found)
    if isinstance(model, SingleIntegrator):
        step = model.v * model.dt * (1 + TOL) + TOL
        return all(np.abs(np.diff(np.asarray(cols[s], float))).max(initial=0.0) <= step
                   for s in model.signals)
    if not isinstance(model, Dubins):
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
    if model.steer is None:            # the headings are data: each step along its own
        return not (np.abs(lateral) > TOL).any()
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


class _Pieces:
    """The model on a concatenation of windows: its rows on each piece separately (no step
    joins two pieces), every piece's first sample the recording (unless it starts the trace
    and the start is free) and its last :data:`EDGE` samples too (unless it ends the trace)."""

    def __init__(self, model, spans: list[tuple[int, int]], n: int, free_start: bool) -> None:
        self.model, self.spans, self.n, self.free = model, spans, n, free_start
        self.signals = tuple(model.signals)

    def constrain(self, m: Model, states, original, length: int, free_start: bool) -> None:
        at = 0
        for a, b in self.spans:
            k = b - a + 1
            piece = slice(at, at + k)
            sub = {s: np.asarray(states[s])[piece] for s in self.signals}
            rec = {c: np.asarray(v)[piece] for c, v in original.items()}
            self.model.constrain(m, sub, rec, k, a == 0 and self.free)
            if b < self.n - 1:
                for s in self.signals:
                    m.fix(sub[s][-EDGE:], np.asarray(rec[s], dtype=float)[-EDGE:])
            at += k


def _pieces(p: RepairProblem, atoms: dict, spans: list[tuple[int, int]]) -> _Window:
    """The windows as one problem: their samples concatenated, the atoms' samples renumbered."""
    index = np.concatenate([np.arange(a, b + 1) for a, b in spans])
    where = np.full(p.trace.length, -1)
    where[index] = np.arange(index.size)
    sub = {}
    for k, (phi, rho, smp) in atoms.items():
        at = where[np.asarray(smp)]
        at = at[at >= 0]
        if at.size:
            sub[k] = (phi, rho, at)
    tr = p.trace
    cut = Trace({k: np.asarray(tr[k])[index] for k in tr.names}, index.size, tr.source)
    free = p.free_start and spans[0][0] == 0
    w = _Window(p.node, p.signals, cut, p.governed, _Pieces(p.model, spans, tr.length, free),
                p.metric, p.solver, p.margin, True, p.sides, p.alternatives, p.deadline,
                p.started, atoms=sub)
    w.index = index
    return w


def windowed(p: RepairProblem, atoms: dict) -> Outcome | None:
    """The landmark of ``atoms`` repaired on windows round its violations (see the module):
    REPAIRED with a verified trace that follows the model, TIME_LIMIT at the deadline, None
    when the windows grew to about the trace (or the recording breaks the model, or nothing
    is violated, or there is no model): solve the full program."""
    n = p.trace.length
    cols = p.columns
    gaps = _needs(atoms, cols, p.level, all_of=True)
    bad = np.concatenate([np.asarray(atoms[k][2])[g > 0] for k, g in gaps.items()]) \
        if gaps else np.empty(0, dtype=np.int64)
    gap = np.concatenate([g[g > 0] for g in gaps.values()]) if gaps else np.empty(0)
    if p.model is None or bad.size == 0 or n < 4 * (PAD + EDGE):
        return None
    if not follows(p, cols):
        return None
    pad, rounds, spent = _reach(p, bad, gap), 0, 0
    while True:
        spans = windows(bad, pad, n)
        size = sum(b - a + 1 for a, b in spans)
        spent += size
        if spent > WORK * n:
            return None                  # about the trace, or enough tried: the full program
        rounds += 1
        w = _pieces(p, atoms, spans)
        try:
            out = convexified(w, w.atoms, rounds=ROUNDS, flips=0, refute=False)
        except Declined:                # the program solved but its trace did not verify
            out = Outcome(Status.INFEASIBLE)
        stats = dict(out.stats, windows=len(spans), window_samples=size,
                     window_rounds=rounds, window_pad=int(pad.max()))
        if out.status is Status.TIME_LIMIT or p.expired():
            return Outcome(Status.TIME_LIMIT, stats=stats, tried=1, message=(
                "no landmark verified within the time limit (1 tried, windowed)"))
        if out.status is Status.REPAIRED:
            base = {s: np.array(cols[s], dtype=float) for s in p.governed}
            for s in p.governed:
                base[s][w.index] = np.asarray(out.trace[s], dtype=float)
            full = p.with_columns(base)
            if p.verified(full) and follows(p, base):
                return Outcome(Status.REPAIRED, full, stats, tried=1)
        pad *= 2
