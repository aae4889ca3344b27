"""The string form of a dynamics model (``--model``, and ``model=`` of :func:`tbtc.repair`).

This is the application layer's syntax for the models of :mod:`tbtc.milp.dynamics`, which
are built from Python values and know nothing of it.

>>> parse_model("integrator:v=0.5,dt=0.1").v
0.5
"""
from __future__ import annotations

from pathlib import Path

from tbtc.errors import UsageError
from tbtc.milp.dynamics import LTI, Dubins, Dynamics, Grid, SingleIntegrator

__all__ = ["parse_model"]

_FORMS = {"grid": "grid:MAP[,stay=false][,signals=x+y]",
          "integrator": "integrator:v=SPEED,dt=STEP[,signals=x+y]",
          "dubins": "dubins:v=SPEED,w=TURN_RATE,dt=STEP[,signals=x+y][,heading=COLUMN][,steer=RAD][,reverse=true][,exact=true]",
          "lti": "lti:FILE.json|FILE.npz"}
_PARAMS = {"grid": ({"stay", "signals"}, set()), "integrator": ({"signals"}, {"v", "dt"}),
           "dubins": ({"signals", "heading", "steer", "reverse", "exact"}, {"v", "w", "dt"}), "lti": (set(), set())}


def parse_model(text: str, base: Path | None = None) -> Dynamics:
    """The ``--model`` option: ``grid:MAP[,stay=false]``, ``integrator:v=..,dt=..``,
    ``dubins:v=..,w=..,dt=..`` or ``lti:FILE``; relative files are found under ``base``.

    >>> parse_model("integrator:v=0.5,dt=0.1").v
    0.5
    """
    kind, sep, rest = text.strip().partition(":")
    expected = "; ".join(_FORMS.values())
    if kind not in _FORMS:
        raise UsageError(f"unknown dynamics model {kind!r}" if sep else
                         f"dynamics model {text!r} lacks its kind", None, f"write {expected}")
    form = _FORMS[kind]
    parts = [p.strip() for p in rest.split(",")] if rest.strip() else []
    path = None
    if kind in ("grid", "lti"):
        if not parts or "=" in parts[0] or not parts[0]:
            raise UsageError(f"{kind} model needs a file", None, f"write {form}")
        path = Path(parts.pop(0))
        if base is not None and not path.is_absolute():
            path = Path(base) / path
        if not path.exists():          # other problems: the readers (tbtc.milp.model_files)
            raise UsageError(f"{kind} model file {str(path)!r} does not exist", None,
                             f"write {form}")
    optional, required = _PARAMS[kind]
    params: dict[str, str] = {}
    for p in parts:
        key, eq, value = (s.strip() for s in p.partition("="))
        if not eq or not value:
            raise UsageError(f"{kind} model: {p!r} is not key=value", None, f"write {form}")
        if key not in optional | required:
            raise UsageError(f"{kind} model has no parameter {key!r}", None, f"write {form}")
        if key in params:
            raise UsageError(f"{kind} model: {key!r} given twice", None, f"write {form}")
        params[key] = value
    missing = sorted(required - params.keys())
    if missing:
        raise UsageError(f"{kind} model needs {', '.join(missing)}", None, f"write {form}")
    kw: dict[str, object] = {}
    if "signals" in params:
        kw["signals"] = tuple(s.strip() for s in params.pop("signals").split("+"))
    if kind == "grid":
        stay = params.pop("stay", "true").lower()
        if stay not in ("true", "false"):
            raise UsageError(f"grid model: stay={stay!r} is not true or false", None,
                             f"write {form}")
        return Grid.from_file(path, stay=stay == "true", **kw)  # type: ignore[arg-type]
    if kind == "lti":
        return LTI.from_file(path)  # type: ignore[arg-type]
    if "heading" in params:
        kw["heading"] = params.pop("heading")
    for flag in ("reverse", "exact"):
        if flag in params:
            val = params.pop(flag).lower()
            if val not in ("true", "false"):
                raise UsageError(f"dubins model: {flag}={val!r} is not true or false", None,
                                 f"write {form}")
            kw[flag] = val == "true"
    for key, value in params.items():
        try:
            kw[key] = float(value)
        except ValueError:
            raise UsageError(f"{kind} model: {key}={value!r} is not a number", None,
                             f"write {form}") from None
    return (SingleIntegrator if kind == "integrator" else Dubins)(**kw)  # type: ignore[arg-type]
