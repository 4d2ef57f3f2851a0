"""The skill database: versioned skills in one SQLite file, found by name and tags.

A skill is addressed as ``name@version``; a bare ``name`` means its latest
version. Versions count up from 1 per name and are never reused, even after a
delete. Putting the same content and tags as a name's latest version adds
nothing. docs/skills.md describes the file, its guarantees and the CLI.
"""

from __future__ import annotations

import contextlib
import functools
import json
import os
import sqlite3
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
import platformdirs

from dexskill.core.errors import ConfigError, StoreError
from dexskill.core.io import check_name, output_file
from dexskill.skills.skill_file import SkillFile, read_skill_file, write_skill_file
from dexskill.skills.store_checkpoint import Checkpointer
from dexskill.skills.store_parts import (
    SkillParts,
    canonical_json,
    check_array,
    check_parts,
    check_tags,
    pack_arrays,
    unpack_arrays,
)
from dexskill.skills.store_schema import connect

DB_ENV = "DEXSKILL_DB"
"""The environment variable that overrides the default store location."""


def default_db_path() -> Path:
    """The per-user store: ``platformdirs.user_data_dir("dexskill")/skills.sqlite``."""
    return Path(platformdirs.user_data_dir("dexskill")) / "skills.sqlite"


def db_path(explicit: str | Path | None = None) -> Path:
    """Where the store is: ``explicit`` (``--db``), else ``$DEXSKILL_DB``, else `default_db_path`.

    Args:
        explicit: a path the user gave, or None.

    Returns:
        The store's path.
    """
    if explicit is not None:
        return Path(explicit)
    env = os.environ.get(DB_ENV)
    return Path(env) if env else default_db_path()


_MAX_VERSION = 2**63 - 1
"""The largest version a reference may name: SQLite's largest integer."""


def _short_ref(ref: str) -> str:
    text = repr(ref)
    return text if len(text) <= 60 else text[:57] + "..."


def parse_ref(ref: str) -> tuple[str, int | None]:
    """Split ``name@version`` (or a bare ``name``) into the name and the version.

    Args:
        ref: the reference.

    Returns:
        (name, version), version None for a bare name (the latest).

    Raises:
        ConfigError: the name is not allowed or the version is not a whole number ≥ 1.
    """
    name, at, version_text = ref.partition("@")
    check_name(name, what="skill name")
    if not at:
        return name, None
    # The length first: int() refuses more than 4300 digits, and SQLite integers end at 2**63 - 1.
    digits = version_text.isdigit() and version_text.isascii() and len(version_text) <= 19
    if not (digits and 1 <= int(version_text) <= _MAX_VERSION):
        raise ConfigError(
            f"skill {_short_ref(ref)}: the version after '@' must be a whole number >= 1 "
            f"(at most {_MAX_VERSION}; write name@version, or a bare name for the latest)"
        )
    return name, int(version_text)


@dataclass(frozen=True)
class StoredSkill:
    """One version of a skill as the store lists it, without its arrays.

    Attributes:
        name: the skill's name.
        version: its version (1, 2, ... per name).
        hash: sha256 (hex) of its meta and arrays.
        created: when this version was stored, ISO 8601 in UTC.
        meta_json: the JSON document as canonical text; `meta` parses it when first read,
            so that a query returns its rows without parsing every document.
        tags: key → value.
        added: whether the `SkillStore.put` that returned it stored it (False: the
            latest version already had this content and these tags).
    """

    name: str
    version: int
    hash: str
    created: str
    meta_json: str = field(repr=False)
    tags: dict[str, str]
    added: bool = field(default=False, compare=False)

    @functools.cached_property
    def meta(self) -> dict[str, Any]:
        """The JSON document (with ``summary`` and ``provenance``)."""
        meta: dict[str, Any] = json.loads(self.meta_json)
        return meta

    @property
    def ref(self) -> str:
        """``name@version``."""
        return f"{self.name}@{self.version}"

    @property
    def summary(self) -> dict[str, Any]:
        """``meta["summary"]``: duration, phases, path length, rotation, total normal force."""
        summary: dict[str, Any] = self.meta["summary"]
        return summary

    def to_json(self) -> dict[str, Any]:
        """The document of ``skill show --json``: the summary with the store's own fields."""
        s = self.summary
        return {
            "name": self.name,
            "version": self.version,
            "duration_s": s["duration_s"],
            "hash": self.hash,
            "phases": s["phases"],
            "object_path_length_m": s["object_path_length_m"],
            "object_rotation_deg": s["object_rotation_deg"],
            "total_normal_n": s["total_normal_n"],
            "tags": self.tags,
        }


@dataclass(frozen=True)
class SkillData:
    """One version of a skill with its arrays: what a skill model is built from.

    Attributes:
        stored: its row.
        arrays: name → array, in name order.
    """

    stored: StoredSkill
    arrays: dict[str, np.ndarray]

    @property
    def meta(self) -> dict[str, Any]:
        """The JSON document."""
        return self.stored.meta

    @property
    def tags(self) -> dict[str, str]:
        """key → value."""
        return self.stored.tags

    def to_json(self) -> dict[str, Any]:
        """`StoredSkill.to_json` with each array's dtype and shape."""
        arrays = {n: {"dtype": str(a.dtype), "shape": list(a.shape)} for n, a in self.arrays.items()}
        return {**self.stored.to_json(), "arrays": arrays}


_COLUMNS = "s.id, s.name, s.version, s.hash, s.created, s.meta"
_HAS_TAG = "s.id IN (SELECT skill_id FROM tags WHERE key = ? AND value = ?)"
"""A tag filter that SQLite answers from the (key, value) index, not by probing every skill (8x faster)."""


class SkillStore:
    """A skill database in one SQLite file, created on first use.

    Safe for several processes at once: every write is one transaction (or one
    per `batch`), and a writer waits for another's up to
    `store_schema.BUSY_TIMEOUT_S`. A process killed at any moment loses only its
    uncommitted transaction. One store object belongs to one thread.

    Args:
        path: the store's file (see `db_path`).

    Raises:
        StoreError: the file is not a dexskill store, is damaged or truncated, or has a newer schema.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self._conn = connect(self.path)
        self._depth = 0
        self._logged_bytes = 0  # the open transaction's blobs and metas: what it puts in the log
        self._checkpointer = Checkpointer(self.path)

    def close(self) -> None:
        """Close the connection (the object is unusable afterwards), after a checkpoint under way."""
        self._checkpointer.close()
        self._conn.close()

    def __enter__(self) -> SkillStore:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    @contextlib.contextmanager
    def _guard(self) -> Iterator[None]:
        try:
            yield
        except sqlite3.DatabaseError as exc:
            raise StoreError(f"{self.path}: the skill store failed: {exc}") from None

    @contextlib.contextmanager
    def batch(self) -> Iterator[None]:
        """One write transaction around many puts (a bulk import): all of them commit, or none.

        Yields:
            Nothing; puts inside the block join its transaction.

        Raises:
            StoreError: SQLite failed (the transaction is rolled back).
        """
        with self._guard():
            if self._depth == 0:
                self._conn.execute("BEGIN IMMEDIATE")
            self._depth += 1
            try:
                yield
            except BaseException:
                self._depth -= 1
                if self._depth == 0:
                    self._logged_bytes = 0
                    self._conn.execute("ROLLBACK")
                raise
            self._depth -= 1
            if self._depth == 0:
                self._conn.execute("COMMIT")
                self._checkpointer.wrote(self._logged_bytes)
                self._logged_bytes = 0

    def __len__(self) -> int:
        """The number of stored versions, of all names."""
        with self._guard():
            return int(self._conn.execute("SELECT count(*) FROM skills").fetchone()[0])

    def put(
        self,
        name: str,
        meta: Mapping[str, Any],
        arrays: Mapping[str, np.ndarray],
        tags: Mapping[str, str] | None = None,
        *,
        motion: Mapping[str, np.ndarray] | None = None,
    ) -> StoredSkill:
        """Store a new version of ``name``, unless its latest version already holds exactly this.

        Args:
            name: the skill's name (letters, digits, ``.``, ``_``, ``-``; no ``@``).
            meta: the JSON document with ``summary`` and ``provenance`` (docs/skills.md).
            arrays: name → numpy array (float64, int64, uint8 or bool; any shape).
            tags: key → value (task, object, user, hand, and free pairs).
            motion: the arrays of the skill's hand motion (``MotionModel.to_arrays``), stored
                with the version in the same transaction (and replacing the latest version's when
                that already holds this skill).

        Returns:
            The stored version (``added`` False when it was already there).

        Raises:
            ConfigError: a name, a meta field, an array or a tag is not allowed.
            StoreError: SQLite failed.
        """
        check_name(name, what="skill name")
        parts = check_parts(meta, arrays, tags or {})
        motion_blob = (
            None if motion is None else pack_arrays({k: check_array(k, v) for k, v in motion.items()})
        )
        with self.batch():
            stored = self._put_parts(name, parts)
            if motion_blob is not None:
                self._set_motion(name, stored.version, motion_blob)
        return stored

    def _set_motion(self, name: str, version: int, blob: bytes) -> None:
        row = self._conn.execute(
            "SELECT id FROM skills WHERE name = ? AND version = ?", (name, version)
        ).fetchone()
        updated = datetime.now(UTC).isoformat(timespec="seconds")
        self._conn.execute(
            "INSERT INTO motions (skill_id, updated, arrays) VALUES (?, ?, ?) "
            "ON CONFLICT (skill_id) DO UPDATE SET updated = excluded.updated, arrays = excluded.arrays",
            (row[0], updated, blob),
        )
        self._logged_bytes += len(blob)

    def set_motion(self, ref: str, motion: Mapping[str, np.ndarray]) -> StoredSkill:
        """Store (or replace) the hand motion of ``name@version``, or of the latest version of ``name``.

        Args:
            ref: the skill.
            motion: the motion's arrays.

        Returns:
            The version it went to.

        Raises:
            ConfigError: ``ref`` or an array is not allowed.
            StoreError: no such skill, or SQLite failed.
        """
        blob = _pack_motion(motion)
        with self.batch():
            _, stored = self._resolve(ref)
            self._set_motion(stored.name, stored.version, blob)
        return stored

    def motion(self, ref: str) -> dict[str, np.ndarray] | None:
        """The hand motion stored with a version (None if it has none).

        Args:
            ref: ``name@version``, or ``name`` for the latest version.

        Returns:
            The motion's arrays, or None.

        Raises:
            ConfigError: ``ref`` is not a valid reference.
            StoreError: no such skill, or its motion is damaged.
        """
        with self._guard():
            skill_id, stored = self._resolve(ref)
            row = self._conn.execute("SELECT arrays FROM motions WHERE skill_id = ?", (skill_id,)).fetchone()
        return None if row is None else unpack_arrays(row[0], source=f"{self.path} motion of {stored.ref}")

    def motions(self) -> dict[str, tuple[StoredSkill, dict[str, np.ndarray]]]:
        """The hand motion of each name's latest version that has one, for the recogniser.

        Returns:
            Name → (the version, its motion's arrays), in name order.

        Raises:
            StoreError: a motion is damaged, or SQLite failed.
        """
        with self._guard():
            rows = self._conn.execute(
                "SELECT s.name, s.version, m.arrays FROM motions m JOIN skills s ON s.id = m.skill_id "
                "WHERE s.version = (SELECT max(t.version) FROM skills t JOIN motions n ON n.skill_id = t.id "
                "WHERE t.name = s.name) ORDER BY s.name"
            ).fetchall()
            out = {}
            for name, version, blob in rows:
                stored = self._rows("WHERE s.name = ? AND s.version = ?", (name, version))[0]
                out[name] = (stored, unpack_arrays(blob, source=f"{self.path} motion of {stored.ref}"))
        return out

    def _put_parts(self, name: str, parts: SkillParts) -> StoredSkill:
        blob = pack_arrays(parts.arrays)  # before the transaction: hold the write lock briefly
        meta_text = canonical_json(parts.meta)
        with self.batch():
            latest = self._rows("WHERE s.name = ? ORDER BY s.version DESC LIMIT 1", (name,))
            if latest and latest[0].hash == parts.hash and latest[0].tags == parts.tags:
                return latest[0]
            row = self._conn.execute("SELECT last_version FROM names WHERE name = ?", (name,)).fetchone()
            version = 1 if row is None else int(row[0]) + 1
            self._conn.execute(
                "INSERT INTO names (name, last_version) VALUES (?, ?) "
                "ON CONFLICT (name) DO UPDATE SET last_version = excluded.last_version",
                (name, version),
            )
            created = datetime.now(UTC).isoformat(timespec="seconds")
            cursor = self._conn.execute(
                "INSERT INTO skills (name, version, created, hash, meta) VALUES (?, ?, ?, ?, ?)",
                (name, version, created, parts.hash, meta_text),
            )
            skill_id = cursor.lastrowid
            self._conn.executemany(
                "INSERT INTO tags (skill_id, key, value) VALUES (?, ?, ?)",
                [(skill_id, k, v) for k, v in parts.tags.items()],
            )
            self._conn.execute("INSERT INTO blobs (skill_id, arrays) VALUES (?, ?)", (skill_id, blob))
            self._logged_bytes += len(blob) + len(meta_text)
        return StoredSkill(name, version, parts.hash, created, meta_text, parts.tags, added=True)

    def _rows(self, where: str, params: tuple[Any, ...]) -> list[StoredSkill]:
        """The rows matching ``where`` (SQL over ``skills s``), with their tags."""
        rows = self._conn.execute(f"SELECT {_COLUMNS} FROM skills s {where}", params).fetchall()
        if not rows:
            return []
        tags: dict[int, dict[str, str]] = {row[0]: {} for row in rows}
        ids = ",".join(str(i) for i in tags)  # integers from the database itself
        for skill_id, key, value in self._conn.execute(
            f"SELECT skill_id, key, value FROM tags WHERE skill_id IN ({ids}) ORDER BY key"
        ):
            tags[skill_id][key] = value
        return [
            StoredSkill(name, version, digest, created, meta, tags[skill_id])
            for skill_id, name, version, digest, created, meta in rows
        ]

    def _resolve(self, ref: str) -> tuple[int, StoredSkill]:
        name, version = parse_ref(ref)
        params: tuple[Any, ...]
        if version is None:
            where, params = "WHERE s.name = ? ORDER BY s.version DESC LIMIT 1", (name,)
        else:
            where, params = "WHERE s.name = ? AND s.version = ?", (name, version)
        found = self._rows(where, params)
        if not found:
            query = "SELECT version FROM skills WHERE name = ? ORDER BY version"
            versions = [str(r[0]) for r in self._conn.execute(query, (name,))]
            if versions:
                held = f"it holds versions {', '.join(versions)} of {name}"
            else:
                held = "see 'dexskill skill list' for what it holds"
            raise StoreError(f"{self.path}: no skill {ref!r} in the store ({held})")
        skill_id = self._conn.execute(
            "SELECT id FROM skills WHERE name = ? AND version = ?", (found[0].name, found[0].version)
        ).fetchone()[0]
        return int(skill_id), found[0]

    def get(self, ref: str) -> SkillData:
        """One version with its arrays.

        Args:
            ref: ``name@version``, or ``name`` for the latest.

        Returns:
            The skill's row and arrays.

        Raises:
            ConfigError: ``ref`` is not a valid reference.
            StoreError: no such skill, or its blob is damaged.
        """
        with self._guard():
            skill_id, stored = self._resolve(ref)
            query = "SELECT arrays FROM blobs WHERE skill_id = ?"
            row = self._conn.execute(query, (skill_id,)).fetchone()
        if row is None:  # only a damaged file lacks it: put writes both rows in one transaction
            raise StoreError(f"{self.path}: {stored.ref} has no arrays; the store is damaged")
        (blob,) = row
        return SkillData(stored, unpack_arrays(blob, source=f"{self.path}: {stored.ref}"))

    def info(self, ref: str) -> StoredSkill:
        """One version's row, without loading its arrays.

        Args:
            ref: ``name@version``, or ``name`` for the latest.

        Returns:
            The row.

        Raises:
            ConfigError: ``ref`` is not a valid reference.
            StoreError: no such skill.
        """
        with self._guard():
            return self._resolve(ref)[1]

    def delete(self, ref: str) -> list[StoredSkill]:
        """Delete ``name@version``, or every version of a bare ``name``. Version numbers are not reused.

        Args:
            ref: ``name@version`` (that version) or ``name`` (all its versions).

        Returns:
            The deleted versions, oldest first.

        Raises:
            ConfigError: ``ref`` is not a valid reference.
            StoreError: no such skill.
        """
        name, version = parse_ref(ref)
        with self.batch():
            if version is None:
                gone = self._rows("WHERE s.name = ? ORDER BY s.version", (name,))
                if not gone:
                    self._resolve(ref)  # raises, naming what the store holds
                self._conn.execute("DELETE FROM skills WHERE name = ?", (name,))
            else:
                skill_id, stored = self._resolve(ref)
                gone = [stored]
                self._conn.execute("DELETE FROM skills WHERE id = ?", (skill_id,))
        return gone

    def rename(self, old: str, new: str) -> list[StoredSkill]:
        """Give every version of ``old`` the name ``new`` (an automatic name made editable).

        Args:
            old: the skill's name.
            new: its new name; no skill may have had it.

        Returns:
            The renamed versions, oldest first.

        Raises:
            ConfigError: ``new`` is not a valid name.
            StoreError: no skill ``old``, or ``new`` is taken.
        """
        check_name(new, what="skill name")
        with self.batch():
            versions = self._rows("WHERE s.name = ? ORDER BY s.version", (old,))
            if not versions:
                self._resolve(old)  # raises, naming what the store holds
            if self._conn.execute("SELECT 1 FROM names WHERE name = ?", (new,)).fetchone() is not None:
                raise StoreError(f"{self.path}: the name {new!r} is taken (dexskill skill list)")
            last = self._conn.execute("SELECT last_version FROM names WHERE name = ?", (old,)).fetchone()[0]
            self._conn.execute("INSERT INTO names (name, last_version) VALUES (?, ?)", (new, last))
            self._conn.execute("UPDATE skills SET name = ? WHERE name = ?", (new, old))
            self._conn.execute("DELETE FROM names WHERE name = ?", (old,))
            return self._rows("WHERE s.name = ? ORDER BY s.version", (new,))

    def find(
        self,
        *,
        name: str | None = None,
        tags: Mapping[str, str] | None = None,
        object: str | None = None,
        task: str | None = None,
        latest: bool = False,
    ) -> list[StoredSkill]:
        """The versions that match every filter given, by name then version; no arrays are read.

        Args:
            name: only this name.
            tags: only skills with every one of these key=value tags.
            object: shorthand for the tag ``object``.
            task: shorthand for the tag ``task``.
            latest: only each name's latest version.

        Returns:
            The matching rows.

        Raises:
            ConfigError: a filter value is not allowed.
            StoreError: SQLite failed.
        """
        wanted = dict(tags or {})
        for key, value in (("object", object), ("task", task)):
            if value is not None:
                wanted[key] = value
        wanted = check_tags(wanted)
        clauses: list[str] = []
        params: list[Any] = []
        if name is not None:
            clauses.append("s.name = ?")
            params.append(check_name(name, what="skill name"))
        for key, value in wanted.items():
            clauses.append(_HAS_TAG)
            params += [key, value]
        if latest:
            clauses.append("s.version = (SELECT max(version) FROM skills m WHERE m.name = s.name)")
        where = ("WHERE " + " AND ".join(clauses)) if clauses else ""
        with self._guard():
            return self._rows(f"{where} ORDER BY s.name, s.version", tuple(params))

    def export(self, ref: str, out: str | Path) -> Path:
        """Write one version as a ``.skill.h5`` file.

        Args:
            ref: ``name@version``, or ``name`` for the latest.
            out: the file to write (atomically).

        Returns:
            ``out`` as a `Path`.

        Raises:
            ConfigError: ``ref`` is invalid, or ``out`` cannot be written or is the store's
                own file (or its write-ahead log).
            StoreError: no such skill.
        """
        own = {
            "skill store": self.path,
            "skill store's write-ahead log": Path(f"{self.path}-wal"),
            "skill store's shared-memory index": Path(f"{self.path}-shm"),
        }
        output_file(out, what="skill file", reads=own)
        data = self.get(ref)
        parts = SkillParts(data.meta, data.arrays, data.tags, data.stored.hash)
        return write_skill_file(out, name=data.stored.name, version=data.stored.version, parts=parts)

    def import_file(self, path: str | Path, *, as_name: str | None = None) -> StoredSkill:
        """Store the skill of a ``.skill.h5`` file as a new version (of ``as_name`` or its own name).

        Args:
            path: the file.
            as_name: the name to store it under; default the file's.

        Returns:
            The stored version (``added`` False when the latest version already held it).

        Raises:
            ConfigError: ``as_name`` is not allowed.
            StoreError: the file is not a skill file, is damaged, or fails its hash.
        """
        skill_file: SkillFile = read_skill_file(path)
        name = check_name(as_name if as_name is not None else skill_file.name, what="skill name")
        return self._put_parts(name, skill_file.parts)


def _pack_motion(motion: Mapping[str, np.ndarray]) -> bytes:
    """A motion's arrays, checked and packed like a skill's."""
    return pack_arrays({k: check_array(k, v) for k, v in motion.items()})
