"""Signal maps: from an environment's observation to one sample of the spec's signals.

A signal map is any callable ``(obs, info, env) -> Mapping[str, float]``; the
reward wrappers call it on every observation (the reset one included).  ``env``
is the wrapped environment (``None`` when a vector env cannot give one).

>>> simplegrid_signals(6, {}, None, ncol=4)
{'x': 2.0, 'y': 1.0}
>>> xy_signals("pos")({"pos": [3.5, -1.0]}, {}, None)
{'x': 3.5, 'y': -1.0}
>>> xy_signals(2, 0)([7.0, 0.0, 1.0], {}, None)
{'x': 1.0, 'y': 7.0}
"""
from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from tbtc.errors import TraceError, UsageError

__all__ = ["SignalMap", "simplegrid_signals", "xy_signals"]

SignalMap = Callable[[Any, Mapping[str, Any], Any], Mapping[str, float]]


def _ncol(env: Any) -> int | None:
    model = getattr(getattr(env, "unwrapped", env), "model", None)
    ncol = getattr(model, "ncol", None)
    return int(ncol) if ncol is not None else None


def simplegrid_signals(obs: Any, info: Mapping[str, Any], env: Any,
                       ncol: int | None = None) -> dict[str, float]:
    """x (the column) and y (the row) of a gym-simplegrid agent.

    gym-simplegrid observes the cell index ``row * ncol + col`` and reports
    ``info["agent_xy"] = (row, col)``.  The index is decoded with ``ncol`` (by
    default the env's ``unwrapped.model.ncol``); without an env, ``info["agent_xy"]``
    is used.  An observation that is already a pair is read as (row, col).
    """
    if type(obs) is int or isinstance(obs, np.integer):     # the usual case, kept cheap
        ncol = ncol if ncol is not None else _ncol(env)
        if ncol is not None:
            row, col = divmod(int(obs), ncol)
            return {"x": float(col), "y": float(row)}
    arr = np.asarray(obs)
    if arr.shape == (2,):
        row, col = arr.tolist()
    else:
        if arr.size != 1 or not np.issubdtype(arr.dtype, np.integer):
            raise TraceError(f"a gym-simplegrid observation is a cell index or (row, col), got "
                             f"{obs!r}", column="x")
        ncol = ncol if ncol is not None else _ncol(env)
        if ncol is not None:
            row, col = divmod(int(arr.reshape(())), ncol)
        elif info is not None and "agent_xy" in info:
            row, col = info["agent_xy"]
        else:
            raise TraceError("cannot decode the gym-simplegrid cell index: no env with "
                             "`unwrapped.model.ncol` and no info['agent_xy']; pass "
                             "functools.partial(simplegrid_signals, ncol=W)", column="x")
    return {"x": float(col), "y": float(row)}


def _lookup(where: int | str, obs: Any, info: Mapping[str, Any], width: int) -> np.ndarray:
    if isinstance(where, str):
        if isinstance(obs, Mapping) and where in obs:
            value = obs[where]
        elif info is not None and where in info:
            value = info[where]
        else:
            raise TraceError(f"the pose key {where!r} is in neither the observation nor info "
                             f"(info has: {', '.join(map(str, info or {})) or 'nothing'})",
                             column=where)
        return np.asarray(value, dtype=np.float64).reshape(-1)
    flat = np.asarray(obs, dtype=np.float64).reshape(-1)
    if where + width > flat.size:
        raise TraceError(f"the pose index {where} is outside the observation of size "
                         f"{flat.size}", column=str(where))
    return flat[where:where + width]


def xy_signals(*where: int | str, names: tuple[str, str] = ("x", "y")) -> SignalMap:
    """A signal map reading a planar pose into the signals ``names``.

    ``xy_signals(k)``: one index (of a flat observation: obs[k], obs[k+1]) or key
    (of a dict observation, else of info) holding (x, y); ``xy_signals(kx, ky)``:
    one index or key each for x and for y.  The default is ``xy_signals(0, 1)``.
    """
    where = where or (0, 1)
    if len(where) not in (1, 2) or not all(isinstance(w, (int, str)) for w in where):
        raise UsageError(f"xy_signals takes one key/index of an (x, y) pair or one for x and "
                         f"one for y, got {where!r}")
    if any(isinstance(w, int) and w < 0 for w in where):
        raise UsageError(f"pose indices must be ≥ 0, got {where!r}")
    if len(names) != 2:
        raise UsageError(f"names must be two signal names, got {names!r}")

    def pose(obs: Any, info: Mapping[str, Any], env: Any) -> dict[str, float]:
        if len(where) == 1:
            pair = _lookup(where[0], obs, info, 2)
            if pair.size != 2:
                raise TraceError(f"the pose at {where[0]!r} must hold (x, y), got {pair.size} "
                                 "values", column=str(where[0]))
            return {names[0]: float(pair[0]), names[1]: float(pair[1])}
        out = {}
        for name, w in zip(names, where):
            value = _lookup(w, obs, info, 1)
            if value.size != 1:
                raise TraceError(f"signal {name!r} read from {w!r} must be one number, got "
                                 f"{value.size} values", column=name)
            out[name] = float(value[0])
        return out

    pose.__doc__ = f"The pose {names} from {where!r}."
    return pose
