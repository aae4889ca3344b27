"""``to_minari``: repaired episodes written as a new local Minari dataset.

>>> from tbtc.data import to_minari  # doctest: +SKIP
"""
from __future__ import annotations

import itertools
import math
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

from tbtc import __version__
from tbtc.data.minari_io import InverseMap, MinariWriter, minari_episodes, open_dataset
from tbtc.engine import EpisodeResult
from tbtc.episode_jobs import spec_hash
from tbtc.rl.signals import SignalMap

__all__ = ["to_minari", "repair_metadata"]


def repair_metadata(spec_text: str, options: Mapping[str, object], **more: object) -> dict:
    """What a repaired dataset records: the spec's text and SHA-256, tbtc's version and the
    repair options (``more``: tree, model, source dataset)."""
    return {"tbtc_spec": spec_text, "tbtc_spec_sha256": spec_hash(spec_text),
            "tbtc_version": __version__,
            "tbtc_repair_options": {k: _plain(v) for k, v in options.items()},
            **{f"tbtc_{k}": _plain(v) for k, v in more.items()}}


def _plain(v: object) -> object:
    if isinstance(v, float) and not math.isfinite(v):
        return str(v)
    return v if v is None or isinstance(v, (bool, int, float, str)) else str(v)


def _as_result(k: int, res: Any) -> EpisodeResult:
    if isinstance(res, EpisodeResult):
        return res
    status = str(getattr(res.status, "value", res.status))     # a tbtc RepairResult
    changed = status == "repaired"
    return EpisodeResult(k, f"episode {k}", status if res.ok else "failed", res.runtime,
                         res.robustness_before, res.robustness_after, float(res.cost),
                         {n: np.asarray(res.trace[n]) for n in res.trace} if changed else None,
                         error=None if res.ok else f"{status}: {res.message}".rstrip(": "))


def to_minari(dataset_or_id: Any, new_id: str, results: Iterable[Any], *,
              signals: SignalMap | None = None, inverse: InverseMap | None = None,
              spec_text: str = "", options: Mapping[str, object] | None = None,
              chunk: int = 64, **metadata: object):
    """Write ``dataset_or_id``'s episodes, with ``results`` (one per episode, in order: a
    :class:`~tbtc.milp.repair.RepairResult` or an :class:`~tbtc.engine.EpisodeResult`),
    as the new local dataset ``new_id``; returns it.

    A repaired episode's signals go back into its observations through ``inverse``
    (``(obs, sample) -> obs``) when given; every episode keeps the trace tbtc judged in
    ``infos["tbtc"]`` and its status, robustness before/after and cost as episode
    metadata; unchanged and failed episodes are copied as recorded.
    """
    source = open_dataset(dataset_or_id)
    meta = repair_metadata(spec_text, options or {}, source_dataset=source.spec.dataset_id,
                           **metadata)
    with MinariWriter(source, new_id, meta, inverse) as out:
        pairs = ((raw, _as_result(k, res), ep.columns) for k, ((ep, raw), res)
                 in enumerate(zip(minari_episodes(source, signals), results, strict=True)))
        while block := list(itertools.islice(pairs, chunk)):
            out.add(block)
        return out.close()
