"""Datasets: Minari datasets read as traces and repaired ones written back (``tbtc[data]``).

>>> from tbtc.data import from_minari, to_minari  # doctest: +SKIP
"""
from __future__ import annotations

from tbtc.data.minari_io import (MINARI_HINT, InverseMap, MinariWriter, datasets_at,
                                 episode_columns, from_minari, minari_episodes, open_dataset,
                                 remove_dataset)
from tbtc.data.repair_set import to_minari

__all__ = ["from_minari", "to_minari", "open_dataset", "episode_columns", "minari_episodes",
           "MinariWriter", "InverseMap", "MINARI_HINT", "datasets_at", "remove_dataset"]
