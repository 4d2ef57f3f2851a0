"""Optional series of a recorded episode: samples that are not per-step fields (a controller's state).

:meth:`dexskill.sim.Recorder.append_series` writes them to ``<episode>/series/<name>``
as ``t_s`` (k,) and ``value`` (k, *shape); :func:`read_series` reads one back, and
None where the episode has none (every recording written before they existed).
"""

from __future__ import annotations

import h5py
import numpy as np

SERIES_GROUP = "series"
"""The episode's subgroup that holds its optional series."""


def read_series(episode: h5py.Group, name: str) -> tuple[np.ndarray, np.ndarray] | None:
    """An optional series of an episode, whole.

    Args:
        episode: the episode's group, open for reading.
        name: the series' name.

    Returns:
        Its times [s] (k,) and values (k, *shape), cut to the shorter of the two (a writer
        killed between them); None when the episode holds no such series.
    """
    group = episode.get(f"{SERIES_GROUP}/{name}")
    if not isinstance(group, h5py.Group):
        return None
    times, values = group.get("t_s"), group.get("value")
    if not (isinstance(times, h5py.Dataset) and isinstance(values, h5py.Dataset)):
        return None
    n = min(times.shape[0], values.shape[0])
    return np.asarray(times[:n], dtype=float), np.asarray(values[:n], dtype=float)
