"""Streaming recorder of simulation episodes to HDF5, and its loader.

A recording is one HDF5 file. Its root carries the schema version
(``dexskill_schema = "recording/1"``); each episode is one group at the root,
holding one dataset per field of :class:`StepRecord`, first axis = step. The
per-field layout lives in one table, :data:`STEP_FIELDS`, which the writer,
the loader, the validation and ``docs/recording.md`` all follow.

``Recorder.append`` copies a step into preallocated numpy buffers of
``chunk_steps`` rows; a full buffer is written to resizable datasets chunked
along the step axis. Memory therefore stays at one buffer however long the
episode, and the per-step cost is a handful of array copies plus 1/chunk_steps
of a chunk write. Only the tactile counts are compressed (gzip level 1 with
the shuffle filter): they are mostly zeros and shrink several-fold, whereas
float64 states barely compress and gzip on them would cost more than the
whole append budget (measured in ``docs/recording.md``).

Joint order everywhere is the Allegro URDF / CAN order: index 0–3, middle
4–7, ring 8–11, thumb 12–15; pads are index, middle, ring, thumb.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import Any

import h5py
import numpy as np

from dexskill import __version__
from dexskill.core.errors import ConfigError, StoreError
from dexskill.devices.tactile import COLUMNS, FULL_SCALE_COUNTS, ROWS

SCHEMA_ATTR = "dexskill_schema"
SCHEMA_VERSION = "recording/1"
N_JOINTS = 16
N_PADS = 4

#: Episode attributes the recorder writes itself; user attrs may not use these names.
RESERVED_EPISODE_ATTRS = ("n_steps", "complete")

AttrValue = str | int | float | bool
"""What an episode attribute may hold."""

_WRITE_MODES = ("a", "w", "x")
_MAX_CHUNK_STEPS = 100_000
_COMPRESSION: dict[str, Any] = {"compression": "gzip", "compression_opts": 1, "shuffle": True}


@dataclass(frozen=True)
class FieldSpec:
    """One per-step field of a recording: its dataset is ``(n_steps, *shape)`` of ``dtype``."""

    name: str
    shape: tuple[int, ...]
    dtype: np.dtype[Any]
    unit: str
    frame: str
    description: str
    compressed: bool = False


_F64 = np.dtype(np.float64)
_U16 = np.dtype(np.uint16)

STEP_FIELDS: tuple[FieldSpec, ...] = (
    FieldSpec("t_s", (), _F64, "s", "-", "simulation time of the step"),
    FieldSpec("q_cmd", (N_JOINTS,), _F64, "rad", "joint", "commanded joint positions"),
    FieldSpec("q", (N_JOINTS,), _F64, "rad", "joint", "measured joint positions"),
    FieldSpec("qd", (N_JOINTS,), _F64, "rad/s", "joint", "measured joint velocities"),
    FieldSpec("tau", (N_JOINTS,), _F64, "N m", "joint", "joint torques applied"),
    FieldSpec(
        "tactile_counts",
        (N_PADS, ROWS, COLUMNS),
        _U16,
        "count (1.23 N / 4095)",
        "pad [row, column]",
        "WTS-FT counts of the pads index, middle, ring, thumb, 0 … 4095",
        compressed=True,
    ),
    FieldSpec(
        "contact_point_palm",
        (N_PADS, 3),
        _F64,
        "m",
        "palm",
        "tactile contact point (barycentre) per pad, NaN where the pad has no contact",
    ),
    FieldSpec("contact_force_n", (N_PADS,), _F64, "N", "pad normal", "tactile contact force per pad"),
    FieldSpec("object_pos", (3,), _F64, "m", "world", "object position"),
    FieldSpec("object_quat", (4,), _F64, "-", "world", "object orientation, unit quaternion w x y z"),
    FieldSpec(
        "object_vel",
        (6,),
        _F64,
        "m/s, rad/s",
        "world",
        "object linear then angular velocity",
    ),
)
"""The schema of one step, in dataset order. The single source of the layout."""

_FIELD_NAMES = tuple(spec.name for spec in STEP_FIELDS)


@dataclass(frozen=True)
class _Slot:
    """Where a field lives in the packed row of its dtype: ``row[start:stop]``."""

    spec: FieldSpec
    pack: int
    start: int
    stop: int


@dataclass(frozen=True)
class _Pack:
    """The fields of one dtype laid side by side: one flat row per step."""

    dtype: np.dtype[Any]
    width: int
    slots: tuple[_Slot, ...]


def _layout() -> tuple[_Pack, ...]:
    """Group :data:`STEP_FIELDS` by dtype, so that one step is a couple of flat rows.

    Building a record is then one ``np.concatenate`` per dtype, and appending
    it one row copy per dtype, instead of one numpy call per field.
    """
    dtypes = tuple(dict.fromkeys(spec.dtype for spec in STEP_FIELDS))
    slots: list[list[_Slot]] = [[] for _ in dtypes]
    for spec in STEP_FIELDS:
        pack = dtypes.index(spec.dtype)
        start = slots[pack][-1].stop if slots[pack] else 0
        slots[pack].append(_Slot(spec, pack, start, start + math.prod(spec.shape)))
    return tuple(_Pack(d, s[-1].stop, tuple(s)) for d, s in zip(dtypes, slots, strict=True))


_PACKS = _layout()
_SLOTS = tuple(
    sorted((slot for pack in _PACKS for slot in pack.slots), key=lambda s: _FIELD_NAMES.index(s.spec.name))
)
"""Every field's slot, in :data:`STEP_FIELDS` order."""


@dataclass(frozen=True)
class PackedField:
    """Where a field lives in the packed rows: ``row[start:stop]`` of pack ``pack`` (Recorder.packed_row)."""

    pack: int
    start: int
    stop: int


PACK_DTYPES: tuple[np.dtype[Any], ...] = tuple(pack.dtype for pack in _PACKS)
"""The dtype of each packed row, in order."""
PACK_WIDTHS: tuple[int, ...] = tuple(pack.width for pack in _PACKS)
"""The length of each packed row, in order."""
PACKED_FIELDS: dict[str, PackedField] = {
    slot.spec.name: PackedField(slot.pack, slot.start, slot.stop) for slot in _SLOTS
}
"""Every field's place in the packed rows, by name."""

# StepRecord.__post_init__ runs at the control rate: give it plain tuples, not attribute chains.
_BUILD = tuple(
    (
        pack.dtype,
        pack.dtype.kind == "u",
        tuple((slot.spec.name, slot.spec, bool(slot.spec.shape)) for slot in pack.slots),
        tuple(
            (slot.spec.name, slot.start, slot.stop, slot.spec.shape if len(slot.spec.shape) > 1 else None)
            for slot in pack.slots
            if slot.spec.shape
        ),
    )
    for pack in _PACKS
)


def _flat(value: Any, spec: FieldSpec) -> np.ndarray:
    """``value`` checked against ``spec`` (shape, kind, count range) and flattened; or ConfigError."""
    if type(value) is np.ndarray and value.dtype == spec.dtype and value.shape == spec.shape:
        return value if value.ndim == 1 else value.reshape(-1)
    raw = np.asarray(value)
    if raw.shape != spec.shape:
        raise ConfigError(f"StepRecord.{spec.name} must have shape {spec.shape}, got {raw.shape}")
    if raw.dtype != spec.dtype:
        kind = raw.dtype.kind
        if kind not in "biuf":
            raise ConfigError(f"StepRecord.{spec.name} must be real numbers, got dtype {raw.dtype}")
        # Casting to a narrower integer would wrap around: check the values first.
        if spec.dtype.kind == "u" and not (
            np.all(raw == np.round(raw)) and raw.min() >= 0 and raw.max() <= FULL_SCALE_COUNTS
        ):
            raise ConfigError(
                f"StepRecord.{spec.name} must hold whole counts in 0…{FULL_SCALE_COUNTS}, "
                f"got {raw.min()}…{raw.max()}"
            )
    return raw.reshape(-1) if raw.ndim > 1 else raw


@dataclass(frozen=True, eq=False)
class StepRecord:
    """One control step of an episode. Shapes and units are those of :data:`STEP_FIELDS`.

    Arrays are copied on construction (a caller may pass views of simulator
    buffers that change on the next step) and made read-only. Values other
    than the shape, dtype and count range are stored as given: NaN in a joint
    state is worth recording when a simulation diverges; ``contact_point_palm``
    uses NaN for "no contact" by convention.

    Attributes:
        t_s: simulation time [s], finite.
        q_cmd, q, qd, tau: (16,) commanded / measured joint positions [rad],
            velocities [rad/s], applied torques [N m]; joints index 0–3,
            middle 4–7, ring 8–11, thumb 12–15.
        tactile_counts: (4, 8, 4) uint16 WTS-FT counts, pads index, middle,
            ring, thumb, indexed [pad, row, column].
        contact_point_palm: (4, 3) contact point per pad, palm frame [m].
        contact_force_n: (4,) contact force per pad [N].
        object_pos: (3,) object position, world frame [m].
        object_quat: (4,) object orientation w x y z, world frame.
        object_vel: (6,) object linear [m/s] then angular [rad/s] velocity, world frame.
    """

    t_s: float
    q_cmd: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    tau: np.ndarray
    tactile_counts: np.ndarray
    contact_point_palm: np.ndarray
    contact_force_n: np.ndarray
    object_pos: np.ndarray
    object_quat: np.ndarray
    object_vel: np.ndarray
    _packed: tuple[np.ndarray, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        try:
            t_s = float(self.t_s)
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"StepRecord.t_s must be a number [s], got {self.t_s!r}") from exc
        if not math.isfinite(t_s):
            raise ConfigError(f"StepRecord.t_s must be finite, got {t_s}")
        object.__setattr__(self, "t_s", t_s)
        # The packed rows are the record's own copy; the array fields are read-only views into them.
        packs = []
        for dtype, is_counts, inputs, views in _BUILD:
            parts = [_flat(getattr(self, name), spec) if shaped else (t_s,) for name, spec, shaped in inputs]
            row = np.concatenate(parts, dtype=dtype, casting="unsafe")
            if is_counts and row.max() > FULL_SCALE_COUNTS:
                names = ", ".join(name for name, _, _ in inputs)
                raise ConfigError(
                    f"StepRecord {names}: counts must lie in 0…{FULL_SCALE_COUNTS}, got {row.max()}"
                )
            row.flags.writeable = False
            for name, start, stop, shape in views:
                object.__setattr__(
                    self, name, row[start:stop] if shape is None else row[start:stop].reshape(shape)
                )
            packs.append(row)
        object.__setattr__(self, "_packed", tuple(packs))


def _check_episode_name(name: object) -> str:
    if not isinstance(name, str) or not name:
        raise ConfigError(f"episode name must be a non-empty string, got {name!r}")
    if "/" in name or "\x00" in name or name in (".", ".."):
        raise ConfigError(
            f"episode name {name!r} is not a valid HDF5 group name: it may not contain '/' or NUL "
            "nor be '.' or '..'"
        )
    return name


def _check_attrs(attrs: Mapping[str, Any] | None) -> dict[str, AttrValue]:
    """User attributes as plain Python scalars; ConfigError names the bad key."""
    if attrs is None:
        return {}
    if not isinstance(attrs, Mapping):
        raise ConfigError(f"attrs must be a mapping of str to str, int, float or bool, got {type(attrs)}")
    checked: dict[str, AttrValue] = {}
    for key, value in attrs.items():
        if not isinstance(key, str) or not key:
            raise ConfigError(f"attribute names must be non-empty strings, got {key!r}")
        if key in RESERVED_EPISODE_ATTRS:
            raise ConfigError(
                f"attribute {key!r} is written by the recorder; reserved names: {RESERVED_EPISODE_ATTRS}"
            )
        if isinstance(value, np.generic):
            value = value.item()
        if not isinstance(value, str | int | float | bool):
            raise ConfigError(
                f"attribute {key!r} must be a str, int, float or bool, got {type(value).__name__}"
            )
        checked[key] = value
    return checked


def _python_attrs(attrs: h5py.AttributeManager) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in attrs.items():
        if isinstance(value, np.generic):
            value = value.item()
        elif isinstance(value, bytes):
            value = value.decode()
        out[key] = value
    return out


def _check_schema(file: h5py.File, path: Path) -> None:
    version = file.attrs.get(SCHEMA_ATTR)
    if isinstance(version, bytes):
        version = version.decode()
    if version is None:
        raise StoreError(f"{path} is not a dexskill recording: its root has no {SCHEMA_ATTR!r} attribute")
    if version != SCHEMA_VERSION:
        raise StoreError(
            f"{path} has recording schema {version!r}; this dexskill reads {SCHEMA_VERSION!r} only"
        )


class Recorder:
    """Streams the steps of simulation episodes to an HDF5 file, one group per episode.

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
            recording; ``"w"`` creates or truncates it; ``"x"`` creates it and
            fails if it exists.

    Each episode group gets ``complete = False`` when it begins; ending it
    (``end_episode``, ``close`` or leaving the ``with`` block normally) writes
    ``n_steps`` and ``complete = True``. Leaving the block on an exception
    stores the steps so far with ``complete = False``. Read the file once the
    recorder is closed.
    """

    def __init__(self, path: str | Path, *, chunk_steps: int = 1000, mode: str = "a") -> None:
        if isinstance(chunk_steps, bool) or not isinstance(chunk_steps, int | np.integer):
            raise ConfigError(f"chunk_steps must be an integer, got {chunk_steps!r}")
        if not 1 <= chunk_steps <= _MAX_CHUNK_STEPS:
            raise ConfigError(f"chunk_steps must lie in 1…{_MAX_CHUNK_STEPS}, got {chunk_steps}")
        if mode not in _WRITE_MODES:
            raise ConfigError(f"mode must be one of {_WRITE_MODES}, got {mode!r}")
        self._path = Path(path)
        self._chunk_steps = int(chunk_steps)
        self._file: h5py.File | None = self._open(mode)
        # One (chunk_steps, width) buffer per dtype, allocated once and reused by every episode.
        self._buffers = tuple(np.empty((self._chunk_steps, p.width), dtype=p.dtype) for p in _PACKS)
        # Per field, a (chunk_steps, *shape) view of its columns, for append_values.
        self._field_views = tuple(
            self._buffers[slot.pack][:, slot.start : slot.stop].reshape(
                (self._chunk_steps, *slot.spec.shape), copy=False
            )
            for slot in _SLOTS
        )
        self._n_buffered = 0
        self._n_flushed = 0
        self._group: h5py.Group | None = None
        self._datasets: tuple[h5py.Dataset, ...] = ()

    def _open(self, mode: str) -> h5py.File:
        if mode == "x" and self._path.exists():
            raise ConfigError(f"{self._path} already exists; mode 'x' only creates new files (use 'a')")
        try:
            # No chunk cache: the recorder writes whole chunks once, so caching them only costs a copy.
            file = h5py.File(self._path, mode, track_order=True, rdcc_nbytes=0)
        except OSError as exc:
            raise StoreError(f"cannot open {self._path} as an HDF5 recording: {exc}") from exc
        if SCHEMA_ATTR not in file.attrs and len(file) == 0 and len(file.attrs) == 0:
            file.attrs[SCHEMA_ATTR] = SCHEMA_VERSION
            file.attrs["created_by"] = f"dexskill {__version__}"
            return file
        try:
            _check_schema(file, self._path)
        except StoreError:
            file.close()
            raise
        return file

    # ------------------------------------------------------------------ state

    @property
    def path(self) -> Path:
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
        return self._n_flushed + self._n_buffered

    @property
    def buffered_steps(self) -> int:
        """Steps held in memory, not yet written; never more than ``chunk_steps``."""
        return self._n_buffered

    @property
    def buffer_nbytes(self) -> int:
        """Bytes of the preallocated buffers; fixed for the recorder's life."""
        return sum(buffer.nbytes for buffer in self._buffers)

    def _require_file(self) -> h5py.File:
        if self._file is None:
            raise ConfigError(f"recorder for {self._path} is closed")
        return self._file

    # ------------------------------------------------------------------ episodes

    def begin_episode(self, name: str, *, attrs: Mapping[str, AttrValue] | None = None) -> None:
        """Start a new episode group ``name``; stored episodes are never overwritten.

        Raises ConfigError if an episode is open, the name is not a valid group
        name, it already exists in the file, or an attribute is not a str,
        int, float or bool.
        """
        file = self._require_file()
        if self._group is not None:
            raise ConfigError(
                f"episode {self.episode!r} is still open; call end_episode() before beginning {name!r}"
            )
        name = _check_episode_name(name)
        user_attrs = _check_attrs(attrs)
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
                    chunks=(self._chunk_steps, *spec.shape),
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
        except OSError as exc:
            raise StoreError(f"cannot create episode {name!r} in {self._path}: {exc}") from exc
        self._group = group
        self._datasets = tuple(datasets)
        self._n_buffered = 0
        self._n_flushed = 0

    def append(self, step: StepRecord) -> None:
        """Buffer one step; a full buffer of ``chunk_steps`` rows is written to the file."""
        if self._group is None:
            raise ConfigError("append() needs an open episode: call begin_episode(name) first")
        if not isinstance(step, StepRecord):
            raise ConfigError(f"append() takes a StepRecord, got {type(step).__name__}")
        i = self._n_buffered
        for buffer, row in zip(self._buffers, step._packed, strict=True):
            buffer[i] = row
        self._n_buffered = i + 1
        if self._n_buffered == self._chunk_steps:
            self._flush()

    def append_values(self, values: Sequence[float | np.ndarray]) -> None:
        """Buffer one step given as its field values in :data:`STEP_FIELDS` order, unchecked.

        The trusted fast path for a simulator's own, already valid state (the
        world records every control step): it writes the same rows as
        ``append(StepRecord(...))`` without building and validating a record.
        Values must already have each field's shape and dtype; anything else
        from outside the simulator goes through :meth:`append`.
        """
        if self._group is None:
            raise ConfigError("append_values() needs an open episode: call begin_episode(name) first")
        i = self._n_buffered
        for view, value in zip(self._field_views, values, strict=True):
            view[i] = value
        self._n_buffered = i + 1
        if self._n_buffered == self._chunk_steps:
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
        if self._n_buffered == self._chunk_steps:
            self._flush()

    def _flush(self) -> None:
        k = self._n_buffered
        if k == 0:
            return
        n = self._n_flushed
        full_chunk = k == self._chunk_steps
        try:
            for dataset, slot in zip(self._datasets, _SLOTS, strict=True):
                block = np.ascontiguousarray(self._buffers[slot.pack][:k, slot.start : slot.stop])
                dataset.resize(n + k, axis=0)
                if full_chunk and not slot.spec.compressed:
                    # A whole, aligned, unfiltered chunk: hand HDF5 the bytes, skipping its selection code.
                    dataset.id.write_direct_chunk((n,) + (0,) * len(slot.spec.shape), block)
                else:
                    dataset[n : n + k] = block.reshape(k, *slot.spec.shape)
            if self._file is not None:
                self._file.flush()
        except OSError as exc:
            raise StoreError(f"cannot write episode {self.episode!r} to {self._path}: {exc}") from exc
        self._n_flushed = n + k
        self._n_buffered = 0

    def end_episode(self, *, attrs: Mapping[str, AttrValue] | None = None) -> None:
        """Write the buffered steps and the final attributes, then close the episode group.

        Writes ``n_steps``, ``complete = True`` and ``attrs`` (e.g. ``ended_by``).
        """
        user_attrs = _check_attrs(attrs)
        if self._group is None:
            raise ConfigError("end_episode() needs an open episode: call begin_episode(name) first")
        self._finish(complete=True, user_attrs=user_attrs)

    def _finish(self, *, complete: bool, user_attrs: Mapping[str, AttrValue]) -> None:
        group = self._group
        assert group is not None
        try:
            self._flush()
            group.attrs["n_steps"] = self._n_flushed
            group.attrs["complete"] = complete
            for key, value in user_attrs.items():
                group.attrs[key] = value
        finally:
            self._group = None
            self._datasets = ()
            self._n_buffered = 0
            self._n_flushed = 0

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


# ---------------------------------------------------------------------- loading


@dataclass(frozen=True, eq=False)
class Episode:
    """A loaded episode: one read-only array per field of :data:`STEP_FIELDS`, first axis = step.

    ``attrs`` holds the episode group's attributes as Python scalars,
    including ``n_steps`` and ``complete``.
    """

    name: str
    attrs: dict[str, Any]
    t_s: np.ndarray
    q_cmd: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    tau: np.ndarray
    tactile_counts: np.ndarray
    contact_point_palm: np.ndarray
    contact_force_n: np.ndarray
    object_pos: np.ndarray
    object_quat: np.ndarray
    object_vel: np.ndarray

    def __post_init__(self) -> None:
        n = np.shape(self.t_s)[0] if np.ndim(self.t_s) == 1 else -1
        for spec in STEP_FIELDS:
            array = np.asarray(getattr(self, spec.name), dtype=spec.dtype)
            if n < 0 or array.shape != (n, *spec.shape):
                raise ConfigError(
                    f"Episode.{spec.name} must have shape (n_steps, *{spec.shape}) with n_steps "
                    f"from t_s, got {array.shape}"
                )
            array.flags.writeable = False
            object.__setattr__(self, spec.name, array)

    @property
    def n_steps(self) -> int:
        return int(self.t_s.shape[0])

    def __len__(self) -> int:
        return self.n_steps

    def step(self, i: int) -> StepRecord:
        """Step ``i`` as a StepRecord (for replay)."""
        if not -self.n_steps <= i < self.n_steps:
            raise ConfigError(f"step index must lie in 0…{self.n_steps - 1}, got {i}")
        return StepRecord(**{name: getattr(self, name)[i] for name in _FIELD_NAMES})


def _open_for_reading(path: str | Path) -> tuple[h5py.File, Path]:
    p = Path(path)
    if not p.is_file():
        raise StoreError(f"recording {p} does not exist or is not a file")
    try:
        file = h5py.File(p, "r")
    except OSError as exc:
        raise StoreError(f"{p} is not a readable HDF5 recording (corrupt or truncated?): {exc}") from exc
    try:
        _check_schema(file, p)
    except StoreError:
        file.close()
        raise
    return file, p


def _episode_names(file: h5py.File) -> list[str]:
    return [name for name, item in file.items() if isinstance(item, h5py.Group)]


def list_episodes(path: str | Path) -> list[str]:
    """Episode names in the recording, in the order they were recorded."""
    file, p = _open_for_reading(path)
    with file:
        try:
            return _episode_names(file)
        except (OSError, KeyError) as exc:
            raise StoreError(f"cannot read the episodes of {p}: {exc}") from exc


def load_episode(path: str | Path, name: str | None = None) -> Episode:
    """Read one episode; ``name=None`` reads the first (usually the only) one.

    Raises StoreError when the file is missing, not HDF5, truncated, of
    another schema, lacks the episode (the message lists those it holds) or a
    dataset has the wrong shape or dtype.
    """
    file, p = _open_for_reading(path)
    with file:
        try:
            names = _episode_names(file)
            if not names:
                raise StoreError(f"{p} holds no episodes")
            if name is None:
                name = names[0]
            elif name not in names:
                raise StoreError(f"no episode {name!r} in {p}; it holds: {', '.join(names)}")
            group = file[name]
            arrays: dict[str, np.ndarray] = {}
            for spec in STEP_FIELDS:
                dataset = group.get(spec.name)
                if not isinstance(dataset, h5py.Dataset):
                    raise StoreError(f"episode {name!r} in {p} has no dataset {spec.name!r}")
                if dataset.ndim != 1 + len(spec.shape) or dataset.shape[1:] != spec.shape:
                    raise StoreError(
                        f"episode {name!r} in {p}: {spec.name} has shape {dataset.shape}, "
                        f"expected (n_steps, *{spec.shape})"
                    )
                if dataset.dtype != spec.dtype:
                    raise StoreError(
                        f"episode {name!r} in {p}: {spec.name} has dtype {dataset.dtype}, "
                        f"expected {spec.dtype}"
                    )
                arrays[spec.name] = dataset[()]
            lengths = {field_name: a.shape[0] for field_name, a in arrays.items()}
            if len(set(lengths.values())) != 1:
                raise StoreError(f"episode {name!r} in {p}: datasets differ in length: {lengths}")
            attrs = _python_attrs(group.attrs)
        except (OSError, KeyError, RuntimeError) as exc:
            raise StoreError(f"cannot read episode {name!r} from {p} (corrupt?): {exc}") from exc
    return Episode(name=name, attrs=attrs, **arrays)
