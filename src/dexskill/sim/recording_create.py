"""The file a :class:`~dexskill.sim.Recorder` writes: a new recording, or an old one reopened.

A new file is built under a temporary name and renamed into place once its
header is on disk; an existing, closed recording is reopened to add episodes.
Both are in SWMR-write mode (unless the file predates it) with HDF5 1.10 format.
"""

from __future__ import annotations

import os
from pathlib import Path

import h5py

from dexskill import __version__
from dexskill.core.errors import ConfigError, StoreError
from dexskill.sim.recording_file import (
    SCHEMA_ATTR,
    SCHEMA_VERSION,
    open_checked,
    probe_metadata,
    read_superblock,
)
from dexskill.sim.recording_reader import inspect_recording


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
    superblock = read_superblock(path)
    # Files written before SWMR (superblock < 3) cannot enter it; they are still flushed as often.
    swmr = superblock is not None and superblock[0] >= 3
    flags = h5py.h5f.ACC_RDWR | (h5py.h5f.ACC_SWMR_WRITE if swmr else 0)
    probe_metadata(path, swmr=False)
    return open_checked(
        path,
        lambda: h5py.File(h5py.h5f.open(os.fsencode(path), flags, fapl=_write_fapl())),
        failure=f"cannot open {path} as an HDF5 recording",
    )


def open_for_writing(path: Path, *, mode: str, overwrite: bool) -> h5py.File:
    """The recording a writer opened with ``mode`` and ``overwrite`` writes to.

    Args:
        path: the recording file.
        mode: ``"a"`` creates the file or reopens a closed recording to add episodes,
            ``"w"`` creates or replaces it, ``"x"`` creates it only if missing.
        overwrite: replace whatever is at ``path`` instead of refusing it.

    Returns:
        The file, open in SWMR-write mode where its format allows.

    Raises:
        ConfigError: a file at ``path`` that ``mode`` and ``overwrite`` do not let it
            replace, or (mode ``"a"``) a recording its writer did not close.
        StoreError: the file cannot be created, or is not a readable recording.
    """
    if overwrite or mode != "a" or not path.exists():
        return _create_file(path, exclusive=mode == "x" and not overwrite)
    check_appendable(path, overwrite=overwrite)
    return _open_existing(path)


def check_appendable(path: Path, *, overwrite: bool) -> None:
    """Refuse, before any work, a file that a writer in mode ``"a"`` would refuse.

    A command that runs for a while first (a calibration, a simulation) calls this
    so that a wrong ``--record`` is named at once, not after the run.

    Args:
        path: the recording file.
        overwrite: the file will be replaced, so anything there is accepted.

    Raises:
        ConfigError: a recording its writer did not close.
        StoreError: a file that is not a readable recording.
    """
    if overwrite or not path.exists():
        return
    hint = "pass --overwrite (overwrite=True) to replace it, or choose another file"
    try:
        info = inspect_recording(path)
    except StoreError as exc:
        raise StoreError(f"{exc}; {hint}") from exc
    if not info.closed:
        raise ConfigError(
            f"{info.describe()}; it may still be being written, or its writer was killed: {hint}"
        )
