"""The skill store's write-ahead log, copied into the file by a thread of its own.

A checkpoint copies the log's pages into the database file and ends in an fsync
(about 100 ms for 16 MB); run by the committing writer, as SQLite does by
default, it lands on one put in ~40. Here a second connection does it from a
thread while the writer goes on: a commit is durable once it is in the log, so
the copy's timing changes nothing a killed process keeps (docs/skills.md).
"""

from __future__ import annotations

import sqlite3
import threading
from pathlib import Path

from dexskill.skills.store_schema import WAL_CHECKPOINT_BYTES

RESTART_WAIT_S = 1.0
"""How long the restarting checkpoint waits for readers and writers [s]; it holds writers back
meanwhile, so a long reader elsewhere makes it give up (then it tries again, :data:`RESTART_TRIES`)."""

RESTART_TRIES = 5
"""How many times a round tries the restarting checkpoint before it leaves the log to the next round:
in one fresh-clone CI run the log grew to 45 MB of 48 written, every round's restart having given up."""


class Checkpointer:
    """Checkpoints the store's log from a thread once about ``threshold_bytes`` have been written to it.

    The writer tells it what it committed (:meth:`wrote`); the thread starts on the first
    checkpoint. It copies the log passively (blocking no writer or reader, of this process
    or another), then copies what was written meanwhile with the writers held back (at
    most `RESTART_WAIT_S`), so that the next writer starts the log over. SQLite's own
    automatic checkpoint stays on, at `store_schema.WAL_FALLBACK_BYTES`, for a thread that
    falls behind.

    Args:
        path: the store's file.
        threshold_bytes: how much written to the log wakes the thread [bytes].
    """

    def __init__(self, path: Path, *, threshold_bytes: int = WAL_CHECKPOINT_BYTES) -> None:
        self._path = path
        self._threshold_bytes = threshold_bytes
        self._written_bytes = 0
        self._wake = threading.Event()
        self._idle = threading.Event()
        self._idle.set()
        self.rounds = 0
        """Rounds the thread has finished."""
        self._stop = False
        self._thread: threading.Thread | None = None

    def wrote(self, n_bytes: int) -> None:
        """Count a committed transaction's bytes; wake the thread once they reach the threshold.

        Args:
            n_bytes: about how many bytes the transaction put in the log.
        """
        self._written_bytes += n_bytes
        if self._written_bytes < self._threshold_bytes:
            return
        self._written_bytes = 0
        self._idle.clear()
        if self._thread is None:
            self._thread = threading.Thread(target=self._run, name="dexskill-store-checkpoint", daemon=True)
            self._thread.start()
        self._wake.set()

    def wait_idle(self, timeout_s: float) -> bool:
        """Wait until no round is due or under way.

        Args:
            timeout_s: the longest wait [s].

        Returns:
            Whether the thread was idle within ``timeout_s``.
        """
        return self._idle.wait(timeout_s)

    def close(self) -> None:
        """Stop the thread, after the checkpoint it is running (if any)."""
        self._stop = True
        self._wake.set()
        if self._thread is not None:
            self._thread.join()
            self._thread = None

    def _run(self) -> None:
        conn = sqlite3.connect(self._path, timeout=RESTART_WAIT_S, isolation_level=None)
        try:
            while True:
                self._wake.wait()
                self._wake.clear()
                if self._stop:
                    return
                # The bulk while the writer goes on; then what it wrote meanwhile (a few
                # puts' pages) holding it back, so that the next writer starts the log over
                # and the log stays ~16 MB instead of growing while the copy chases it.
                conn.execute("PRAGMA wal_checkpoint(PASSIVE)")
                for _ in range(RESTART_TRIES):
                    busy = conn.execute("PRAGMA wal_checkpoint(RESTART)").fetchone()[0]
                    if not busy or self._stop:
                        break
                self.rounds += 1
                if not self._wake.is_set():
                    self._idle.set()
        except sqlite3.DatabaseError:
            return  # the writer's own automatic checkpoint takes over
        finally:
            self._idle.set()
            conn.close()
