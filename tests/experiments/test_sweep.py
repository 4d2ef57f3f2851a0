"""Running sweeps: an episode equals its rotation run, failures are rows, the folder's table, the report."""

from __future__ import annotations

import json
import math
from concurrent.futures import Future
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from dexskill.core.errors import ConfigError
from dexskill.experiments import run_rotation
from dexskill.experiments.sweep import run_sweep
from dexskill.experiments.sweep_backends import LocalPool
from dexskill.experiments.sweep_episode import EpisodeResult, EpisodeStatus, run_episode
from dexskill.experiments.sweep_report import report_sweep
from dexskill.experiments.sweep_spec import EpisodeParams, load_sweep_spec
from dexskill.experiments.sweep_store import SweepStore, episode_row
from tests.experiments.sweep_helpers import dying_episode, write_spec


def test_an_episode_gives_the_rotation_runs_own_metrics(tmp_path: Path) -> None:
    spec = load_sweep_spec(
        write_spec(tmp_path, 'object = "flat-jar"\nfriction_scale = 0.8\nseed = 2\nprotocol = "short"')
    )
    (episode,) = spec.episodes()
    result = run_episode(episode, timeout_s=60.0)
    assert result.status is EpisodeStatus.OK and result.reason == "" and result.grasped
    direct = run_rotation(episode.object.load(), episode.options(wall_limit_s=60.0))
    assert result.metrics == direct.to_json()
    row = episode_row(episode, result, success_deg=3.0, traceback_file="")
    phases = json.loads(row["phases"])
    assert row["rotation_cw_deg"] == pytest.approx(
        sum(p["rotation_deg"] for p in phases if p["direction"] == "cw")
    )
    assert row["force_error_rms_n.thumb"] == direct.to_json()["force_error_rms_n"]["thumb"]
    assert row["key"] == episode.key and row["friction_scale"] == 0.8 and row["seed"] == 2


def _ok(phases: list[tuple[str, float]], *, dropped: bool = False) -> EpisodeResult:
    metrics = {"dropped": dropped, "phases": [{"direction": d, "rotation_deg": r} for d, r in phases]}
    return EpisodeResult("k", EpisodeStatus.OK, metrics=metrics, grasped=True)


@pytest.mark.parametrize(
    ("phases", "dropped", "success"),
    [
        ([("cw", -13.0), ("ccw", 12.5)], False, True),
        ([("cw", -13.0), ("ccw", 11.0)], False, False),
        ([("cw", 13.0), ("ccw", 12.5)], False, False),  # turned the wrong way
        ([("cw", -13.0), ("ccw", 12.5)], True, False),
        ([("cw", -13.0), ("stop", 0.0), ("ccw", 12.5)], False, True),  # a stop is no turning phase
        ([], False, False),
    ],
)
def test_success_needs_every_turning_phase_to_turn_its_way(
    tmp_path: Path, phases: list[tuple[str, float]], dropped: bool, success: bool
) -> None:
    (episode,) = load_sweep_spec(write_spec(tmp_path, 'object = "bottle"')).episodes()
    assert (
        episode_row(episode, _ok(phases, dropped=dropped), success_deg=12.0, traceback_file="")["success"]
        is success
    )


def test_an_episode_that_raises_or_overruns_is_a_row_and_the_sweep_goes_on(tmp_path: Path) -> None:
    # A short run well within 4 s, and a hold far beyond it. Friction ×5 takes the bottle's 1.0
    # beyond the objects' 3.0: the world refuses it in the worker.
    variations = (
        "[[variation]]\nfriction_scale = 1.0\n[[variation]]\nfriction_scale = 5.0\n"
        '[[variation]]\nprotocol = "hold"\n'
    )
    spec = load_sweep_spec(
        write_spec(tmp_path, 'object = "bottle"\nprotocol = "short"', head="timeout_s = 4", extra=variations)
    )
    result = run_sweep(spec, tmp_path / "out", workers=1)
    table = pq.read_table(tmp_path / "out" / "results.parquet")
    assert table.column("status").to_pylist() == ["ok", "error", "timeout"]
    assert result.counts == {"ok": 1, "infeasible": 0, "timeout": 1, "error": 1} and result.ran == 3
    reasons = table.column("reason").to_pylist()
    assert "friction" in reasons[1] and "3" in reasons[1] and "ConfigError" in reasons[1]
    assert "wall" in reasons[2] or "limit" in reasons[2]
    trace = table.column("traceback_file").to_pylist()[1]
    assert (tmp_path / "out" / trace).read_text().startswith("Traceback")
    assert table.column("wall_s").to_pylist()[2] >= 4.0
    summary = (tmp_path / "out" / "summary.md").read_text()
    assert "| error | 1 |" in summary and "| timeout | 1 |" in summary


def test_a_folder_that_holds_a_sweep_is_refused_without_resume_and_resume_runs_only_the_rest(
    tmp_path: Path,
) -> None:
    spec = load_sweep_spec(write_spec(tmp_path, 'object = "flat-jar"\nseed = [0, 1, 2]\nprotocol = "short"'))
    first = run_sweep(spec, tmp_path / "out", workers=1, limit=1, report=False)
    assert (first.episodes, first.ran) == (1, 1)
    with pytest.raises(ConfigError, match="already holds a run"):
        run_sweep(spec, tmp_path / "out", workers=1)
    written = (tmp_path / "out" / "episodes" / f"{spec.episodes()[0].key}.parquet").stat().st_mtime_ns
    rest = run_sweep(spec, tmp_path / "out", workers=2, resume=True)
    assert (rest.episodes, rest.ran, rest.counts["ok"]) == (3, 2, 3)
    assert (tmp_path / "out" / "episodes" / f"{spec.episodes()[0].key}.parquet").stat().st_mtime_ns == written
    table = pq.read_table(tmp_path / "out" / "results.parquet")
    assert table.column("key").to_pylist() == [e.key for e in spec.episodes()]
    with pytest.raises(ConfigError, match="--limit must be at least 1"):
        run_sweep(spec, tmp_path / "out", resume=True, limit=0)


def test_a_worker_that_dies_takes_only_its_own_episode_with_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    spec = load_sweep_spec(
        write_spec(tmp_path, 'object = "flat-jar"\nseed = [0, 1, 2, 3, 4]\nprotocol = "short"')
    )
    marker = tmp_path / "deaths"

    def submit(self: LocalPool, params: EpisodeParams, timeout_s: float) -> Future[EpisodeResult]:
        return self._pool.submit(dying_episode, params, timeout_s=timeout_s, culprit=1, marker=marker)

    monkeypatch.setattr(LocalPool, "submit", submit)
    result = run_sweep(spec, tmp_path / "out", workers=2, report=False)
    table = pq.read_table(tmp_path / "out" / "results.parquet")
    assert table.column("status").to_pylist() == ["ok", "error", "ok", "ok", "ok"]
    assert "the worker failed: BrokenProcessPool" in table.column("reason").to_pylist()[1]
    assert result.ran == 5 and marker.read_text() == "xx"  # once among the others, once alone


def test_the_merge_keeps_the_specs_order_and_leaves_out_other_keys_and_cut_writes(tmp_path: Path) -> None:
    spec = load_sweep_spec(write_spec(tmp_path, 'object = "bottle"\nseed = [0, 1, 2]'))
    episodes = spec.episodes()
    store = SweepStore.open(tmp_path / "out", spec, resume=False)
    for episode in reversed(episodes):
        store.write(episode, EpisodeResult(episode.key, EpisodeStatus.ERROR, reason="x"), success_deg=10.0)
    (tmp_path / "out" / "episodes" / ".0123.parquet.tmp.parquet").write_bytes(b"PAR1 cut short")
    (tmp_path / "out" / "episodes" / "ffffffffffffffff.parquet").write_bytes(
        (tmp_path / "out" / "episodes" / f"{episodes[0].key}.parquet").read_bytes()
    )
    table = store.merge(episodes[:2])
    assert table.column("index").to_pylist() == [0, 1]
    assert store.done_keys() == {*(e.key for e in episodes), "ffffffffffffffff"}
    assert pq.read_table(tmp_path / "out" / "results.parquet").num_rows == 2


def test_the_report_is_made_again_from_the_table_alone(tmp_path: Path) -> None:
    spec = load_sweep_spec(
        write_spec(tmp_path, 'object = ["bottle", "flat-jar"]\nforce_n = [4.0, 5.0]\nprotocol = "short"')
    )
    run_sweep(spec, tmp_path / "out", workers=2)
    summary = (tmp_path / "out" / "summary.md").read_text()
    (tmp_path / "out" / "summary.md").unlink()
    report = report_sweep(tmp_path / "out")
    assert (tmp_path / "out" / "summary.md").read_text() == summary
    assert report.rows == 4 and report.counts == {"ok": 4}
    names = sorted(p.name for p in report.plots)
    assert names == ["distributions.png", "success-force_n-object.png"]
    assert "## Success by force_n" in summary and "## Success by object" in summary
    assert not math.isnan(report.success_rate)
    with pytest.raises(ConfigError, match=r"holds no results\.parquet"):
        report_sweep(tmp_path)
