"""Run a sweep's episodes on a local process pool or a Ray cluster, one results row each.

:func:`run_sweep` hands every episode of a :class:`~dexskill.experiments.sweep_spec.SweepSpec`
to a backend (:class:`LocalPool`, :class:`RayCluster`) that runs :func:`run_episode`
in its workers, and writes each row as it comes (:class:`~dexskill.experiments.sweep_store.SweepStore`).
Both backends submit the same function and return the same futures; the loop over
them is one. An episode that raises or times out is a row, never the sweep's end.
"""

from __future__ import annotations

import concurrent.futures
import multiprocessing
import os
import socket
import time
import traceback
from collections.abc import Callable, Iterable
from concurrent.futures import Future
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from enum import Enum
from pathlib import Path
from typing import Any, Protocol, cast

from dexskill.core.errors import ConfigError, GraspError, SimulationError
from dexskill.experiments.inhand_rotation import run_rotation
from dexskill.experiments.sweep_spec import EpisodeParams, SweepSpec
from dexskill.experiments.sweep_store import SweepStore

MERGE_PERIOD_S = 10.0
"""How often the running sweep re-makes ``results.parquet`` from the episodes written so far [s]."""

POOL_RESTARTS = 2
"""How many times a pool whose worker died is started again for the episodes it had not finished."""


class EpisodeStatus(Enum):
    """How an episode ended."""

    OK = "ok"  # it ran; its metrics say how well
    INFEASIBLE = "infeasible"  # the planner found no tripod that holds the object
    TIMEOUT = "timeout"  # it outlasted the spec's timeout_s
    ERROR = "error"  # it raised; the reason and a traceback file say why


@dataclass(frozen=True)
class EpisodeResult:
    """What one episode produced, from the worker that ran it.

    Attributes:
        key: the episode's key.
        status: how it ended.
        reason: one line on why it did not end ``ok`` (empty when it did).
        traceback: the traceback's text for an ``error`` (empty otherwise).
        wall_s: the episode's wall-clock time in its worker [s].
        worker: the host and process that ran it, ``host:pid``.
        metrics: ``dexskill rotate --json``'s document (None unless ``ok``).
        grasped: whether the closing routine grasped the object.
    """

    key: str
    status: EpisodeStatus
    reason: str = ""
    traceback: str = ""
    wall_s: float = 0.0
    worker: str = ""
    metrics: dict[str, Any] | None = None
    grasped: bool = False


def _one_blas_thread() -> None:
    """Keep every BLAS and OpenMP pool of this process to one thread: a worker owns one core."""
    from threadpoolctl import threadpool_limits

    threadpool_limits(limits=1)


def run_episode(params: EpisodeParams, *, timeout_s: float) -> EpisodeResult:
    """Run one episode, in whatever process is given it; every failure becomes a result.

    Args:
        params: the episode.
        timeout_s: its wall-clock limit [s] (the rotation run's ``wall_limit_s``).

    Returns:
        The result: ``ok`` with its metrics, or ``infeasible``, ``timeout``, ``error`` with the reason.
    """
    _one_blas_thread()
    worker = f"{socket.gethostname()}:{os.getpid()}"
    start = time.perf_counter()

    def failed(status: EpisodeStatus, exc: BaseException, *, with_traceback: bool = False) -> EpisodeResult:
        text = "".join(traceback.format_exception(exc)) if with_traceback else ""
        reason = " ".join(f"{type(exc).__name__}: {exc}".split())
        return EpisodeResult(params.key, status, reason, text, time.perf_counter() - start, worker)

    try:
        run = run_rotation(params.object.load(), params.options(wall_limit_s=timeout_s))
    except GraspError as exc:
        return failed(EpisodeStatus.INFEASIBLE, exc)
    except SimulationError as exc:
        timed_out = time.perf_counter() - start >= timeout_s
        return failed(EpisodeStatus.TIMEOUT if timed_out else EpisodeStatus.ERROR, exc, with_traceback=True)
    except Exception as exc:  # an episode's bug is its row; the sweep goes on
        return failed(EpisodeStatus.ERROR, exc, with_traceback=True)
    return EpisodeResult(
        params.key,
        EpisodeStatus.OK,
        wall_s=time.perf_counter() - start,
        worker=worker,
        metrics=run.to_json(),
        grasped=run.grasped,
    )


class Backend(Protocol):
    """Runs :func:`run_episode` somewhere and hands back a future of its result."""

    workers: int
    """How many episodes run at once."""

    def submit(self, params: EpisodeParams, timeout_s: float) -> Future[EpisodeResult]:
        """Start one episode.

        Args:
            params: the episode.
            timeout_s: its wall-clock limit [s].

        Returns:
            Its result, when it comes.
        """
        ...

    def close(self) -> None:
        """Stop the workers (pending episodes are cancelled)."""
        ...


class LocalPool:
    """Episodes in ``workers`` processes of this machine, each with one BLAS thread.

    Workers are spawned, not forked: the driver may hold MuJoCo, numba and Ray threads.

    Args:
        workers: the pool's size, at least 1.

    Raises:
        ConfigError: fewer than one worker.
    """

    def __init__(self, workers: int) -> None:
        if workers < 1:
            raise ConfigError(f"--workers must be at least 1, got {workers}")
        self.workers = workers
        self._pool = concurrent.futures.ProcessPoolExecutor(
            max_workers=workers, mp_context=multiprocessing.get_context("spawn"), initializer=_one_blas_thread
        )

    def submit(self, params: EpisodeParams, timeout_s: float) -> Future[EpisodeResult]:
        """Start one episode in the pool.

        Args:
            params: the episode.
            timeout_s: its wall-clock limit [s].

        Returns:
            Its result, when it comes.
        """
        return self._pool.submit(run_episode, params, timeout_s=timeout_s)

    def close(self) -> None:
        """Stop the pool; episodes not started are cancelled."""
        self._pool.shutdown(wait=True, cancel_futures=True)


def ray_reachable(address: str, timeout_s: float = 3.0) -> bool:
    """Whether something listens at a Ray address's ``host:port`` (``ray.init`` hangs when nothing does).

    Args:
        address: ``host:port`` or ``ray://host:port``.
        timeout_s: how long to try [s].

    Returns:
        True when a TCP connection opens.
    """
    host, _, port = address.removeprefix("ray://").rpartition(":")
    try:
        socket.create_connection((host, int(port)), timeout=timeout_s).close()
    except (OSError, ValueError):
        return False
    return True


class RayCluster:
    """Episodes as Ray tasks on a cluster: the one this process is connected to, or one it joins.

    Args:
        address: ``local`` (start a Ray instance here with ``workers`` CPUs), ``auto``
            (the cluster ``ray start`` runs on this machine), or ``host:port`` /
            ``ray://host:port``; ignored when Ray is already initialised (a caller's own
            ``ray.init``).
        workers: CPUs for ``local``; elsewhere the cluster's CPUs decide.
        runtime_env: Ray's runtime environment for the workers (``py_modules``, ``env_vars``, ...).

    Raises:
        ConfigError: Ray is not installed, or nothing listens at ``address``.
    """

    def __init__(self, address: str, *, workers: int = 1, runtime_env: dict[str, Any] | None = None) -> None:
        try:
            import ray
        except ImportError:
            raise ConfigError("--ray needs Ray: pip install 'dexskill[cluster]' (or 'ray>=2.40')") from None
        self._ray = ray
        self._started = False
        if not ray.is_initialized():
            env = dict(runtime_env or {})
            if address == "local":
                ray.init(num_cpus=workers, include_dashboard=False, runtime_env=env or None)
            else:
                if address != "auto" and not ray_reachable(address):
                    raise ConfigError(
                        f"--ray {address}: nothing listens there (start the head: ray start --head)"
                    )
                try:
                    ray.init(address=address, runtime_env=env or None)
                except ConnectionError as exc:
                    raise ConfigError(f"--ray {address}: {' '.join(str(exc).split())}") from None
            self._started = True
        self.workers = max(1, int(ray.cluster_resources().get("CPU", workers)))
        self._task: Any = ray.remote(num_cpus=1, max_retries=0)(cast(Any, run_episode))

    def submit(self, params: EpisodeParams, timeout_s: float) -> Future[EpisodeResult]:
        """Start one episode as a Ray task.

        Args:
            params: the episode.
            timeout_s: its wall-clock limit [s].

        Returns:
            Its result, when it comes.
        """
        future: Future[EpisodeResult] = self._task.remote(params, timeout_s=timeout_s).future()
        return future

    def close(self) -> None:
        """Leave the cluster if this object joined it (a caller's own ``ray.init`` stays)."""
        if self._started:
            self._ray.shutdown()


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

    ran, used = 0, workers
    if todo:
        for attempt in range(POOL_RESTARTS + 1):
            runner = backend()
            used = runner.workers
            try:
                todo = _drain(
                    runner, todo, spec, store, episodes, on_result, last_try=attempt == POOL_RESTARTS
                )
            finally:
                runner.close()
            ran = len(episodes) - len(done) - len(todo)
            if not todo:
                break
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


def _drain(
    runner: Backend,
    todo: Iterable[EpisodeParams],
    spec: SweepSpec,
    store: SweepStore,
    order: list[EpisodeParams],
    on_result: Callable[[EpisodeParams, EpisodeResult], None] | None,
    *,
    last_try: bool,
) -> list[EpisodeParams]:
    """Submit ``todo``, write each result as it comes; the episodes a dead pool left, to run again."""
    pending = {runner.submit(e, spec.timeout_s): e for e in todo}
    again: list[EpisodeParams] = []
    merged_at = time.monotonic()
    for future in concurrent.futures.as_completed(pending):
        params = pending[future]
        try:
            result = future.result()
        except BrokenProcessPool as exc:
            if not last_try:
                again.append(params)
                continue
            result = _died(params, exc)
        except Exception as exc:  # Ray's task and worker errors: the episode's row, not the sweep's end
            result = _died(params, exc)
        store.write(params, result, success_deg=spec.success_deg)
        if on_result is not None:
            on_result(params, result)
        if time.monotonic() - merged_at > MERGE_PERIOD_S:
            store.merge(order)
            merged_at = time.monotonic()
    return sorted(again, key=lambda e: e.index)
