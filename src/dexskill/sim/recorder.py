"""Streaming simulation episodes to HDF5: :class:`Recorder`, the writer.

A recording is one HDF5 file whose root carries the schema version; each
episode is one group holding one dataset per field of
:data:`~dexskill.sim.step_schema.STEP_FIELDS`, first axis = step. Steps are
buffered in rows of ``chunk_steps`` and written a chunk (or, every
``flush_interval_s``, a partial chunk) at a time; only the tactile counts are
compressed. Files are written in SWMR mode from their creation, so a writer
killed with SIGKILL leaves a file that opens and holds every step written up
to the last flush. ``docs/recording.md`` gives the format and the measurements.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import Any

import h5py
import numpy as np

from dexskill.core.config import as_float, as_int
from dexskill.core.errors import ConfigError, StoreError
from dexskill.sim.episode_attrs import RESERVED_EPISODE_ATTRS as RESERVED_EPISODE_ATTRS
from dexskill.sim.episode_attrs import AttrValue, check_attrs, check_episode_name
from dexskill.sim.recording_create import open_for_writing
from dexskill.sim.recording_series import SERIES_GROUP
from dexskill.sim.step_record import StepRecord
from dexskill.sim.step_schema import PACKED_FIELDS, PACKS, STEP_FIELDS, FieldSpec, StepValues

_WRITE_MODES = ("a", "w", "x")
_MAX_CHUNK_STEPS = 100_000
_MAX_FLUSH_INTERVAL_S = 60.0
_DEFAULT_FLUSH_INTERVAL_S = 0.5
_now = time.monotonic

_COMPRESSION: dict[str, Any] = {"compression": "gzip", "compression_opts": 1, "shuffle": True}
# A timed write into a compressed chunk recompresses all of it: keep that to about a millisecond.
_MAX_COMPRESSED_CHUNK_STEPS = 1000


@dataclass
class _PendingSeries:
    """An optional series' shape and attributes, and its samples not yet in the file."""

    shape: tuple[int, ...]
    attrs: dict[str, str]
    times: list[float] = field(default_factory=list)
    rows: list[np.ndarray] = field(default_factory=list)


class Recorder:
    """Streams the steps of simulation episodes to an HDF5 file, one group per episode.

    The file is created in SWMR mode and its header is on disk before the
    constructor returns; each episode's datasets are on disk before its first
    step. Each episode group gets ``complete = False`` when it begins; ending
    it (``end_episode``, ``close`` or leaving the ``with`` block normally)
    writes ``n_steps`` and ``complete = True``. Leaving the block on an
    exception stores the steps so far with ``complete = False``.

    >>> with Recorder("run.h5") as rec:                        # doctest: +SKIP
    ...     rec.begin_episode("rotate-0", attrs={"seed": 0})
    ...     for step in steps:
    ...         rec.append(step)
    ...     rec.end_episode(attrs={"ended_by": "goal"})

    Args:
        path: the recording file; created if missing.
        chunk_steps: rows buffered in memory and rows per HDF5 chunk
            (1 … 100 000). 1000 steps are 3 s at 333 Hz, about 1 MB.
        mode: ``"a"`` creates the file or adds episodes to an existing
            recording; ``"w"`` creates or replaces it; ``"x"`` creates it and
            fails if it exists.
        overwrite: replace whatever is at ``path`` (as ``"w"``), instead of
            refusing a leftover that its writer did not close, a file that is
            not a recording, or (mode ``"x"``) any existing file.
        flush_interval_s: wall-clock time [s] after which the buffered steps
            are written even if the buffer is not full (0 … 60). The default,
            0.5 s, keeps what a crash loses under 1 s of steps.

    Raises:
        ConfigError: an argument out of range, or a file at ``path`` the mode and
            ``overwrite`` do not let it replace.
        StoreError: the file cannot be created, or (mode ``"a"``) an existing file is not
            a readable recording.
    """

    def __init__(
        self,
        path: str | Path,
        *,
        chunk_steps: int = 1000,
        mode: str = "a",
        overwrite: bool = False,
        flush_interval_s: float = _DEFAULT_FLUSH_INTERVAL_S,
    ) -> None:
        self._chunk_steps = as_int(chunk_steps, "chunk_steps", minimum=1, maximum=_MAX_CHUNK_STEPS)
        self._flush_interval_s = as_float(
            flush_interval_s, "flush_interval_s", minimum=0.0, maximum=_MAX_FLUSH_INTERVAL_S, unit="s"
        )
        if mode not in _WRITE_MODES:
            raise ConfigError(f"mode must be one of {_WRITE_MODES}, got {mode!r}")
        if not isinstance(overwrite, bool):
            raise ConfigError(f"overwrite must be True or False, got {overwrite!r}")
        self._path = Path(path)
        self._file: h5py.File | None = open_for_writing(self._path, mode=mode, overwrite=overwrite)
        # One (chunk_steps, width) buffer per dtype, allocated once and reused by every episode.
        self._buffers = tuple(np.empty((self._chunk_steps, p.width), dtype=p.dtype) for p in PACKS)
        # Per field, a (chunk_steps, *shape) view of its columns, for append_values.
        self._field_views = tuple(
            self._buffers[slot.pack][:, slot.start : slot.stop].reshape(
                (self._chunk_steps, *slot.spec.shape), copy=False
            )
            for slot in PACKED_FIELDS.values()
        )
        # The buffer holds rows chunk_start … chunk_start + n_buffered - 1 of the episode, one
        # HDF5 chunk; the first n_written of them are already in the file.
        self._chunk_start = 0
        self._n_buffered = 0
        self._n_written = 0
        self._flush_due = 0.0
        self._group: h5py.Group | None = None
        self._datasets: tuple[h5py.Dataset, ...] = ()
        self._series: dict[str, _PendingSeries] = {}

    # ------------------------------------------------------------------ state

    @property
    def path(self) -> Path:
        """The recording file."""
        return self._path

    @property
    def chunk_steps(self) -> int:
        """Rows of the in-memory buffer and of each HDF5 chunk."""
        return self._chunk_steps

    @property
    def episode(self) -> str | None:
        """Name of the open episode, or None."""
        return None if self._group is None else self._group.name.lstrip("/")

    @property
    def n_steps(self) -> int:
        """Steps of the open episode so far (written and buffered)."""
        return self._chunk_start + self._n_buffered

    @property
    def buffered_steps(self) -> int:
        """Steps held only in memory, not yet in the file; fewer than ``chunk_steps``."""
        return self._n_buffered - self._n_written

    @property
    def flush_interval_s(self) -> float:
        """Wall-clock time [s] after which buffered steps are written, full buffer or not."""
        return self._flush_interval_s

    @property
    def buffer_nbytes(self) -> int:
        """Bytes of the preallocated buffers; fixed for the recorder's life."""
        return sum(buffer.nbytes for buffer in self._buffers)

    def _dataset_chunk_steps(self, spec: FieldSpec) -> int:
        """Rows per HDF5 chunk of a field's dataset: ``chunk_steps``, at most 1000 where compressed."""
        return min(self._chunk_steps, _MAX_COMPRESSED_CHUNK_STEPS) if spec.compressed else self._chunk_steps

    def _require_file(self) -> h5py.File:
        if self._file is None:
            raise ConfigError(f"recorder for {self._path} is closed")
        return self._file

    # ------------------------------------------------------------------ episodes

    def begin_episode(self, name: str, *, attrs: Mapping[str, AttrValue] | None = None) -> None:
        """Start a new episode group ``name``; stored episodes are never overwritten.

        Args:
            name: the episode's group name.
            attrs: attributes stored on the group (str, int, float or bool values).

        Raises:
            ConfigError: an episode is open, the recorder is closed, the name is not a valid
                group name or already exists in the file, or an attribute has another type.
            StoreError: the group cannot be created in the file.
        """
        file = self._require_file()
        if self._group is not None:
            raise ConfigError(
                f"episode {self.episode!r} is still open; call end_episode() before beginning {name!r}"
            )
        name = check_episode_name(name)
        user_attrs = check_attrs(attrs)
        if name in file:
            stored = ", ".join(file.keys())
            raise ConfigError(
                f"episode {name!r} already exists in {self._path} (stored: {stored}); "
                "choose a new name — recorded data are never overwritten"
            )
        try:
            group = file.create_group(name)
            datasets = []
            for spec in STEP_FIELDS:
                dataset = group.create_dataset(
                    spec.name,
                    shape=(0, *spec.shape),
                    maxshape=(None, *spec.shape),
                    chunks=(self._dataset_chunk_steps(spec), *spec.shape),
                    dtype=spec.dtype,
                    **(_COMPRESSION if spec.compressed else {}),
                )
                dataset.attrs["unit"] = spec.unit
                dataset.attrs["frame"] = spec.frame
                dataset.attrs["description"] = spec.description
                datasets.append(dataset)
            group.attrs["complete"] = False
            group.attrs["n_steps"] = 0
            for key, value in user_attrs.items():
                group.attrs[key] = value
            # The empty episode is on disk before its first step.
            file.flush()
        except OSError as exc:
            raise StoreError(f"cannot create episode {name!r} in {self._path}: {exc}") from exc
        self._group = group
        self._datasets = tuple(datasets)
        self._series = {}
        self._chunk_start = 0
        self._n_buffered = 0
        self._n_written = 0
        self._flush_due = _now() + self._flush_interval_s

    def append(self, step: StepRecord) -> None:
        """Buffer one step; a full buffer of ``chunk_steps`` rows is written to the file.

        Args:
            step: the step, validated when it was built.

        Raises:
            ConfigError: no episode is open, or ``step`` is not a :class:`StepRecord`.
        """
        if self._group is None:
            raise ConfigError("append() needs an open episode: call begin_episode(name) first")
        if not isinstance(step, StepRecord):
            raise ConfigError(f"append() takes a StepRecord, got {type(step).__name__}")
        i = self._n_buffered
        for buffer, row in zip(self._buffers, step.packed_rows, strict=True):
            buffer[i] = row
        self._n_buffered = i + 1
        if self._n_buffered == self._chunk_steps or _now() >= self._flush_due:
            self._flush()

    def append_values(self, values: StepValues) -> None:
        """Buffer one step given as its field values in :data:`STEP_FIELDS` order, unchecked.

        The trusted fast path for a simulator's own, already valid state (the
        world records every control step): it writes the same rows as
        ``append(StepRecord(...))`` without building and validating a record.
        Anything from outside the simulator goes through :meth:`append`.

        Args:
            values: each field's value, already of its shape and dtype.

        Raises:
            ConfigError: no episode is open.
        """
        if self._group is None:
            raise ConfigError("append_values() needs an open episode: call begin_episode(name) first")
        i = self._n_buffered
        for view, value in zip(self._field_views, values, strict=True):
            view[i] = value
        self._n_buffered = i + 1
        if self._n_buffered == self._chunk_steps or _now() >= self._flush_due:
            self._flush()

    def packed_row(self) -> tuple[tuple[np.ndarray, ...], int]:
        """The in-memory buffers and the index of the row the next step goes to, for writing in place.

        The fastest path, for a simulator that builds its rows itself: write row ``i`` of
        each buffer (``buffers[k]`` is (chunk_steps, ``PACK_WIDTHS[k]``) of ``PACK_DTYPES[k]``,
        each field where :data:`PACKED_FIELDS` puts it), then call :meth:`commit_row`.
        Nothing is checked: the same rows as ``append_values`` would write.
        """
        if self._group is None:
            raise ConfigError("packed_row() needs an open episode: call begin_episode(name) first")
        return self._buffers, self._n_buffered

    def commit_row(self) -> None:
        """Count the row written through :meth:`packed_row`; a full buffer is written to the file."""
        if self._group is None:
            raise ConfigError("commit_row() needs an open episode: call begin_episode(name) first")
        self._n_buffered += 1
        if self._n_buffered == self._chunk_steps or _now() >= self._flush_due:
            self._flush()

    def append_series(
        self, name: str, t_s: float, value: np.ndarray, *, unit: str, frame: str, description: str
    ) -> None:
        """Append one sample of an optional series that is not a per-step field (a controller's state).

        A series lives in the episode's ``series/<name>`` group as ``t_s`` (k,) and ``value``
        (k, *shape), sampled when its writer likes; recordings without it read as before
        (:func:`dexskill.sim.recording_series.read_series`). Samples are buffered and reach the
        file with the steps' flushes (every ``flush_interval_s``, a full chunk, the episode's end).

        Args:
            name: the series' name (a valid group name).
            t_s: the sample's simulation time [s].
            value: the sample; every sample of a series has the first one's shape.
            unit: the values' unit, stored with them.
            frame: their frame, stored with them.
            description: what they are, stored with them.

        Raises:
            ConfigError: no episode is open, a bad name, or a shape unlike the series' first.
            StoreError: the series cannot be written.
        """
        if self._group is None:
            raise ConfigError("append_series() needs an open episode: call begin_episode(name) first")
        row = np.array(value, dtype=np.float64)
        pending = self._series.get(name)
        if pending is None:
            check_episode_name(name)
            pending = _PendingSeries(row.shape, {"unit": unit, "frame": frame, "description": description})
            self._series[name] = pending
        if row.shape != pending.shape:
            raise ConfigError(
                f"series {name!r}: a sample of shape {row.shape}, the series holds {pending.shape}"
            )
        pending.times.append(float(t_s))
        pending.rows.append(row)

    def _flush_series(self) -> None:
        """Write the series' buffered samples: one resize and one write per dataset (a row each costs ms)."""
        group = self._group
        if group is None:
            return
        for name, pending in self._series.items():
            if not pending.times:
                continue
            series = group.require_group(f"{SERIES_GROUP}/{name}")
            if "value" not in series:
                series.create_dataset("t_s", shape=(0,), maxshape=(None,), chunks=(256,), dtype=np.float64)
                values = series.create_dataset(
                    "value",
                    shape=(0, *pending.shape),
                    maxshape=(None, *pending.shape),
                    chunks=(256, *pending.shape),
                    dtype=np.float64,
                )
                for key, text in pending.attrs.items():
                    values.attrs[key] = text
            times, values = series["t_s"], series["value"]
            k, n = times.shape[0], len(pending.times)
            times.resize(k + n, axis=0)
            values.resize(k + n, axis=0)
            times[k:] = np.array(pending.times)
            values[k:] = np.stack(pending.rows)
            pending.times.clear()
            pending.rows.clear()

    def _flush(self) -> None:
        """Write the rows not yet in the file and flush; a full buffer then starts the next chunk.

        A partial buffer is written when ``flush_interval_s`` has passed, so a
        chunk may be written in several parts as it fills; each part costs in
        proportion to its rows (the compressed chunks, at most 1000 rows, are
        recompressed whole). A buffer that goes out in one piece is handed to
        HDF5 as whole chunks with ``write_direct_chunk`` where uncompressed.
        """
        k, w, start = self._n_buffered, self._n_written, self._chunk_start
        try:
            self._flush_series()
            if k > w:
                whole = w == 0 and k == self._chunk_steps
                for dataset, slot in zip(self._datasets, PACKED_FIELDS.values(), strict=True):
                    dataset.resize(start + k, axis=0)
                    block = np.ascontiguousarray(self._buffers[slot.pack][w:k, slot.start : slot.stop])
                    if whole and not slot.spec.compressed:
                        # A whole, aligned, unfiltered chunk: hand HDF5 the bytes, skipping selections.
                        dataset.id.write_direct_chunk((start,) + (0,) * len(slot.spec.shape), block)
                    else:
                        dataset[start + w : start + k] = block.reshape(k - w, *slot.spec.shape)
                if self._file is not None:
                    self._file.flush()
        except OSError as exc:
            raise StoreError(f"cannot write episode {self.episode!r} to {self._path}: {exc}") from exc
        if k == self._chunk_steps:
            self._n_buffered = self._n_written = 0
            self._chunk_start = start + k
        else:
            self._n_written = k
        self._flush_due = _now() + self._flush_interval_s

    def end_episode(self, *, attrs: Mapping[str, AttrValue] | None = None) -> None:
        """Write the buffered steps and the final attributes, then close the episode group.

        Writes ``n_steps``, ``complete = True`` and ``attrs``.

        Args:
            attrs: final attributes (e.g. ``ended_by``), str, int, float or bool values.

        Raises:
            ConfigError: no episode is open, or an attribute has another type.
        """
        user_attrs = check_attrs(attrs)
        if self._group is None:
            raise ConfigError("end_episode() needs an open episode: call begin_episode(name) first")
        self._finish(complete=True, user_attrs=user_attrs)

    def _finish(self, *, complete: bool, user_attrs: Mapping[str, AttrValue]) -> None:
        group = self._group
        assert group is not None
        try:
            self._flush()
            group.attrs["n_steps"] = self.n_steps
            group.attrs["complete"] = complete
            for key, value in user_attrs.items():
                group.attrs[key] = value
            if self._file is not None:
                self._file.flush()
        except OSError as exc:
            raise StoreError(f"cannot end episode {self.episode!r} in {self._path}: {exc}") from exc
        finally:
            self._group = None
            self._datasets = ()
            self._chunk_start = self._n_buffered = self._n_written = 0

    def close(self) -> None:
        """End an open episode (complete) and close the file; closing twice is harmless."""
        self._close(complete=True)

    def _close(self, *, complete: bool) -> None:
        if self._file is None:
            return
        try:
            if self._group is not None:
                self._finish(complete=complete, user_attrs={})
        finally:
            self._file.close()
            self._file = None

    def __enter__(self) -> Recorder:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self._close(complete=exc_type is None)
