"""Run a sweep's episodes on a local process pool or a Ray cluster, one results row each.

:func:`run_sweep` hands every episode of a :class:`~dexskill.experiments.sweep_spec.SweepSpec`
to a backend (:mod:`dexskill.experiments.sweep_backends`) that runs
:func:`~dexskill.experiments.sweep_episode.run_episode` in its workers, and writes each
row as it comes (:class:`~dexskill.experiments.sweep_store.SweepStore`). Both
backends return the same futures; the loop over them is one. An episode that
raises or times out is a row, never the sweep's end.
"""

from __future__ import annotations

import concurrent.futures
import time
import traceback
from collections import deque
from collections.abc import Callable, Iterable
from concurrent.futures import Future
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from dexskill.core.errors import ConfigError
from dexskill.experiments.sweep_backends import Backend, LocalPool, RayCluster
from dexskill.experiments.sweep_episode import EpisodeResult, EpisodeStatus
from dexskill.experiments.sweep_spec import EpisodeParams, SweepSpec
from dexskill.experiments.sweep_store import SweepStore

MERGE_PERIOD_S = 10.0
"""How often the running sweep re-makes ``results.parquet`` from the episodes written so far [s]."""


@dataclass(frozen=True)
class SweepResult:
    """What a sweep did: its counts by status, where its files are, how long it took.

    Attributes:
        name: the spec's name.
        out_dir: the results folder.
        episodes: how many episodes this run was asked for (``--limit`` applied).
        ran: how many it ran now (the rest were already in the folder).
        counts: status → rows, over every episode asked for.
        successes: rows that met the spec's success rule.
        wall_s: this run's wall-clock time [s].
        workers: how many episodes ran at once.
        backend: ``local`` or ``ray``.
    """

    name: str
    out_dir: Path
    episodes: int
    ran: int
    counts: dict[str, int] = field(default_factory=dict)
    successes: int = 0
    wall_s: float = 0.0
    workers: int = 1
    backend: str = "local"

    def to_json(self) -> dict[str, Any]:
        """The document ``dexskill sweep --json`` prints.

        Returns:
            name, out_dir, episodes, ran, counts, successes, wall_s, workers, backend and the files.
        """
        return {
            "name": self.name,
            "out_dir": str(self.out_dir),
            "episodes": self.episodes,
            "ran": self.ran,
            "counts": dict(self.counts),
            "successes": self.successes,
            "wall_s": self.wall_s,
            "workers": self.workers,
            "backend": self.backend,
            "results": str(self.out_dir / "results.parquet"),
            "summary": str(self.out_dir / "summary.md"),
        }


def _died(params: EpisodeParams, exc: BaseException) -> EpisodeResult:
    """The row of an episode whose worker failed it (the process died, Ray lost the task)."""
    reason = " ".join(f"the worker failed: {type(exc).__name__}: {exc}".split())
    return EpisodeResult(params.key, EpisodeStatus.ERROR, reason, "".join(traceback.format_exception(exc)))


def run_sweep(
    spec: SweepSpec,
    out_dir: Path,
    *,
    workers: int = 1,
    ray_address: str | None = None,
    resume: bool = False,
    limit: int | None = None,
    on_result: Callable[[EpisodeParams, EpisodeResult], None] | None = None,
    on_start: Callable[[int, int], None] | None = None,
    report: bool = True,
) -> SweepResult:
    """Run a sweep's episodes and write ``results.parquet``, ``summary.md`` and the plots.

    Args:
        spec: the sweep.
        out_dir: the results folder: one file per episode in ``episodes/``, traceback
            files in ``errors/``, the merged table ``results.parquet`` (re-made by atomic
            rename every :data:`MERGE_PERIOD_S` and at the end).
        workers: local processes (``ray_address`` None), or the CPUs of ``--ray local``.
        ray_address: run on Ray instead: ``local``, ``auto`` or ``host:port`` (:class:`RayCluster`).
        resume: skip the episodes already in ``out_dir``; without it a folder that holds a
            sweep is refused.
        limit: run only the first this many episodes of the spec's order.
        on_result: called in the driver after each episode's row is written.
        on_start: called once with the episodes asked for and those already done.
        report: re-make ``summary.md`` and the plots at the end.

    Returns:
        The counts and files.

    Raises:
        ConfigError: ``out_dir`` holds a sweep and ``resume`` is false, ``limit`` below 1,
            fewer than one worker, or Ray cannot be reached.
    """
    episodes = spec.episodes()
    if limit is not None:
        if limit < 1:
            raise ConfigError(f"--limit must be at least 1, got {limit}")
        episodes = episodes[:limit]
    store = SweepStore.open(out_dir, spec, resume=resume)
    done = store.done_keys()
    todo = [e for e in episodes if e.key not in done]
    if on_start is not None:
        on_start(len(episodes), len(episodes) - len(todo))
    start = time.perf_counter()
    backend_name = "ray" if ray_address is not None else "local"

    def backend() -> Backend:
        if ray_address is not None:
            return RayCluster(ray_address, workers=workers, runtime_env=dict(spec.runtime_env))
        return LocalPool(workers)

    ran, used = _run_all(backend, todo, spec, store, episodes, on_result) if todo else (0, workers)
    table = store.merge(episodes)
    if report:
        from dexskill.experiments.sweep_report import write_report

        write_report(table, out_dir, title=spec.name, success_deg=spec.success_deg)
    statuses = table.column("status").to_pylist() if table.num_rows else []
    successes = table.column("success").to_pylist() if table.num_rows else []
    return SweepResult(
        name=spec.name,
        out_dir=out_dir,
        episodes=len(episodes),
        ran=ran,
        counts={s.value: statuses.count(s.value) for s in EpisodeStatus},
        successes=sum(bool(s) for s in successes),
        wall_s=time.perf_counter() - start,
        workers=used,
        backend=backend_name,
    )


def _run_all(
    make_backend: Callable[[], Backend],
    todo: Iterable[EpisodeParams],
    spec: SweepSpec,
    store: SweepStore,
    order: list[EpisodeParams],
    on_result: Callable[[EpisodeParams, EpisodeResult], None] | None,
) -> tuple[int, int]:
    """Run ``todo``, writing each result as it comes; the episodes run and the workers used.

    At most two episodes per worker are in flight, so that a worker process that dies
    (which breaks a local pool) takes only those with it. They run again one at a time
    in a new pool; one that breaks that pool alone is the culprit, and its row says so.
    """
    queue: deque[EpisodeParams] = deque(todo)
    suspects: deque[EpisodeParams] = deque()
    runner = make_backend()
    used, ran = runner.workers, 0
    merged_at = time.monotonic()
    try:
        while queue or suspects:
            alone = bool(suspects)
            source = suspects if alone else queue
            window = 1 if alone else 2 * runner.workers
            in_flight: dict[Future[EpisodeResult], EpisodeParams] = {}
            broken = False
            while (source or in_flight) and not broken:
                while source and len(in_flight) < window:
                    params = source.popleft()
                    in_flight[runner.submit(params, spec.timeout_s)] = params
                finished, _ = concurrent.futures.wait(
                    in_flight, return_when=concurrent.futures.FIRST_COMPLETED
                )
                for future in finished:
                    params = in_flight.pop(future)
                    try:
                        result = future.result()
                    except BrokenProcessPool as exc:
                        broken = True
                        if not alone:
                            suspects.append(params)
                            continue
                        result = _died(params, exc)
                    except Exception as exc:  # Ray's task and worker errors: the episode's row
                        result = _died(params, exc)
                    store.write(params, result, success_deg=spec.success_deg)
                    ran += 1
                    if on_result is not None:
                        on_result(params, result)
                if time.monotonic() - merged_at > MERGE_PERIOD_S:
                    store.merge(order)
                    merged_at = time.monotonic()
            if broken:
                suspects.extend(sorted(in_flight.values(), key=lambda e: e.index))
                runner.close()
                runner = make_backend()
    finally:
        runner.close()
    return ran, used
