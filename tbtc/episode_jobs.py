"""Per-episode jobs for :mod:`tbtc.engine`: evaluate or repair one episode's columns.

A job carries the spec as text (with the file name and folder its imports are read from)
and its options, so it can be sent to any worker; the checked spec and the model are built
once per worker process and kept under the job's key (a hash of everything that shapes
them), not once per episode.  Each call catches its episode's error and reports it in the
result, so one bad episode does not stop the others.

>>> job = EvalJob.from_text("signal x : real\\ntbt main = F x > 2")
>>> r = job(Episode(0, "e0", {"x": np.array([0.0, 3.0])}))
>>> r.status, r.robustness_before
('satisfied', 1.0)
"""
from __future__ import annotations

import hashlib
import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping

import numpy as np

from tbtc.api import as_spec, as_trace
from tbtc.check import check_text
from tbtc.engine import Episode, EpisodeResult
from tbtc.errors import RepairFailed, TraceError
from tbtc.eval.offline import robustness
from tbtc.milp.repair import repair
from tbtc.model_syntax import parse_model

__all__ = ["EvalJob", "RepairJob", "spec_hash"]

_COMPILED: dict[str, tuple] = {}


def spec_hash(text: str) -> str:
    """The SHA-256 of a spec's text (recorded with every repaired dataset)."""
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


@dataclass(frozen=True)
class EvalJob:
    """ρ of ``tree`` on each episode: status ``satisfied`` (ρ > 0), ``violated`` or
    ``failed``."""

    text: str
    file: str = "<string>"
    params: Mapping[str, float] = field(default_factory=dict)
    include: tuple[str, ...] = ()
    tree: str | None = None
    allow_out_of_bounds: bool = False

    @classmethod
    def from_text(cls, text: str, **kw) -> "EvalJob":
        return cls(text, **kw)

    @property
    def key(self) -> str:
        """What the compiled spec depends on (the cache key of a worker)."""
        return spec_hash(json.dumps([self.text, self.file, sorted(self.params.items()),
                                     self.include, self._extra()]))

    def _extra(self) -> object:
        return None

    def setup(self) -> tuple:
        """(checked spec, model or None), built once per process."""
        cached = _COMPILED.get(self.key)
        if cached is None:
            base = Path(self.file).parent if self.file != "<string>" else None
            spec = as_spec(check_text(self.text, self.file, dict(self.params), base,
                                      self.include))
            cached = _COMPILED[self.key] = (spec, self._model())
        return cached

    def _model(self):
        return None

    def __call__(self, ep: Episode) -> EpisodeResult:
        t0 = time.perf_counter()
        if ep.error is not None:
            return EpisodeResult(ep.index, ep.label, "failed", error=ep.error,
                                 error_type=TraceError)
        try:
            return self._run(ep, t0)
        except Exception as e:          # one episode's failure must not stop the others
            return EpisodeResult(ep.index, ep.label, "failed", time.perf_counter() - t0,
                                 error=f"{type(e).__name__}: {e}", error_type=type(e))

    def _run(self, ep: Episode, t0: float) -> EpisodeResult:
        spec, _ = self.setup()
        trace = as_trace(spec, dict(ep.columns), self.allow_out_of_bounds)
        rho = float(robustness(spec.tree(self.tree), trace, trace.length))
        return EpisodeResult(ep.index, ep.label, "satisfied" if rho > 0 else "violated",
                             time.perf_counter() - t0, robustness_before=rho)


@dataclass(frozen=True)
class RepairJob(EvalJob):
    """The repair of each episode under ``model`` (the CLI form, e.g. ``grid:MAP``):
    status ``repaired`` (with the new columns), ``unchanged`` or ``failed`` (the solver's
    status and message as the error)."""

    model: str = ""
    options: Mapping[str, object] = field(default_factory=dict)

    def _extra(self) -> object:
        return [self.model, self.tree, sorted((k, repr(v)) for k, v in self.options.items())]

    def _model(self):
        return parse_model(self.model)

    def _run(self, ep: Episode, t0: float) -> EpisodeResult:
        spec, dyn = self.setup()
        trace = as_trace(spec, dict(ep.columns), self.allow_out_of_bounds)
        res = repair(spec, trace, dyn, tree=self.tree, **dict(self.options))
        seconds = time.perf_counter() - t0
        info = {"runtime": res.runtime, "optimal": res.optimal,
                "landmarks_tried": res.landmarks_tried}
        if not res.ok:
            return EpisodeResult(ep.index, ep.label, "failed", seconds,
                                 res.robustness_before, error=_why(res),
                                 error_type=RepairFailed, details=info)
        status = str(getattr(res.status, "value", res.status))
        changed = status == "repaired"
        columns = {n: np.asarray(res.trace[n]) for n in res.trace} if changed else None
        return EpisodeResult(ep.index, ep.label, status, seconds,
                             res.robustness_before, res.robustness_after, float(res.cost),
                             columns, details=info)


def _why(res) -> str:
    return f"{res.status}: {res.message}".rstrip(": ")
