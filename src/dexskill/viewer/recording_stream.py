"""A recording read step by step for replay: :class:`RecordingStream` keeps the file open and reads rows.

Opening reads the episode's attributes and its time axis only, so a 10-minute
recording opens as fast as a short one; a frame is one row of each dataset; a
plot's series are read at most :data:`PLOT_POINTS` rows apart; the optional
virtual contacts are read by the row too, the object's recorded turn
whole (strided like a plot). The file opens through the recording
reader's safety checks, and nothing else is opened.
"""

from __future__ import annotations

from pathlib import Path
from types import TracebackType
from typing import Any

import h5py
import numpy as np

from dexskill.core.errors import StoreError
from dexskill.sim import StepRecord
from dexskill.sim.recording_file import episode_names, open_for_reading, python_attrs
from dexskill.sim.recording_series import SERIES_GROUP
from dexskill.sim.step_schema import FIELD_NAMES, STEP_FIELDS
from dexskill.viewer.rotation_series import rotation_series
from dexskill.viewer.virtual_contacts import MAX_SERIES_AGE_S, PLANE_SERIES, POINT_SERIES, VirtualContacts

PLOT_POINTS = 2000
"""Most points a replay plot's series holds."""


class RecordingStream:
    """One episode of a recording, open for random access by step.

    Args:
        path: the recording (``.h5``).
        episode: the episode's name; None for the first.

    Raises:
        StoreError: the file is not a readable recording, holds no such episode (the
            message lists those it holds) or lacks a field of the schema.
    """

    def __init__(self, path: str | Path, episode: str | None = None) -> None:
        self._file, self.path, _closed = open_for_reading(path)
        try:
            names = episode_names(self._file)
            if not names:
                raise StoreError(f"{self.path} holds no episodes")
            if episode is not None and episode not in names:
                raise StoreError(f"no episode {episode!r} in {self.path}; it holds: {', '.join(names)}")
            self.episode = names[0] if episode is None else episode
            group = self._file[self.episode]
            self._datasets: dict[str, h5py.Dataset] = {}
            for spec in STEP_FIELDS:
                dataset = group.get(spec.name)
                if not isinstance(dataset, h5py.Dataset) or dataset.shape[1:] != spec.shape:
                    raise StoreError(
                        f"episode {self.episode!r} in {self.path}: no dataset {spec.name!r} of shape "
                        f"(n_steps, *{spec.shape}) (a recording/1 file? this replay needs recording/2)"
                    )
                self._datasets[spec.name] = dataset
            self.attrs: dict[str, Any] = python_attrs(group.attrs)
            self.n_steps = min(d.shape[0] for d in self._datasets.values())
            self.t_s = np.asarray(self._datasets["t_s"][: self.n_steps], dtype=float)
            self._virtual = _virtual_series(group)
            self.rotation = rotation_series(group, PLOT_POINTS)
            """The recorded turn, truth and touch estimate [deg]: times (k,), values (k, 2); or None."""
        except (OSError, KeyError, RuntimeError) as exc:
            self._file.close()
            raise StoreError(f"cannot read {self.path} (corrupt?): {exc}") from exc
        except StoreError:
            self._file.close()
            raise

    def __enter__(self) -> RecordingStream:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    def close(self) -> None:
        """Close the file. Safe to call more than once."""
        self._file.close()

    @property
    def duration_s(self) -> float:
        """Simulated time from the first step to the last [s]; 0 for fewer than two steps."""
        return float(self.t_s[-1] - self.t_s[0]) if self.n_steps > 1 else 0.0

    def index_at(self, time_s: float) -> int:
        """The step nearest to ``time_s`` (a timeline's value is rounded to its step size).

        Args:
            time_s: a time on the recording's clock [s].

        Returns:
            The step's index, 0 … n_steps − 1.
        """
        i = int(np.clip(np.searchsorted(self.t_s, time_s), 0, self.n_steps - 1))
        if i > 0 and abs(self.t_s[i - 1] - time_s) <= abs(self.t_s[i] - time_s):
            i -= 1
        return i

    def step(self, i: int) -> StepRecord:
        """Step ``i``, read from the file.

        Args:
            i: the step's index, 0 … n_steps − 1.

        Returns:
            The step.

        Raises:
            StoreError: ``i`` outside the episode, or the row cannot be read.
        """
        if not 0 <= i < self.n_steps:
            raise StoreError(f"step {i} outside episode {self.episode!r} of {self.n_steps} steps")
        try:
            return StepRecord(**{name: self._datasets[name][i] for name in FIELD_NAMES})
        except (OSError, RuntimeError) as exc:
            raise StoreError(f"cannot read step {i} of {self.path} (corrupt?): {exc}") from exc

    @property
    def has_virtual_contacts(self) -> bool:
        """The episode holds the controller's virtual contacts (an optional series)."""
        return self._virtual is not None

    def virtual_contacts(self, i: int) -> VirtualContacts | None:
        """The controller's virtual contacts recorded last at or before step ``i``.

        Args:
            i: the step's index, 0 … n_steps − 1.

        Returns:
            Them; None where the episode holds none, or none within
            :data:`MAX_SERIES_AGE_S` before the step (the closing routine, the release).
        """
        if self._virtual is None:
            return None
        t_s, points, planes = self._virtual
        t = float(self.t_s[i])
        k = int(np.searchsorted(t_s, t + 1e-12, side="right")) - 1
        if k < 0 or t - t_s[k] > MAX_SERIES_AGE_S:
            return None
        return VirtualContacts(np.asarray(points[k], dtype=float), np.asarray(planes[k], dtype=float))

    def series(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """A field over the whole episode, at most :data:`PLOT_POINTS` steps, evenly spaced.

        Args:
            name: a field of the schema, e.g. ``q`` or ``contact_force_n``.

        Returns:
            The times [s] (k,) and the values (k, *shape).
        """
        stride = max(1, -(-self.n_steps // PLOT_POINTS))
        rows = slice(0, self.n_steps, stride)
        return self.t_s[rows], np.asarray(self._datasets[name][rows])


def _virtual_series(group: h5py.Group) -> tuple[np.ndarray, h5py.Dataset, h5py.Dataset] | None:
    """The virtual contacts' times (read) and value datasets (read by the row); None when absent."""
    found = []
    for name in (POINT_SERIES, PLANE_SERIES):
        series = group.get(f"{SERIES_GROUP}/{name}")
        if not isinstance(series, h5py.Group):
            return None
        times, values = series.get("t_s"), series.get("value")
        if not (isinstance(times, h5py.Dataset) and isinstance(values, h5py.Dataset)):
            return None
        found.append((times, values))
    (times, points), (_, planes) = found
    n = min(times.shape[0], points.shape[0], planes.shape[0])
    if points.shape[1:] != (3, 3) or planes.shape[1:] != (3, 4, 4) or n == 0:
        return None
    return np.asarray(times[:n], dtype=float), points, planes
