"""Checkpoint files of a one-stream monitor: :meth:`Monitor.state` in an ``.npz``, written
atomically (:func:`tbtc.fileio.atomic_path`), so a crash leaves the old file or the new one.

``extra`` numbers (a command's own counters) travel beside the state as ``extra:NAME``.
"""
from __future__ import annotations

import os
import zipfile

import numpy as np

from tbtc import ir
from tbtc.errors import UsageError
from tbtc.fileio import atomic_path
from tbtc.online.monitor import Monitor
from tbtc.online.state import FORMAT

__all__ = ["save_checkpoint", "load_checkpoint"]


def save_checkpoint(mon: Monitor, path: str | os.PathLike[str],
                    extra: dict[str, float] | None = None) -> None:
    state = mon.state()
    for name, value in (extra or {}).items():
        state["extra:" + name] = np.array(value)
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        np.savez(f, **state)


def load_checkpoint(spec: ir.Spec, path: str | os.PathLike[str], tree: str | None = None,
                    **options) -> tuple[Monitor, dict[str, float]] | None:
    """The monitor saved in ``path`` and its extra numbers, or ``None`` when there is no
    such file; a file that is not a checkpoint of this spec is a :class:`UsageError`."""
    if not os.path.exists(path):
        return None
    name = os.fspath(path)
    foreign = UsageError(f"{name} is not a tbtc monitor state file (a checkpoint is the .npz "
                         "file of a monitor's state that `tbtc monitor` writes); it is left as "
                         "it is", hint="give the checkpoint a file of its own: one that does "
                         "not exist yet is made")
    try:
        if not zipfile.is_zipfile(path):
            raise ValueError
        with np.load(path, allow_pickle=False) as data:
            state = {k: data[k] for k in data.files}
        if str(state["format"]) != FORMAT:
            raise ValueError
    except (OSError, ValueError, KeyError, zipfile.BadZipFile, EOFError):
        raise foreign from None
    extra = {k[len("extra:"):]: float(v) for k, v in state.items() if k.startswith("extra:")}
    try:
        return Monitor.restore(spec, state, tree, **options), extra
    except UsageError as err:
        raise UsageError(f"{name}: {err.message}", hint=err.hint) from None
