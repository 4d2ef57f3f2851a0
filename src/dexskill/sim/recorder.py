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
of a chunk write. A partial buffer is also written whenever ``flush_interval_s``
of wall time (0.5 s by default) has passed since the last write, so a crash
loses at most that much, whatever the chunk size. Only the tactile counts are compressed (gzip level 1 with
the shuffle filter): they are mostly zeros and shrink several-fold, whereas
float64 states barely compress and gzip on them would cost more than the
whole append budget (measured in ``docs/recording.md``).

Surviving a crash: a new file is written in HDF5's single-writer/multiple-reader
(SWMR) mode from its creation, file format 1.10. SWMR orders every metadata
write so that the file on disk is consistent at any moment; a writer killed
with SIGKILL therefore leaves a file that opens (with ``swmr=True``, which the
loader uses by itself) and holds every step written so far. The header and the
episode's datasets are written and flushed before the first step. A file left
so, or an episode that was never ended, is *incomplete*: the loader says so
(:func:`inspect_recording`, :attr:`Episode.note`). A new recorder refuses to
add to a file its writer did not close unless ``overwrite=True``.

Joint order everywhere is the Allegro URDF / CAN order: index 0–3, middle
4–7, ring 8–11, thumb 12–15; pads are index, middle, ring, thumb.
"""

from __future__ import annotations

import math
import os
import signal
import time
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import Any

import h5py
import numpy as np

from dexskill import __version__
from dexskill.core.config import as_float, as_int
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
_MAX_FLUSH_INTERVAL_S = 60.0
_DEFAULT_FLUSH_INTERVAL_S = 0.5
_now = time.monotonic

# HDF5 file format, superblock version 2 and later: byte 11 holds the file consistency flags.
_HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"
_FLAG_WRITE = 0x01
_FLAG_SWMR_WRITE = 0x04
_COMPRESSION: dict[str, Any] = {"compression": "gzip", "compression_opts": 1, "shuffle": True}
# A timed write into a compressed chunk recompresses all of it: keep that to about a millisecond.
_MAX_COMPRESSED_CHUNK_STEPS = 1000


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
    try:
        version = file.attrs.get(SCHEMA_ATTR)
    except (OSError, KeyError, RuntimeError, ValueError) as exc:  # h5py's verdicts on damaged metadata
        raise StoreError(f"{path} is not a readable dexskill recording (corrupt metadata: {exc})") from None
    if isinstance(version, bytes):
        version = version.decode()
    if version is None:
        raise StoreError(f"{path} is not a dexskill recording: its root has no {SCHEMA_ATTR!r} attribute")
    if version != SCHEMA_VERSION:
        raise StoreError(
            f"{path} has recording schema {version!r}; this dexskill reads {SCHEMA_VERSION!r} only"
        )


def _superblock(path: Path) -> tuple[int, int] | None:
    """(superblock version, file consistency flags) of an HDF5 file, or None if it does not start as one.

    The flags (HDF5 file format, superblock version 2 and later) are set while
    a writer holds the file and cleared when it closes it, so a set flag in a
    file nobody writes marks a writer that was killed.
    """
    try:
        with path.open("rb") as f:
            head = f.read(12)
    except OSError as exc:
        raise StoreError(f"cannot read {path}: {exc.strerror or exc}") from exc
    if len(head) < 12 or not head.startswith(_HDF5_SIGNATURE):
        return None
    version = head[8]
    return version, head[11] if version >= 2 else 0


@dataclass(frozen=True)
class EpisodeInfo:
    """What a recording holds of one episode.

    Attributes:
        name: the episode group's name.
        n_steps: steps stored, the common length of its datasets.
        complete: the episode was ended (``end_episode``, ``close``, a
            ``with`` block left normally); False when its writer was killed or
            raised before ending it.
    """

    name: str
    n_steps: int
    complete: bool


@dataclass(frozen=True)
class RecordingInfo:
    """The state of a recording file, read without loading its steps (:func:`inspect_recording`).

    Attributes:
        path: the file.
        closed: its writer closed it. False for the leftover of a writer that
            was killed or crashed (or one that is still writing).
        episodes: its episodes, in recording order.
    """

    path: Path
    closed: bool
    episodes: tuple[EpisodeInfo, ...]

    @property
    def complete(self) -> bool:
        """The writer closed the file and ended every episode."""
        return self.closed and all(episode.complete for episode in self.episodes)

    def describe(self) -> str:
        """One line: complete or not, and how many steps each episode holds."""
        parts = [
            f"{e.name!r} {e.n_steps} steps" + ("" if e.complete else " (incomplete)") for e in self.episodes
        ]
        held = ", ".join(parts) if parts else "no episodes"
        if self.complete:
            return f"{self.path}: complete recording, {held}"
        why = (
            "its writer did not close it (killed or crashed?)"
            if not self.closed
            else "an episode was not ended"
        )
        return f"{self.path}: incomplete recording, {why}; it holds {held}"


def _episode_length(group: h5py.Group) -> int:
    """Steps an episode holds: the shortest of its datasets (a killed writer may have grown some first)."""
    lengths = [
        group[spec.name].shape[0] for spec in STEP_FIELDS if isinstance(group.get(spec.name), h5py.Dataset)
    ]
    return min(lengths, default=0)


def inspect_recording(path: str | Path) -> RecordingInfo:
    """Whether a recording is complete, and how many steps each episode holds, without loading them.

    Raises StoreError when the file is missing, not HDF5, truncated or of
    another schema (as :func:`load_episode`).
    """
    file, p, closed = _open_for_reading(path)
    with file:
        try:
            episodes = tuple(
                EpisodeInfo(
                    name=name,
                    n_steps=_episode_length(file[name]),
                    complete=bool(file[name].attrs.get("complete", False)),
                )
                for name in _episode_names(file)
            )
        except (OSError, KeyError, RuntimeError) as exc:
            raise StoreError(f"cannot read the episodes of {p} (corrupt?): {exc}") from exc
    return RecordingInfo(path=p, closed=closed, episodes=episodes)


def _create_file(path: Path, *, exclusive: bool) -> h5py.File:
    """A new recording in SWMR-write mode at ``path``, its header written and flushed.

    The file is built under a temporary name and renamed into place once its
    header is on disk, so ``path`` never holds a file that does not open, and
    a file it replaces stays whole until then.
    """
    if exclusive and path.exists():
        raise ConfigError(
            f"{path} already exists; mode 'x' only creates new files (use 'a' to add episodes, "
            "or --overwrite / overwrite=True to replace it)"
        )
    partial = path.with_name(f".{path.name}.{os.getpid()}.partial")
    fcpl = h5py.h5p.create(h5py.h5p.FILE_CREATE)
    order = h5py.h5p.CRT_ORDER_TRACKED | h5py.h5p.CRT_ORDER_INDEXED
    fcpl.set_link_creation_order(order)
    fcpl.set_attr_creation_order(order)
    try:
        fid = h5py.h5f.create(
            os.fsencode(partial), h5py.h5f.ACC_TRUNC | h5py.h5f.ACC_SWMR_WRITE, fapl=_write_fapl(), fcpl=fcpl
        )
    except OSError as exc:
        raise StoreError(f"cannot create the HDF5 recording {path}: {exc}") from exc
    file = h5py.File(fid)
    try:
        file.attrs[SCHEMA_ATTR] = SCHEMA_VERSION
        file.attrs["created_by"] = f"dexskill {__version__}"
        file.flush()
        os.replace(partial, path)
    except OSError as exc:
        file.close()
        partial.unlink(missing_ok=True)
        raise StoreError(f"cannot create the HDF5 recording {path}: {exc}") from exc
    return file


def _write_fapl() -> h5py.h5p.PropFAID:
    """File access for writing: format 1.10 (the oldest with SWMR, read by HDF5 >= 1.10), no chunk cache."""
    fapl = h5py.h5p.create(h5py.h5p.FILE_ACCESS)
    fapl.set_libver_bounds(h5py.h5f.LIBVER_V110, h5py.h5f.LIBVER_V110)
    # No chunk cache: the recorder writes whole chunks, so caching them only costs a copy.
    fapl.set_cache(0, 521, 0, 0.75)
    return fapl


def _open_existing(path: Path) -> h5py.File:
    """An existing, closed recording opened to add episodes; in SWMR-write mode unless it predates it."""
    superblock = _superblock(path)
    # Files written before SWMR (superblock < 3) cannot enter it; they are still flushed as often.
    swmr = superblock is not None and superblock[0] >= 3
    flags = h5py.h5f.ACC_RDWR | (h5py.h5f.ACC_SWMR_WRITE if swmr else 0)
    _probe(path, swmr=False)
    try:
        file = h5py.File(h5py.h5f.open(os.fsencode(path), flags, fapl=_write_fapl()))
    except OSError as exc:
        raise StoreError(f"cannot open {path} as an HDF5 recording: {exc}") from exc
    try:
        _check_schema(file, path)
    except StoreError:
        file.close()
        raise
    return file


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
            recording; ``"w"`` creates or replaces it; ``"x"`` creates it and
            fails if it exists.
        overwrite: replace whatever is at ``path`` (as ``"w"``), instead of
            refusing a leftover that its writer did not close, a file that is
            not a recording, or (mode ``"x"``) any existing file.
        flush_interval_s: wall-clock time [s] after which the buffered steps
            are written even if the buffer is not full (0 … 60). The default,
            0.5 s, keeps what a crash loses under 1 s of steps.

    The file is created in SWMR mode and its header is on disk before the
    constructor returns; each episode's datasets are on disk before its first
    step. Each episode group gets ``complete = False`` when it begins; ending
    it (``end_episode``, ``close`` or leaving the ``with`` block normally)
    writes ``n_steps`` and ``complete = True``. Leaving the block on an
    exception stores the steps so far with ``complete = False``.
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
        self._file: h5py.File | None = self._open(mode, overwrite=overwrite)
        # One (chunk_steps, width) buffer per dtype, allocated once and reused by every episode.
        self._buffers = tuple(np.empty((self._chunk_steps, p.width), dtype=p.dtype) for p in _PACKS)
        # Per field, a (chunk_steps, *shape) view of its columns, for append_values.
        self._field_views = tuple(
            self._buffers[slot.pack][:, slot.start : slot.stop].reshape(
                (self._chunk_steps, *slot.spec.shape), copy=False
            )
            for slot in _SLOTS
        )
        # The buffer holds rows chunk_start … chunk_start + n_buffered - 1 of the episode, one
        # HDF5 chunk; the first n_written of them are already in the file.
        self._chunk_start = 0
        self._n_buffered = 0
        self._n_written = 0
        self._flush_due = 0.0
        self._group: h5py.Group | None = None
        self._datasets: tuple[h5py.Dataset, ...] = ()

    def _open(self, mode: str, *, overwrite: bool) -> h5py.File:
        path = self._path
        if overwrite or mode != "a" or not path.exists():
            return _create_file(path, exclusive=mode == "x" and not overwrite)
        hint = "pass --overwrite (overwrite=True) to replace it, or choose another file"
        try:
            info = inspect_recording(path)
        except StoreError as exc:
            raise StoreError(f"{exc}; {hint}") from exc
        if not info.closed:
            raise ConfigError(
                f"{info.describe()}; it may still be being written, or its writer was killed: {hint}"
            )
        return _open_existing(path)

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
        self._chunk_start = 0
        self._n_buffered = 0
        self._n_written = 0
        self._flush_due = _now() + self._flush_interval_s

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
        if self._n_buffered == self._chunk_steps or _now() >= self._flush_due:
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
            if k > w:
                whole = w == 0 and k == self._chunk_steps
                for dataset, slot in zip(self._datasets, _SLOTS, strict=True):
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


# ---------------------------------------------------------------------- loading


@dataclass(frozen=True, eq=False)
class Episode:
    """A loaded episode: one read-only array per field of :data:`STEP_FIELDS`, first axis = step.

    ``attrs`` holds the episode group's attributes as Python scalars,
    including ``n_steps`` and ``complete``. For an incomplete episode (its
    writer was killed or raised before ending it) ``attrs["n_steps"]`` is the
    number of steps the file holds, and :attr:`note` says so.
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

    @property
    def complete(self) -> bool:
        """The episode was ended by its recorder; False for what a killed or failed run left."""
        return bool(self.attrs.get("complete", False))

    @property
    def note(self) -> str | None:
        """None for a complete episode; otherwise one line saying what the file holds of it."""
        if self.complete:
            return None
        until = f", t_s up to {self.t_s[-1]:.3f} s" if self.n_steps else ""
        return (
            f"episode {self.name!r} is incomplete: its recorder never ended it (killed, crashed or "
            f"raised); it holds {self.n_steps} steps{until}"
        )

    def __len__(self) -> int:
        return self.n_steps

    def step(self, i: int) -> StepRecord:
        """Step ``i`` as a StepRecord (for replay)."""
        if not -self.n_steps <= i < self.n_steps:
            raise ConfigError(f"step index must lie in 0…{self.n_steps - 1}, got {i}")
        return StepRecord(**{name: getattr(self, name)[i] for name in _FIELD_NAMES})


PROBE_TIMEOUT_S = 5.0
"""How long the probe (:func:`_probe`) may take over a recording's metadata before it counts as corrupt [s].

A sound file takes milliseconds, even a long run's."""


def _touch(file: h5py.File) -> None:
    """Read every attribute and dataset header, and each dataset's first and last row."""
    dict(file.attrs.items())
    for group in file.values():
        dict(group.attrs.items())
        if isinstance(group, h5py.Group):
            for dataset in group.values():
                dict(dataset.attrs.items())
                if isinstance(dataset, h5py.Dataset) and dataset.ndim and dataset.shape[0]:
                    _ = dataset[0], dataset[-1]  # the reads are the point


def _probe(path: Path, *, swmr: bool, timeout_s: float = PROBE_TIMEOUT_S) -> None:
    """Read the file's metadata in a forked child before this process touches it.

    libhdf5 loops without end on some corrupt files (a damaged attribute
    message, found by the fuzz tests), inside C where no signal reaches it. The
    child takes that risk: if it has not finished in ``timeout_s``, or HDF5
    crashed it, the file is refused with `StoreError` and this process never
    opens it. A sound file costs a few milliseconds. Where ``os.fork`` is
    missing, the probe is skipped.
    """
    if not hasattr(os, "fork"):
        return
    with warnings.catch_warnings():
        # Python >= 3.12 warns that forking a threaded process may deadlock; the child
        # only calls HDF5, and h5py's global lock is held across the fork, so no
        # other thread is inside it.
        warnings.filterwarnings("ignore", category=DeprecationWarning, message=".*fork")
        with h5py._objects.phil:
            pid = os.fork()
    if pid == 0:  # the child: read, report by exit code, never return into the caller
        code = 1
        try:
            with h5py.File(path, "r", swmr=swmr) as file:
                _touch(file)
            code = 0
        finally:
            os._exit(code)
    deadline = time.monotonic() + timeout_s
    while True:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            break
        if time.monotonic() > deadline:
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
            raise StoreError(
                f"{path}: the HDF5 library did not finish reading its metadata in {timeout_s:g} s; "
                "the file is corrupt and was not opened"
            )
        time.sleep(0.002)
    if os.WIFSIGNALED(status):
        name = signal.Signals(os.WTERMSIG(status)).name
        raise StoreError(
            f"{path}: reading its metadata crashed the HDF5 library ({name}); the file is corrupt"
        )


def _open_for_reading(path: str | Path) -> tuple[h5py.File, Path, bool]:
    """The recording open read-only, its path, and whether its writer closed it."""
    p = Path(path)
    if not p.is_file():
        raise StoreError(f"recording {p} does not exist or is not a file")
    superblock = _superblock(p)
    flags = 0 if superblock is None else superblock[1]
    if flags & _FLAG_WRITE and not flags & _FLAG_SWMR_WRITE:
        raise StoreError(
            f"{p} is held by a writer outside SWMR mode (still running, or killed); HDF5 cannot "
            f"read it until that writer closes it (`h5clear -s {p}` clears a dead writer's mark)"
        )
    # A writer in SWMR mode, running or killed, leaves a file that opens as an SWMR reader.
    _probe(p, swmr=bool(flags & _FLAG_SWMR_WRITE))
    try:
        file = h5py.File(p, "r", swmr=bool(flags & _FLAG_SWMR_WRITE))
    except OSError as exc:
        raise StoreError(f"{p} is not a readable HDF5 recording (corrupt or truncated?): {exc}") from exc
    try:
        _check_schema(file, p)
    except StoreError:
        file.close()
        raise
    return file, p, not flags & (_FLAG_WRITE | _FLAG_SWMR_WRITE)


def _episode_names(file: h5py.File) -> list[str]:
    return [name for name, item in file.items() if isinstance(item, h5py.Group)]


def list_episodes(path: str | Path) -> list[str]:
    """Episode names in the recording, in the order they were recorded."""
    file, p, _ = _open_for_reading(path)
    with file:
        try:
            return _episode_names(file)
        except (OSError, KeyError) as exc:
            raise StoreError(f"cannot read the episodes of {p}: {exc}") from exc


def load_episode(path: str | Path, name: str | None = None) -> Episode:
    """Read one episode; ``name=None`` reads the first (usually the only) one.

    An incomplete episode (``complete = False``: a writer killed, crashed or
    raised before ending it) loads as the steps the file holds, the shortest of
    its datasets, and :attr:`Episode.note` says so; :func:`inspect_recording`
    tells the same without loading.

    Raises StoreError when the file is missing, not HDF5, truncated, of
    another schema, lacks the episode (the message lists those it holds) or a
    dataset has the wrong shape or dtype (or, in a complete episode, length).
    """
    file, p, _ = _open_for_reading(path)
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
            attrs = _python_attrs(group.attrs)
            if not attrs.get("complete", False):
                # A killed writer may have grown some datasets before the others.
                n = min(lengths.values())
                arrays = {field_name: a[:n] for field_name, a in arrays.items()}
                attrs["n_steps"] = n
            elif len(set(lengths.values())) != 1:
                raise StoreError(f"episode {name!r} in {p}: datasets differ in length: {lengths}")
        except (OSError, KeyError, RuntimeError) as exc:
            raise StoreError(f"cannot read episode {name!r} from {p} (corrupt?): {exc}") from exc
    return Episode(name=name, attrs=attrs, **arrays)
