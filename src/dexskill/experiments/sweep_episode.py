"""One sweep episode, run in whatever process is given it: its status and its result.

:func:`run_episode` runs the rotation experiment for an
:class:`~dexskill.experiments.sweep_spec.EpisodeParams` and turns every way it can
end (metrics, no tripod, a wall-clock overrun, an exception) into an
:class:`EpisodeResult`; the backends of :mod:`dexskill.experiments.sweep_backends` call it.
"""

from __future__ import annotations

import os
import socket
import time
import traceback
from dataclasses import dataclass
from enum import Enum
from typing import Any

from dexskill.core.errors import GraspError, SimulationError
from dexskill.experiments.inhand_rotation import run_rotation
from dexskill.experiments.sweep_spec import EpisodeParams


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


def one_blas_thread() -> None:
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
    one_blas_thread()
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
