"""Recorded demonstrations as a compact committed fixture (one ``.npz``), and back.

Each demo is a dict of equal-length columns (the spec's signals).  A column that is
constant over the demo (goal, hazard and vase positions) is stored once, as a scalar; the
others (poses) as float64 arrays, so a loaded demo has exactly the recorded values.  Keys:
``"{i:03d}:{name}"`` (a varying column), ``"{i:03d}={name}"`` (a constant one), ``"{i:03d}#n"``
(the length), and ``"meta"`` (a JSON string: where the demos came from, ``dt``).

    >>> import tempfile, os
    >>> path = os.path.join(tempfile.mkdtemp(), "d.npz")
    >>> save(path, [{"x": [0.0, 1.0], "g": [2.0, 2.0]}], {"dt": 0.1})
    >>> demos, meta = load(path)
    >>> demos[0]["x"].tolist(), demos[0]["g"].tolist(), meta["dt"]
    ([0.0, 1.0], [2.0, 2.0], 0.1)
"""
from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["save", "load"]


def save(path: str | Path, demos: Sequence[Mapping[str, Sequence[float]]],
         meta: Mapping[str, Any]) -> None:
    out: dict[str, np.ndarray] = {"meta": np.array(json.dumps(dict(meta)))}
    for i, d in enumerate(demos):
        n = len(next(iter(d.values())))
        out[f"{i:03d}#n"] = np.array(n)
        for k, v in d.items():
            a = np.asarray(v, dtype=np.float64)
            if a.size and (a == a[0]).all():
                out[f"{i:03d}={k}"] = np.array(a[0])
            else:
                out[f"{i:03d}:{k}"] = a
    np.savez_compressed(path, **out)


def load(path: str | Path) -> tuple[list[dict[str, np.ndarray]], dict[str, Any]]:
    with np.load(path) as z:
        meta = json.loads(str(z["meta"]))
        demos: dict[int, dict[str, np.ndarray]] = {}
        lengths = {int(k[:3]): int(z[k]) for k in z.files if k.endswith("#n")}
        for k in z.files:
            if k == "meta" or k.endswith("#n"):
                continue
            i, sep, name = int(k[:3]), k[3], k[4:]
            v = z[k]
            demos.setdefault(i, {})[name] = v.astype(np.float64) if sep == ":" else \
                np.full(lengths[i], float(v))
    return [demos[i] for i in sorted(demos)], meta
