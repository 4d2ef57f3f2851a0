"""The same episodes on a local Ray instance and on the local process pool give the same rows.

Ray is started by the test (``ray.init(num_cpus=2)``, no dashboard, nothing beyond this machine)
and shut down after it; `run_sweep` finds it initialised and leaves it running.
"""

from __future__ import annotations

from pathlib import Path

import pyarrow.parquet as pq
import pytest

from dexskill.core.errors import ConfigError
from dexskill.experiments.sweep import run_sweep
from dexskill.experiments.sweep_backends import RayCluster
from dexskill.experiments.sweep_spec import load_sweep_spec

pytestmark = pytest.mark.slow

EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "sweeps"

EPISODES = 12
"""How many of the smoke sweep's episodes run on each backend."""
WHERE_THEY_RAN = ("wall_s", "worker")
"""The only columns that may differ: the episode's wall time and the process that ran it."""


def test_ray_and_the_local_pool_give_identical_rows(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    ray = pytest.importorskip("ray")
    monkeypatch.setenv("RAY_USAGE_STATS_ENABLED", "0")
    spec = load_sweep_spec(EXAMPLES / "smoke.toml")
    assert len(spec.episodes()) == 40
    # The first 12 of the smoke sweep's 40 (the bottle: both F_d, both friction scales): the rows
    # are compared bit for bit, so a dozen tell as much as forty, at a third of the time.
    pool = run_sweep(spec, tmp_path / "pool", workers=2, report=False, limit=EPISODES)
    ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        on_ray = run_sweep(spec, tmp_path / "ray", ray_address="auto", report=False, limit=EPISODES)
        assert ray.is_initialized()  # a caller's own instance is left to the caller
    finally:
        ray.shutdown()
    assert (pool.backend, on_ray.backend, on_ray.workers) == ("local", "ray", 2)
    assert pool.counts["ok"] == on_ray.counts["ok"] == EPISODES
    a = pq.read_table(tmp_path / "pool" / "results.parquet").drop_columns(list(WHERE_THEY_RAN))
    b = pq.read_table(tmp_path / "ray" / "results.parquet").drop_columns(list(WHERE_THEY_RAN))
    assert a.column_names == b.column_names
    assert a.to_pylist() == b.to_pylist()  # every metric, bit for bit
    assert len(set(a.column("key").to_pylist())) == EPISODES


def test_an_address_where_nothing_listens_is_refused_at_once() -> None:
    pytest.importorskip("ray")
    with pytest.raises(ConfigError, match=r"--ray 127\.0\.0\.1:9: nothing listens there"):
        RayCluster("127.0.0.1:9")
