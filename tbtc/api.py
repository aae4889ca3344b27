"""The Python API (LANGUAGE.md §9): load specs, evaluate traces.

This is the facade: it imports the front end and every backend, and :class:`Spec` is the
checked IR (:class:`tbtc.ir.Spec`, plain data) with the backends as methods.

>>> import tbtc
>>> spec = tbtc.loads("signal x : real\\ntbt main = F x > 2")
>>> spec.robustness({"x": [0.0, 1.0, 3.5]})
1.5
"""
from __future__ import annotations

import dataclasses
from os import PathLike
from pathlib import Path
from typing import Any, Iterable, Mapping

from tbtc import ir
from tbtc.check import check_file, check_text
from tbtc.codegen.json_ir import spec_from_json
from tbtc.errors import TraceError
from tbtc.eval import offline
from tbtc.milp import repair as milp_repair
from tbtc.model_syntax import parse_model
from tbtc.online import make_monitor
from tbtc.trace import Trace, load_trace, validate
from tbtc.trace_data import check_period

__all__ = ["Spec", "as_spec", "load", "loads", "loads_json", "as_trace", "robustness",
           "robustness_signal", "evaluate", "monitor", "repair"]

TraceLike = Any  # a Mapping name -> 1-D array, a tbtc.Trace, or a path


class Spec(ir.Spec):
    """A checked specification: its signals, its named trees, and what can be done with them.

    Construct one with :func:`tbtc.load` or :func:`tbtc.loads`; the methods are the
    functions of this module (:func:`robustness`, :func:`evaluate`, :func:`monitor`,
    :func:`repair`) with the spec as their first argument.

    >>> import tbtc
    >>> spec = tbtc.loads("signal x : real\\ntbt main = F x > 1")
    >>> spec.robustness({"x": [0.0, 3.0]}), spec.monitor().update({"x": 3.0})
    (2.0, 2.0)
    """

    __slots__ = ()

    def robustness(self, trace: TraceLike, tree: str | None = None) -> float:
        """ρ of the tree on the whole trace [0, n-1] (LANGUAGE.md §6)."""
        return robustness(self, trace, tree)

    def robustness_signal(self, trace: TraceLike, tree: str | None = None):
        """ρ at every position i: the tree on the suffix [i, n-1] (LANGUAGE.md §11)."""
        return robustness_signal(self, trace, tree)

    def evaluate(self, trace: TraceLike, tree: str | None = None, segments: bool = True):
        """Robustness, satisfaction and (optionally) the witness segmentation."""
        return evaluate(self, trace, tree, segments)

    def monitor(self, tree: str | None = None, batch: int | None = None,
                allow_out_of_bounds: bool = False, **options):
        """An online monitor whose value after each sample is ρ of the prefix (LANGUAGE.md §6)."""
        return monitor(self, tree, batch, allow_out_of_bounds, **options)

    def repair(self, trace: TraceLike, model=None, tree: str | None = None, **options):
        """The closest trace under ``model`` that satisfies the tree (:func:`repair`)."""
        return repair(self, trace, model, tree, **options)


def as_spec(spec: ir.Spec) -> Spec:
    """``spec`` with the methods of :class:`Spec` (the same object when it has them)."""
    if isinstance(spec, Spec):
        return spec
    return Spec(**{f.name: getattr(spec, f.name) for f in dataclasses.fields(ir.Spec)})


def load(path: str | PathLike, params: Mapping[str, float] | None = None,
         include: Iterable[str | PathLike] = ()) -> Spec:
    """Parse and check a .tbt file (and its imports); ``params`` overrides ``param``s by name.

    Imports are read only inside the file's folder and the ``include`` folders
    (the environment's ``TBT_PATH`` is the command line's, not read here).
    """
    return as_spec(check_file(path, params, include))


def loads(text: str, params: Mapping[str, float] | None = None,
          file: str = "<string>", include: Iterable[str | PathLike] = ()) -> Spec:
    """Parse and check .tbt text; imports are relative to, and confined to, the current
    folder and the ``include`` folders."""
    if not isinstance(text, str):
        raise TypeError(f"tbtc.loads takes the spec's text as a str, not "
                        f"{type(text).__name__} (decode bytes as UTF-8 first)")
    return as_spec(check_text(text, file, params, None, include))


def loads_json(text: str) -> Spec:
    """The spec of a JSON IR document (``tbtc compile --target json``,
    :func:`tbtc.codegen.generate_json`), with its methods: equal to the spec written.

    >>> import tbtc
    >>> from tbtc.codegen import generate_json
    >>> spec = tbtc.loads("signal x : real\\ntbt main = F x > 2")
    >>> back = tbtc.loads_json(generate_json(spec))
    >>> back == spec, back.robustness({"x": [0.0, 3.5]})
    (True, 1.5)
    """
    if not isinstance(text, (str, bytes, bytearray)):
        raise TypeError(f"tbtc.loads_json takes a JSON document, not {type(text).__name__}")
    return as_spec(spec_from_json(text))


def as_trace(spec: ir.Spec, trace: TraceLike, allow_out_of_bounds: bool = False) -> Trace:
    """A validated :class:`tbtc.trace.Trace` for the spec's signals (and, when the spec has
    a period, its ``t``/``time`` column stepping by it: LANGUAGE.md §11)."""
    out = _as_trace(spec, trace, allow_out_of_bounds)
    period = dict(spec.params).get("period")
    if period is not None:
        check_period(out, period)
    return out


def _as_trace(spec: ir.Spec, trace: TraceLike, allow_out_of_bounds: bool) -> Trace:
    if isinstance(trace, (str, PathLike)):
        return load_trace(Path(trace), spec.signals, allow_out_of_bounds=allow_out_of_bounds)
    if isinstance(trace, Trace):
        return validate(dict(trace), spec.signals, trace.source, allow_out_of_bounds)
    if isinstance(trace, Mapping):
        return validate(trace, spec.signals, None, allow_out_of_bounds)
    raise TraceError(f"a trace must be a mapping of signal names to arrays, a tbtc.Trace or a "
                     f"path, not {type(trace).__name__}")


def robustness(spec: ir.Spec, trace: TraceLike, tree: str | None = None) -> float:
    """ρ of the chosen tree on the whole trace [0, n-1] (LANGUAGE.md §6)."""
    t = as_trace(spec, trace)
    return float(offline.robustness(spec.tree(tree), t, t.length))


def robustness_signal(spec: ir.Spec, trace: TraceLike, tree: str | None = None):
    """The robustness signal (LANGUAGE.md §11): a float array whose entry i is the tree's
    value on the suffix [i, n-1], or for a tree that is one formula leaf ρ(φ, σ, i).

    >>> import tbtc
    >>> spec = tbtc.loads("signal x : real\\ntbt main = x > 0 and O[0, 1] x > 2")
    >>> spec.robustness_signal({"x": [3.0, 1.0, -1.0]}).tolist()
    [1.0, 1.0, -1.0]
    """
    t = as_trace(spec, trace)
    return offline.robustness_signal(spec.tree(tree), t, t.length)


def evaluate(spec: ir.Spec, trace: TraceLike, tree: str | None = None, segments: bool = True,
             alternatives: int = 0):
    """Robustness, satisfaction and the witness segmentation of the chosen tree."""
    t = as_trace(spec, trace)
    return offline.evaluate(spec.tree(tree), t, t.length, segments=segments,
                            alternatives=alternatives)


def monitor(spec: ir.Spec, tree: str | None = None, batch: int | None = None,
            allow_out_of_bounds: bool = False, **options):
    """An online monitor: after each ``update(sample)`` its value is ρ of the prefix so far.

    ``batch=N`` gives one monitor of N independent streams (arrays of shape (N, signals)).
    Samples follow the rules of trace files (LANGUAGE.md §7); a value outside the declared
    bounds is an error unless ``allow_out_of_bounds``.  Past-time operators (LANGUAGE.md §11)
    are monitored anywhere in the tree (a leaf that may start later has a history per start,
    :mod:`tbtc.online.clipped`).
    ``options`` of a one-stream monitor: ``on_gap="error"|"hold"`` (timestamps,
    ``update(sample, t=...)``) and ``keep_samples`` (:class:`tbtc.online.Monitor`).
    """
    return make_monitor(spec, tree, batch, allow_out_of_bounds, **options)


def repair(spec: ir.Spec, trace: TraceLike, model=None, tree: str | None = None, **options):
    """The closest trace under ``model`` that satisfies the tree with ρ ≥ margin.

    ``model`` is a :mod:`tbtc.models` instance or its CLI form (``"grid:MAP"``,
    ``"dubins:v=1,w=1.5,dt=0.1"``, ...; files relative to the current folder); the
    options are those of :func:`tbtc.milp.repair.repair` (``method="auto"``,
    ``metric="l1"``, ``solver``, ``time_limit``, ``margin``, ``free_start``).

    >>> import tbtc
    >>> spec = tbtc.loads("signal x : real in [0, 10]\\ntbt main = F[0, 2] x >= 5")
    >>> res = spec.repair({"x": [1.0, 2.0, 4.0]}, margin=0.5)
    >>> res.describe(), round(res.cost, 4)
    ('repaired (optimal)', 1.5)
    """
    if isinstance(model, str):
        model = parse_model(model)
    return milp_repair.repair(spec, as_trace(spec, trace), model, tree=tree, **options)
