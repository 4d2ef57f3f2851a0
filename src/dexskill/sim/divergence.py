"""When the simulation has gone wrong: MuJoCo's warnings routed to a logger, and divergence told apart.

A world that diverges (an object too heavy for its inertia, a force far beyond
what the hand can hold) ends in :class:`dexskill.core.errors.SimulationError` at the
first control period that shows it: a non-finite or huge state, a MuJoCo
warning that it reset the data, or time that did not advance. MuJoCo's own
warnings go to the ``dexskill.sim`` logger, rate-limited, never to
``MUJOCO_LOG.TXT`` (:func:`route_mujoco_warnings`).
"""

from __future__ import annotations

import logging
import threading
import time

import mujoco
import numpy as np

from dexskill.core.errors import SimulationError
from dexskill.hands.allegro import N_JOINTS
from dexskill.sim import kernels

LOGGER = logging.getLogger("dexskill.sim")
"""Where MuJoCo's warnings go (:func:`route_mujoco_warnings`). A library logs; the application
decides where to (the NullHandler keeps Python's last-resort handler from printing them)."""
LOGGER.addHandler(logging.NullHandler())

_W = mujoco.mjtWarning
_DIVERGED = {
    int(_W.mjWARN_BADQPOS): "bad qpos",
    int(_W.mjWARN_BADQVEL): "bad qvel",
    int(_W.mjWARN_BADQACC): "bad qacc",
    int(_W.mjWARN_BADCTRL): "bad ctrl",
    int(_W.mjWARN_CONTACTFULL): "contact buffer full",
    int(_W.mjWARN_CNSTRFULL): "constraint buffer full",
}
"""MuJoCo's warnings that mean the physics diverged (it resets the data on the bad-value ones)."""
FATAL_WARNINGS = np.array([w in _DIVERGED for w in range(int(_W.mjNWARNING))])
"""Per MuJoCo warning (``mjNWARNING``,) bool: whether it is one of those; for `kernels.unsound_state`."""


class MujocoWarningLog:
    """MuJoCo's warning handler: each message to :data:`LOGGER`, at most ``burst`` per ``window_s``.

    A diverging simulation warns at every step (MuJoCo resets its data, which clears the
    counter that would keep the warning to once); the rest of a window is counted and
    reported in one line when the next window opens.

    Args:
        burst: the most messages logged per window.
        window_s: the window's length [s], on the monotonic clock.
    """

    def __init__(self, *, burst: int = 10, window_s: float = 10.0) -> None:
        self.burst = burst
        self.window_s = window_s
        self._lock = threading.Lock()  # MuJoCo may warn from several threads
        self._window_start = -np.inf
        self._logged = 0
        self._suppressed = 0

    def __call__(self, message: str) -> None:
        now = time.monotonic()
        with self._lock:
            if now - self._window_start >= self.window_s:
                if self._suppressed:
                    LOGGER.warning(
                        "MuJoCo: %d more warnings in the last %g s", self._suppressed, self.window_s
                    )
                self._window_start, self._logged, self._suppressed = now, 0, 0
            if self._logged >= self.burst:
                self._suppressed += 1
                return
            self._logged += 1
        LOGGER.warning("MuJoCo: %s", message.strip())


def route_mujoco_warnings() -> bool:
    """Send MuJoCo's warnings to the ``dexskill.sim`` logger instead of ``MUJOCO_LOG.TXT`` and stdout.

    MuJoCo's default handler appends every warning to ``MUJOCO_LOG.TXT`` in the working
    directory (a diverging simulation writes one per step). The handler is process-wide;
    every :class:`World` installs it, unless the application has set its own
    (``mujoco.set_mju_user_warning``), which is left alone. Errors need nothing: the Python
    bindings raise them as exceptions. Returns whether this call installed it.
    """
    if mujoco.get_mju_user_warning() is not None:
        return False
    mujoco.set_mju_user_warning(MujocoWarningLog())
    return True


def unsound_state_numpy(qpos: np.ndarray, qvel: np.ndarray, warnings: np.ndarray) -> int:
    """:func:`dexskill.sim.kernels.unsound_state` in numpy, for the reference path.

    Args:
        qpos: MuJoCo's ``data.qpos`` (nq,).
        qvel: MuJoCo's ``data.qvel`` (nv,).
        warnings: MuJoCo's warning counters, ``data.warning.number`` (mjNWARNING,).

    Returns:
        The same code as the compiled kernel: ``STATE_SOUND`` (0) when nothing diverged.
    """
    with np.errstate(invalid="ignore"):
        if not np.all(np.abs(qpos) <= kernels.MAX_STATE_VALUE):
            return kernels.STATE_BAD_QPOS
        if not np.all(np.abs(qvel) <= kernels.MAX_STATE_VALUE):
            return kernels.STATE_BAD_QVEL
    raised = np.flatnonzero(FATAL_WARNINGS & (warnings > 0))
    return kernels.STATE_WARNING + int(raised[0]) if raised.size else kernels.STATE_SOUND


def fatal_error(exc: Exception, t_s: float, where: str | None) -> SimulationError:
    """MuJoCo's fatal error as a SimulationError that names the object and the time.

    Args:
        exc: the error MuJoCo raised (``mujoco.FatalError``).
        t_s: the simulation time before the failed step [s].
        where: the object spec's ``where``; None for the hand alone.

    Returns:
        The error to raise.
    """
    where = where if where is not None else "the world"
    return SimulationError(f"{where}: MuJoCo stopped at t = {t_s:.3f} s: {' '.join(str(exc).split())}")


def diverged_error(code: int, t_before_s: float, data: mujoco.MjData, where: str | None) -> SimulationError:
    """The SimulationError that says what diverged in the control period from ``t_before_s``.

    Args:
        code: from :func:`dexskill.sim.kernels.unsound_state` (or :func:`unsound_state_numpy`);
            ``STATE_SOUND`` when only time failed to advance.
        t_before_s: the simulation time at the start of the period [s].
        data: the world's data after the period.
        where: the object spec's ``where``; None for the hand alone.

    Returns:
        The error to raise.
    """
    if code == kernels.STATE_BAD_QPOS:
        what = "positions became non-finite or huge"
    elif code == kernels.STATE_BAD_QVEL:
        what = "velocities became non-finite or huge"
    elif code >= kernels.STATE_WARNING:
        w = code - kernels.STATE_WARNING
        info = int(data.warning.lastinfo[w])
        what = f"MuJoCo: {_DIVERGED[w]}"
        if w in (_W.mjWARN_BADQPOS, _W.mjWARN_BADQVEL, _W.mjWARN_BADQACC):
            body = "the object's" if where is not None and info >= N_JOINTS else "the hand's"
            what += f" at DOF {info}, {body}, and it reset the simulation"
    else:
        what = f"time went from {t_before_s:.6g} s to {float(data.time):.6g} s"
    if where is None:
        return SimulationError(f"the world: the simulation diverged at t = {t_before_s:.3f} s ({what})")
    return SimulationError(
        f"{where}: the simulation diverged at t = {t_before_s:.3f} s ({what}); check the "
        "object's mass, size and com_offset, and the forces applied to it"
    )
