"""The skill store's SQLite file: opening it safely, its schema and the migrations.

A store is marked by ``PRAGMA application_id`` and versioned by ``PRAGMA
user_version``. `MIGRATIONS[i]` takes a file from version i to i + 1, inside
one write transaction, so a store is never left half migrated.
"""

from __future__ import annotations

import os
import sqlite3
import struct
import time
from pathlib import Path

from dexskill.core.errors import StoreError

APPLICATION_ID = 0x44585331
"""``PRAGMA application_id`` of a dexskill skill store ("DXS1")."""

PAGE_SIZE = 16384
"""The page size of a new store [bytes], not SQLite's 4096: a skill's blob (about 360 KB) spans a
quarter as many overflow pages, each one frame in the log and one write when it is copied into the
file, while the rows of a put (a name, a skill, its tags and their index) dirty only a few pages.
A store keeps the page size it was created with."""

WAL_CHECKPOINT_BYTES = 16 * 2**20
"""Checkpoint the write-ahead log into the file once this much has been written to it (16 MB), not
SQLite's 1000 pages: each checkpoint ends in an fsync. A store's own thread does it
(`store_checkpoint.Checkpointer`); the writer itself only past `WAL_FALLBACK_BYTES`."""

WAL_FALLBACK_BYTES = 4 * WAL_CHECKPOINT_BYTES
"""SQLite's automatic checkpoint, by the committing writer, once the log holds this much (64 MB):
for a connection without the thread, or a thread that falls behind."""

BUSY_TIMEOUT_S = 60.0
"""How long a writer waits for another process's write transaction before giving up [s]."""

MIGRATIONS: list[tuple[str, ...]] = [
    (  # 0 -> 1: the first schema
        """CREATE TABLE names (
            name TEXT PRIMARY KEY,
            last_version INTEGER NOT NULL)""",
        """CREATE TABLE skills (
            id INTEGER PRIMARY KEY,
            name TEXT NOT NULL REFERENCES names(name),
            version INTEGER NOT NULL,
            created TEXT NOT NULL,
            hash TEXT NOT NULL,
            meta TEXT NOT NULL,
            UNIQUE (name, version))""",
        """CREATE TABLE tags (
            skill_id INTEGER NOT NULL REFERENCES skills(id) ON DELETE CASCADE,
            key TEXT NOT NULL,
            value TEXT NOT NULL,
            PRIMARY KEY (skill_id, key)) WITHOUT ROWID""",
        "CREATE INDEX tags_by_value ON tags (key, value, skill_id)",
        """CREATE TABLE blobs (
            skill_id INTEGER PRIMARY KEY REFERENCES skills(id) ON DELETE CASCADE,
            arrays BLOB NOT NULL)""",
        f"PRAGMA application_id = {APPLICATION_ID}",
    ),
    (  # 1 -> 2: the hand motion the assistant recognises a skill by (skills/motion_model.py)
        """CREATE TABLE motions (
            skill_id INTEGER PRIMARY KEY REFERENCES skills(id) ON DELETE CASCADE,
            updated TEXT NOT NULL,
            arrays BLOB NOT NULL)""",
    ),
]
"""Migration steps, from version 0 (an empty file) upwards; the schema version is ``len(MIGRATIONS)``."""

_SQLITE_MAGIC = b"SQLite format 3\x00"


def schema_version() -> int:
    """The schema version this code writes (the number of migration steps)."""
    return len(MIGRATIONS)


def check_file(path: Path) -> None:
    """Refuse a file that is not SQLite, or one cut short, before SQLite sees it.

    SQLite opens a truncated file and fails only when a query reaches a missing
    page; the header's page count (when valid) tells it at once. A file with a
    write-ahead log beside it is left to SQLite's recovery, since a checkpoint
    killed half way may leave the main file short of what its log restores.

    Args:
        path: the store; a missing or empty file is fine (it is created).

    Raises:
        StoreError: a folder, not a SQLite file, or shorter than its header says.
    """
    if path.is_dir():
        raise StoreError(f"{path}: is a folder; the skill store must be a file (--db PATH or DEXSKILL_DB)")
    if not path.exists():
        return
    try:
        size = path.stat().st_size
        with path.open("rb") as f:
            header = f.read(100)
    except OSError as exc:
        raise StoreError(f"{path}: cannot read the skill store: {exc.strerror or exc}") from None
    if size == 0:
        return
    if len(header) < 100 or not header.startswith(_SQLITE_MAGIC):
        raise StoreError(f"{path}: not a SQLite file, so not a dexskill skill store")
    (page_size,) = struct.unpack_from(">H", header, 16)
    page_size = 65536 if page_size == 1 else page_size
    change_counter, n_pages = struct.unpack_from(">II", header, 24)
    (valid_for,) = struct.unpack_from(">I", header, 92)
    wal = path.with_name(path.name + "-wal")
    has_log = wal.exists() and wal.stat().st_size > 0
    if valid_for == change_counter and not has_log and size < n_pages * page_size:
        raise StoreError(
            f"{path}: the skill store is truncated ({size} bytes, its header says {n_pages * page_size})"
        )


def connect(path: Path) -> sqlite3.Connection:
    """Open (creating or migrating) a skill store.

    The connection is in autocommit mode (the store opens its own transactions),
    with WAL journaling, ``synchronous = NORMAL`` (a commit survives a killed
    process; a power cut may lose the last commits but never corrupts), foreign
    keys on and a busy timeout of `BUSY_TIMEOUT_S`.

    Args:
        path: the store's file; its folder is created.

    Returns:
        The connection.

    Raises:
        StoreError: the file is not SQLite, truncated, a SQLite file of something else,
            of a newer schema than this code's, or cannot be opened.
    """
    check_file(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        reason = exc.strerror or exc
        raise StoreError(f"{path.parent}: cannot create the skill store's folder: {reason}") from None
    conn: sqlite3.Connection | None = None
    try:
        conn = sqlite3.connect(path, timeout=BUSY_TIMEOUT_S, isolation_level=None)
        conn.execute(f"PRAGMA busy_timeout = {int(BUSY_TIMEOUT_S * 1000)}")
        conn.execute("PRAGMA foreign_keys = ON")
        _set_up(conn, path)
    except sqlite3.DatabaseError as exc:
        if conn is not None:
            conn.close()
        raise StoreError(f"{path}: cannot open the skill store: {exc}{_os_hint(path)}") from None
    except StoreError:
        if conn is not None:
            conn.close()
        raise
    return conn


_FULL_DISK_BYTES = 1 << 20
"""Free space below which a failed open is put down to a full disk [B]."""


def _os_hint(path: Path) -> str:
    """What the folder says about a failed open, which SQLite's own message hides.

    A full disk reads as "cannot commit - no transaction is active" (the shared-memory
    file beside the store could not grow), a read-only folder as "unable to open
    database file" (WAL mode must write that file even to read).
    """
    try:
        stats = os.statvfs(path.parent)
    except OSError:
        return ""
    if stats.f_flag & os.ST_RDONLY or not os.access(path.parent, os.W_OK):
        return f" (its folder is read-only; SQLite needs to write {path.name}-wal and -shm beside it)"
    if stats.f_bavail * stats.f_frsize < _FULL_DISK_BYTES:
        return f" (the disk holding it is full: {stats.f_bavail * stats.f_frsize} bytes free)"
    return ""


def _set_up(conn: sqlite3.Connection, path: Path) -> None:
    """Check the file, switch it to WAL and migrate it, retrying while another process holds it.

    SQLite answers "database is locked" at once, without its busy handler, when two
    processes open a new file together and one switches the journal to WAL while the
    other reads; the switch is retried until `BUSY_TIMEOUT_S`.
    """
    deadline = time.monotonic() + BUSY_TIMEOUT_S
    delay_s = 0.005
    while True:
        try:
            _check_kind(conn, path)
            conn.execute(f"PRAGMA page_size = {PAGE_SIZE}")  # takes effect on a new file only
            conn.execute("PRAGMA journal_mode = WAL")
            conn.execute("PRAGMA synchronous = NORMAL")
            page_size = int(conn.execute("PRAGMA page_size").fetchone()[0])
            conn.execute(f"PRAGMA wal_autocheckpoint = {WAL_FALLBACK_BYTES // page_size}")
            _migrate(conn, path)
            return
        except sqlite3.OperationalError as exc:
            if ("locked" not in str(exc) and "busy" not in str(exc)) or time.monotonic() > deadline:
                raise
            time.sleep(delay_s)
            delay_s = min(2 * delay_s, 0.2)


def _check_kind(conn: sqlite3.Connection, path: Path) -> int:
    """The file's schema version; refuse a foreign or newer file.

    The header and the table list are read in one read transaction: read one at a time,
    another process's first migration could commit between them, and its tables would
    show beside the blank header read before it (a new store taken for a foreign file).
    """
    if conn.in_transaction:
        return _read_kind(conn, path)
    conn.execute("BEGIN")
    try:
        return _read_kind(conn, path)
    finally:
        conn.execute("COMMIT")


def _read_kind(conn: sqlite3.Connection, path: Path) -> int:
    app_id = conn.execute("PRAGMA application_id").fetchone()[0]
    version = conn.execute("PRAGMA user_version").fetchone()[0]
    if app_id == APPLICATION_ID:
        if version > schema_version():
            raise StoreError(
                f"{path}: skill store schema version {version} is newer than this dexskill's "
                f"({schema_version()}); upgrade dexskill to open it"
            )
        return int(version)
    tables = [row[0] for row in conn.execute("SELECT name FROM sqlite_master WHERE type = 'table'")]
    if app_id == 0 and version == 0 and not tables:
        return 0
    what = f"tables {', '.join(sorted(tables))}" if tables else f"application_id {app_id}"
    raise StoreError(f"{path}: a SQLite file but not a dexskill skill store ({what})")


def _migrate(conn: sqlite3.Connection, path: Path) -> None:
    if _check_kind(conn, path) == schema_version():
        return
    conn.execute("BEGIN IMMEDIATE")
    try:
        version = _check_kind(conn, path)  # another process may have migrated it meanwhile
        for step in MIGRATIONS[version:]:
            for statement in step:
                conn.execute(statement)
        conn.execute(f"PRAGMA user_version = {schema_version()}")
        conn.execute("COMMIT")
    except BaseException:
        conn.execute("ROLLBACK")
        raise
