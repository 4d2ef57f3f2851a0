"""A sweep's results folder: one Parquet file per episode, merged into ``results.parquet``.

Every file appears by atomic rename, so a reader (or a sweep killed at any
instant) sees whole files only; ``--resume`` reads the episodes present. The
row's columns are in docs/sweeps.md.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pyarrow as pa
import pyarrow.parquet as pq

from dexskill.core.errors import ConfigError
from dexskill.core.io import atomic_write, atomic_write_text, output_dir

if TYPE_CHECKING:
    from dexskill.experiments.sweep_episode import EpisodeResult
    from dexskill.experiments.sweep_spec import EpisodeParams, SweepSpec

RESULTS = "results.parquet"
EPISODES = "episodes"
ERRORS = "errors"
SPEC_COPY = "sweep.json"


def _flat(prefix: str, value: Any, out: dict[str, Any]) -> None:
    """Nested dicts as ``a.b`` columns; a list (the phases) as its JSON text."""
    if isinstance(value, dict):
        for k, v in value.items():
            _flat(f"{prefix}.{k}" if prefix else k, v, out)
    elif isinstance(value, list | tuple):
        out[prefix] = json.dumps(value)
    else:
        out[prefix] = value


def turns_deg(phases: Sequence[dict[str, Any]]) -> tuple[float, float]:
    """The true turn over every clockwise phase and every counter-clockwise one [deg].

    Args:
        phases: ``dexskill rotate --json``'s phases.

    Returns:
        (clockwise, counter-clockwise) sums; NaN for a direction no phase took.
    """
    cw = [p["rotation_deg"] for p in phases if p["direction"] == "cw"]
    ccw = [p["rotation_deg"] for p in phases if p["direction"] == "ccw"]
    return (float(sum(cw)) if cw else math.nan, float(sum(ccw)) if ccw else math.nan)


def episode_row(
    params: EpisodeParams, result: EpisodeResult, *, success_deg: float, traceback_file: str
) -> dict[str, Any]:
    """An episode's row: key, place, parameters, status, headline figures, and every metric.

    Args:
        params: the episode.
        result: what its worker returned.
        success_deg: the spec's success rule [deg] (:class:`~dexskill.experiments.sweep_spec.SweepSpec`).
        traceback_file: the traceback's file relative to the folder ('' when none).

    Returns:
        column → value: ``dexskill rotate --json``'s keys flattened (``force_error_rms_n.index``),
        its phases as JSON text in ``phases``.
    """
    row: dict[str, Any] = {
        "key": params.key,
        "index": params.index,
        **params.columns(),
        "status": result.status.value,
        "reason": result.reason,
        "traceback_file": traceback_file,
        "wall_s": result.wall_s,
        "worker": result.worker,
        "grasped": result.grasped,
    }
    cw, ccw = math.nan, math.nan
    success = False
    if result.metrics is not None:
        metrics = dict(result.metrics)
        metrics.setdefault("message", "")
        phases = metrics.get("phases", [])
        cw, ccw = turns_deg(phases)
        turned = [p for p in phases if p["direction"] in ("cw", "ccw")]
        success = (
            result.grasped
            and not metrics["dropped"]
            and bool(turned)
            and all(p["rotation_deg"] * (1 if p["direction"] == "ccw" else -1) >= success_deg for p in turned)
        )
        metrics.pop("object", None)
        _flat("", metrics, row)
    row["rotation_cw_deg"] = cw
    row["rotation_ccw_deg"] = ccw
    row["success"] = bool(success)
    return row


@dataclass(frozen=True)
class SweepStore:
    """The results folder of one sweep.

    Attributes:
        root: the folder.
    """

    root: Path

    @classmethod
    def open(cls, root: Path, spec: SweepSpec, *, resume: bool) -> SweepStore:
        """Create the folder for a new sweep, or open one to resume.

        Args:
            root: the folder.
            spec: the sweep (its name and grid are noted in ``sweep.json``).
            resume: continue the sweep already there.

        Returns:
            The store.

        Raises:
            ConfigError: the folder holds a sweep and ``resume`` is false, or it cannot be written.
        """
        root = output_dir(root, overwrite=resume, holds=(SPEC_COPY, RESULTS, EPISODES))
        note = {
            "name": spec.name,
            "source": spec.source,
            "grid": spec.grid_size(),
            "success_deg": spec.success_deg,
        }
        atomic_write_text(root / SPEC_COPY, json.dumps(note, indent=2) + "\n", what="sweep note")
        for sub in (EPISODES, ERRORS):
            output_dir(root / sub, overwrite=True)
        return cls(root)

    def done_keys(self) -> set[str]:
        """The keys of the episodes already written.

        Returns:
            Their keys (each episode file is named by its key).
        """
        return set(self._episode_files())

    def _episode_files(self) -> dict[str, Path]:
        """key → file of each whole episode file (a dot file is a write that a kill cut short)."""
        found = (self.root / EPISODES).glob("*.parquet")
        return {p.stem: p for p in found if not p.name.startswith(".")}

    def write(self, params: EpisodeParams, result: EpisodeResult, *, success_deg: float) -> Path:
        """Write one episode's row (and its traceback file), each by atomic rename.

        Args:
            params: the episode.
            result: its result.
            success_deg: the spec's success rule [deg].

        Returns:
            The episode's file.
        """
        traceback_file = ""
        if result.traceback:
            traceback_file = f"{ERRORS}/{params.key}.txt"
            atomic_write_text(self.root / traceback_file, result.traceback, what="traceback file")
        row = episode_row(params, result, success_deg=success_deg, traceback_file=traceback_file)
        path = self.root / EPISODES / f"{params.key}.parquet"
        with atomic_write(path, what="episode file") as tmp:
            pq.write_table(pa.Table.from_pylist([row]), tmp)
        return path

    def merge(self, order: Sequence[EpisodeParams]) -> pa.Table:
        """Merge the episodes of ``order`` found in the folder into ``results.parquet``, in that order.

        Args:
            order: the sweep's episodes; files of other keys (an earlier spec) are left out.

        Returns:
            The merged table (one row per episode present, none twice).
        """
        files = self._episode_files()
        tables = [pq.read_table(files[e.key]) for e in order if e.key in files]
        table = pa.concat_tables(tables, promote_options="permissive") if tables else pa.table({})
        with atomic_write(self.root / RESULTS, what="results table") as tmp:
            pq.write_table(table, tmp)
        return table


def read_note(folder: Path) -> dict[str, Any]:
    """The sweep's note, ``sweep.json`` (name, source, grid, success_deg); empty if missing or unreadable.

    Args:
        folder: the sweep's folder.

    Returns:
        The note's fields.
    """
    try:
        note = json.loads((Path(folder) / SPEC_COPY).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    return note if isinstance(note, dict) else {}


def read_results(folder: Path) -> pa.Table:
    """A sweep folder's results table.

    Args:
        folder: the folder ``dexskill sweep --out`` wrote.

    Returns:
        ``results.parquet``'s table.

    Raises:
        ConfigError: the folder holds no results table, or it cannot be read.
    """
    path = Path(folder) / RESULTS
    if not path.is_file():
        raise ConfigError(f"{folder}: holds no {RESULTS}; give the --out folder of a sweep")
    try:
        return pq.read_table(path)
    except (OSError, pa.ArrowException) as exc:
        raise ConfigError(f"{path}: cannot read the results table: {' '.join(str(exc).split())}") from None
