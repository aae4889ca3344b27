"""``tbtc compile --target mps|lp``: the encoding of a spec over N steps, for any solver.

The written model is the robustness-maximising synthesis problem: maximise r subject
to r ≤ ρ(T, [0, N−1]) and the dynamics, with a free initial state (there is no
trace to start from).  Solve it with any MILP solver; the state variables are
named after the signals (``x_0`` … ``x_{N−1}``), the robustness variable after its block.
"""
from __future__ import annotations

from pathlib import Path

from tbtc import ir
from tbtc.errors import UsageError
from tbtc.milp.dynamics import Dynamics
from tbtc.milp.encode import encode
from tbtc.milp.export import write_model

__all__ = ["compile_model"]


def compile_model(spec: ir.Spec, tree: str | None, dynamics: Dynamics, length: int,
                  output: str | Path, target: str) -> Path:
    """Encode ``spec``'s tree over ``length`` steps under the dynamics and write it."""
    if length < 1:
        raise UsageError(f"length must be a whole number >= 1, not {length!r}")
    node = spec.tree(tree)
    enc = encode(node, spec.signals, length, maximize=True)
    unknown = [s for s in dynamics.signals if s not in enc.states]
    if unknown:
        raise UsageError(f"the dynamics governs {', '.join(map(repr, unknown))}, which the "
                         "tree does not use or the spec does not declare")
    states = {s: enc.states[s] for s in dynamics.signals}
    try:
        dynamics.constrain(enc.model, states, {}, length, True)
    except KeyError as err:
        raise UsageError(f"this dynamics model needs a recorded trace (column {err} is "
                         "missing), so it cannot be compiled without one") from None
    return write_model(enc.model, output, target)
