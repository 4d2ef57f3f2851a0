"""The store under real processes: SIGKILL during a bulk import, and two importers at once.

Each writer is a separate Python process importing ``.skill.h5`` files in
batches (one transaction each) and printing the names of every batch once it
has committed, so the parent knows exactly what a kill must not lose.
"""

from __future__ import annotations

import signal
import sqlite3
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from dexskill.skills import SkillStore
from tests.skills.sample import sample_arrays, sample_meta, sample_tags

REPO = Path(__file__).resolve().parents[2]

IMPORTER = """
import sys
from pathlib import Path
from dexskill.skills import SkillStore

db, folder, prefix = sys.argv[1], Path(sys.argv[2]), sys.argv[3]
batch, rounds = int(sys.argv[4]), int(sys.argv[5])
files = sorted(folder.glob("*.skill.h5"))
with SkillStore(db) as store:
    for r in range(rounds):
        for start in range(0, len(files), batch):
            names = []
            with store.batch():
                for i, f in enumerate(files[start : start + batch], start=start):
                    names.append(store.import_file(f, as_name=f"{prefix}-{r}-{i}").name)
            print(" ".join(names), flush=True)
"""


def export_files(tmp_path: Path, n: int, n_samples: int) -> Path:
    """``n`` distinct skill files in a folder."""
    folder = tmp_path / "files"
    with SkillStore(tmp_path / "source.sqlite") as store:
        with store.batch():
            for seed in range(n):
                store.put(f"s{seed}", sample_meta(seed), sample_arrays(seed, n_samples), sample_tags(seed))
        for seed in range(n):
            store.export(f"s{seed}", folder / f"s{seed:04d}.skill.h5")
    return folder


def start_importer(db: Path, folder: Path, prefix: str, batch: int, rounds: int) -> subprocess.Popen[str]:
    """An importer whose stdout is a pipe and whose stderr goes to ``prefix.log`` beside ``db``."""
    with (db.parent / f"{prefix}.log").open("w") as log:
        return subprocess.Popen(
            [sys.executable, "-c", IMPORTER, str(db), str(folder), prefix, str(batch), str(rounds)],
            stdout=subprocess.PIPE,
            stderr=log,
            text=True,
            cwd=REPO,
        )


def integrity(db: Path) -> str:
    with sqlite3.connect(db) as raw:
        return str(raw.execute("PRAGMA integrity_check").fetchone()[0])


@pytest.mark.parametrize("after_batches", [1, 4])
def test_sigkill_during_a_bulk_import_loses_no_committed_skill(tmp_path: Path, after_batches: int) -> None:
    folder = export_files(tmp_path, 20, n_samples=2000)  # about 270 KB of arrays each
    db = tmp_path / "skills.sqlite"
    proc = start_importer(db, folder, "k", batch=5, rounds=1000)
    committed: list[str] = []
    assert proc.stdout is not None
    out = proc.stdout
    reader = threading.Thread(target=lambda: committed.extend(n for line in out for n in line.split()))
    reader.start()
    try:
        deadline = time.monotonic() + 120.0
        while len(committed) < 5 * after_batches:
            assert proc.poll() is None, (tmp_path / "k.log").read_text()
            assert time.monotonic() < deadline, "the importer never committed"
            time.sleep(0.002)
        time.sleep(0.013 * after_batches)  # land inside a later batch's transaction
        proc.send_signal(signal.SIGKILL)
    finally:
        proc.kill()
        proc.wait(timeout=30)
        reader.join(timeout=30)
        assert proc.stdout is not None
        proc.stdout.close()
    assert proc.returncode == -signal.SIGKILL
    assert integrity(db) == "ok"
    with SkillStore(db) as store:
        held = {s.name: s for s in store.find()}
        assert set(committed) <= set(held)
        assert len(held) % 5 == 0  # batches are whole or absent
        for name in committed[-5:]:
            seed = int(name.rsplit("-", 1)[1]) % 20
            data = store.get(name)
            np.testing.assert_array_equal(data.arrays["p_object"], sample_arrays(seed, 2000)["p_object"])
    assert integrity(db) == "ok"


def test_two_concurrent_importers_of_500_skills_end_with_1000(tmp_path: Path) -> None:
    folder = export_files(tmp_path, 50, n_samples=5)
    db = tmp_path / "skills.sqlite"
    procs = [start_importer(db, folder, prefix, batch=25, rounds=10) for prefix in ("a", "b")]
    outputs = [p.communicate(timeout=300)[0] for p in procs]
    for p, prefix in zip(procs, ("a", "b"), strict=True):
        assert p.returncode == 0, (tmp_path / f"{prefix}.log").read_text()
    reported = [n for out in outputs for n in out.split()]
    assert len(reported) == len(set(reported)) == 1000
    with SkillStore(db) as store:
        assert len(store) == 1000
        assert {s.name for s in store.find()} == set(reported)
        copies = store.find(tags={"take": "7"})  # file 7, imported by both in each of 10 rounds
        assert len(copies) == 20 and {s.hash for s in copies} == {store.info("b-9-7").hash}
    assert integrity(db) == "ok"


def test_the_checkpoint_thread_keeps_the_log_short_and_the_file_whole(tmp_path: Path) -> None:
    # 48 MB of incompressible skills, three times the log's checkpoint size, and below the
    # writer's own fallback (64 MB): only the store's thread copying the log into the file and
    # starting it over keeps it short. A round ends in an fsync whose time is the disk's: after
    # the rest of the suite's writes one took as long as the 48 puts (the log reached 45 MB),
    # so the writer here lets a round under way finish before its next put, as a slow disk
    # would make it wait in the end.
    from dexskill.skills.store_schema import WAL_CHECKPOINT_BYTES, WAL_FALLBACK_BYTES

    db = tmp_path / "skills.sqlite"
    rng = np.random.default_rng(0)
    arrays = [{"x": rng.standard_normal(125_000)} for _ in range(4)]  # 1 MB each
    largest_log = 0
    with SkillStore(db) as store:
        assert WAL_FALLBACK_BYTES > 48 * 2**20
        for i in range(48):
            store.put(f"s{i}", sample_meta(i), {"x": arrays[i % 4]["x"] + i}, sample_tags(i))
            largest_log = max(largest_log, db.with_name(db.name + "-wal").stat().st_size)
            assert store._checkpointer.wait_idle(60.0)
        assert len(store) == 48
        assert store._checkpointer.rounds >= 2  # the thread, not the writer's fallback, copied it
        back = store.get("s47").arrays["x"]
    assert np.array_equal(back, arrays[3]["x"] + 47)
    assert largest_log < 2.5 * WAL_CHECKPOINT_BYTES < 48 * 2**20
    assert integrity(db) == "ok"


class _Rows(list[tuple[object, ...]]):
    def fetchone(self) -> tuple[object, ...]:
        return self[0]


class _CreatedMeanwhile:
    """A connection on which another opener creates the store right after the header is read."""

    def __init__(self, conn: sqlite3.Connection, db: Path) -> None:
        self._conn, self._db = conn, db
        self.other: threading.Thread | None = None

    @property
    def in_transaction(self) -> bool:
        return self._conn.in_transaction

    def execute(self, sql: str) -> _Rows:
        rows = _Rows(self._conn.execute(sql).fetchall())
        if sql.startswith("PRAGMA application_id") and self.other is None:
            self.other = threading.Thread(target=lambda: SkillStore(self._db).close())
            self.other.start()
            self.other.join(timeout=1.0)  # long enough for its migration to commit, if it can
        return rows


def test_a_store_another_process_is_creating_is_not_taken_for_a_foreign_file(tmp_path: Path) -> None:
    from dexskill.skills.store_schema import _check_kind

    # Read one at a time, the blank header and the other opener's new tables looked like a foreign
    # file: "a SQLite file but not a dexskill skill store" (seen with two importers under load).
    db = tmp_path / "skills.sqlite"
    sqlite3.connect(db).close()
    conn = sqlite3.connect(db, isolation_level=None)
    meanwhile = _CreatedMeanwhile(conn, db)
    try:
        assert _check_kind(meanwhile, db) == 0  # type: ignore[arg-type]  # a new file, seen whole
    finally:
        conn.close()
    assert meanwhile.other is not None
    meanwhile.other.join(timeout=60.0)
    assert not meanwhile.other.is_alive()
    with SkillStore(db) as store:
        assert len(store) == 0
