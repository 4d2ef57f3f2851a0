"""Timing of the Allegro driver's 333 Hz loop: jitter and deadline misses, its own process against its thread.

Runs, one after the other, for ``--seconds`` each, the CAN emulator (the hand
alone in the world, stepped every 3 ms) in a subprocess over python-can's
``udp_multicast`` bus, as a real hand streams from its own MCU:

- the bare scheduler: the driver's wait alone (sleep, then spin, on monotonic
  deadlines), an empty cycle;
- baseline: :class:`~dexskill.devices.allegro_can.AllegroCan` in its real-time
  thread (``ClockMode.REALTIME``, SCHED_FIFO where allowed), sharing the
  interpreter with a controller that commands a new target every period and
  computes ``--controller-ms`` of Python besides (the rotation controller's
  iteration and its twin world);
- the driver's cycle in a process of its own (``ClockMode.PROCESS``,
  :mod:`dexskill.devices.allegro_can_process`), the same controller;

each with a 1 s watchdog (the loop is timed for the whole run) and the process
also with the 10 ms one; all once idle and once with a busy-looping subprocess
per other core. Jitter is how late a cycle wakes after its deadline; a miss is
a cycle more than a period late. ``--in-process`` adds the old cases with the
emulator in the driver's process (the tests' virtual bus).

    python bench/bench_can_loop.py [--seconds 60] [--controller-ms 1.0]
"""

from __future__ import annotations

import argparse
import contextlib
import os
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from types import SimpleNamespace

os.environ.setdefault("MUJOCO_GL", "egl")

import can
import numpy as np

from dexskill.devices.allegro_can import AllegroCan, AllegroCanConfig, ClockMode
from dexskill.devices.allegro_can_process import AllegroCanProcess, open_hand
from dexskill.hands.allegro import HOME_POSE
from dexskill.sim.emulators import EmulatedRig

PERIOD_S = 0.003


@dataclass(frozen=True)
class Timing:
    """One case's lateness figures [ms] and its misses."""

    case: str
    cycles: int
    p50_ms: float
    p99_ms: float
    max_ms: float
    misses: int
    faults: str


def _figures(
    case: str, lateness_s: list[float], misses: int, faults: str = "", *, cycles: int | None = None
) -> Timing:
    late = np.array(lateness_s) * 1000
    return Timing(
        case,
        late.size if cycles is None else cycles,
        float(np.percentile(late, 50)),
        float(np.percentile(late, 99)),
        float(late.max()),
        misses,
        faults,
    )


def _per_minute(t: Timing) -> float:
    """Misses per minute of the cycles timed."""
    return t.misses / max(t.cycles * PERIOD_S / 60, 1e-9)


def bare_scheduler(seconds: float) -> Timing:
    """The driver's wait alone, in a thread at the driver's priority: sleep, then spin the last 0.2 ms."""
    result: list[Timing] = []
    thread = threading.Thread(target=lambda: result.append(_bare(seconds)))
    thread.start()
    thread.join()
    return result[0]


def _bare(seconds: float) -> Timing:
    priority = AllegroCanConfig().realtime_priority
    realtime = ""
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority or 50))
    except OSError:
        realtime = "SCHED_FIFO refused"
    lateness: list[float] = []
    misses = 0
    deadline = time.monotonic() + PERIOD_S
    end = deadline + seconds
    while deadline < end:
        wait = deadline - time.monotonic()
        if wait > 2e-4:
            time.sleep(wait - 2e-4)
        while time.monotonic() < deadline:
            pass
        late = time.monotonic() - deadline
        lateness.append(late)
        if late > PERIOD_S:
            misses += 1
            deadline = time.monotonic()
        deadline += PERIOD_S
    return _figures("bare scheduler", lateness, misses, realtime)


OPEN_HAND = SimpleNamespace(
    q_preshape=HOME_POSE, object_pos=np.zeros(3), object_quat=np.array([1.0, 0, 0, 0])
)


CONTROLLER_S = 0.001
"""The controller's own Python work per period [s] (``--controller-ms``)."""


def _control(hand: AllegroCan | AllegroCanProcess, seconds: float) -> str:
    """A controller's load: a new target every period (the medial joints swinging ±0.2 rad at 0.5 Hz)
    and :data:`CONTROLLER_S` of pure Python (it holds the GIL, as the controller's iteration does).

    Returns the fault that ended it early, or "".
    """
    start = hand.time_s
    try:
        for k in range(round(seconds / PERIOD_S)):
            target = HOME_POSE.copy()
            target[2::4] += 0.2 * np.sin(2 * np.pi * 0.5 * k * PERIOD_S)
            hand.command_joints(target)
            hand.tactile_frames()
            busy_until = time.perf_counter() + CONTROLLER_S
            while time.perf_counter() < busy_until:
                pass
            hand.step(1)
    except Exception as exc:  # a watchdog fault is a result here, not a crash
        return f"{type(exc).__name__} at {hand.time_s - start:.2f} s: {exc}"
    return ""


def _timing(name: str, hand: AllegroCan | AllegroCanProcess, faults: str) -> Timing:
    stats = hand.stats
    if not stats.realtime:
        faults = f"SCHED_FIFO refused; {faults}"
    # The process keeps the last 65,536 cycles' lateness: the percentiles are theirs, the misses all cycles'.
    return _figures(name, list(stats.lateness_s), stats.deadline_misses, faults, cycles=stats.cycles)


def emulator_process(group: str) -> None:
    """Run the paced CAN emulator (the hand alone) on a udp_multicast group until killed."""
    from dexskill.sim.emulators import AllegroEmulator

    world = EmulatedRig().world(OPEN_HAND, None, seed=0)
    emulator = AllegroEmulator(world, can.Bus(interface="udp_multicast", channel=group), paced=True)
    with contextlib.suppress(OSError):  # a real hand streams from its own MCU: the emulator below the driver
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(40))
    emulator.start()
    while True:
        time.sleep(1.0)


def _wait_for_hand(bus: can.BusABC, *, timeout_s: float) -> None:
    request = can.Message(arbitration_id=0x200, is_remote_frame=True, dlc=8, is_extended_id=False)
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        bus.send(request)
        reply = bus.recv(timeout=0.5)
        while reply is not None and reply.is_remote_frame:
            reply = bus.recv(timeout=0.5)
        if reply is not None:
            return
    raise SystemExit(f"the emulator process did not answer within {timeout_s:g} s")


def driver_apart(
    seconds: float, *, watchdog_s: float = 0.010, clock: ClockMode = ClockMode.REALTIME
) -> Timing:
    """The driver and the controller in this process; the emulator in a subprocess over udp_multicast.

    With the 10 ms watchdog a pause of the emulator's process ends the run with a fault;
    ``watchdog_s=1.0`` times the driver's loop for the whole run. ``clock``: the driver's cycle in
    this process's thread (REALTIME) or in a process of its own (PROCESS).
    """
    group = f"239.74.{os.getpid() % 250}.{(os.getpid() // 250) % 250 + 1}"
    proc = subprocess.Popen([sys.executable, __file__, "--emulate", group])
    try:
        bus = can.Bus(interface="udp_multicast", channel=group)
        _wait_for_hand(bus, timeout_s=60.0)  # the subprocess imports and builds its world
        config = AllegroCanConfig(clock=clock, watchdog_s=watchdog_s)
        if clock is ClockMode.PROCESS:
            bus.shutdown()  # the cycle's process opens its own
            hand: AllegroCan | AllegroCanProcess = open_hand("udp_multicast", group, config)
        else:
            hand = AllegroCan(bus, config)
        with hand:
            faults = _control(hand, seconds)
            where = "its own process" if clock is ClockMode.PROCESS else "a thread (baseline)"
            return _timing(f"driver in {where}, watchdog {watchdog_s * 1000:g} ms", hand, faults)
    finally:
        proc.kill()
        proc.wait()


def driver_with_emulator(seconds: float, *, watchdog_s: float = 0.010) -> Timing:
    """Driver, controller and emulator in one process (the tests' virtual bus), sharing the GIL.

    With the 10 ms watchdog a late emulator ends the run with a fault; ``watchdog_s=1.0`` lets the
    loop be timed for the whole run.
    """
    rig = EmulatedRig(driver=AllegroCanConfig(clock=ClockMode.REALTIME, watchdog_s=watchdog_s), paced=True)
    with rig.emulate(rig.world(OPEN_HAND, None, seed=0)) as parts:
        faults = _control(parts.driver, seconds)
        suffix = "" if watchdog_s == 0.010 else f", watchdog {watchdog_s:g} s"
        return _timing(f"driver + controller + emulator in one process{suffix}", parts.driver, faults)


@contextlib.contextmanager
def other_cores_busy() -> Iterator[int]:
    """A busy-looping subprocess on every core but one."""
    n = max(1, (os.cpu_count() or 2) - 1)
    procs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(n)]
    try:
        yield n
    finally:
        for p in procs:
            p.kill()
            p.wait()


def main() -> None:
    global CONTROLLER_S
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--controller-ms", type=float, default=CONTROLLER_S * 1000)
    parser.add_argument("--switch-interval-s", type=float, default=None)
    parser.add_argument("--emulate", metavar="GROUP", help=argparse.SUPPRESS)
    parser.add_argument("--in-process", action="store_true", help="add the emulator-in-one-process cases")
    parser.add_argument("--idle-only", action="store_true", help="skip the other-core-busy repeat")
    args = parser.parse_args()
    if args.emulate:
        emulator_process(args.emulate)
        return
    CONTROLLER_S = args.controller_ms / 1000
    if args.switch_interval_s is not None:
        sys.setswitchinterval(args.switch_interval_s)
    print(f"GIL switch interval {sys.getswitchinterval() * 1000:g} ms", flush=True)
    print(f"controller work {args.controller_ms:g} ms per period", flush=True)
    rows = []
    print(f"load average before: {os.getloadavg()} on {os.cpu_count()} cores", flush=True)
    for loaded in (False,) if args.idle_only else (False, True):
        with other_cores_busy() if loaded else contextlib.nullcontext(0) as busy:
            suffix = f", {busy} other core(s) busy" if loaded else ""
            cases: tuple[Callable[[float], Timing], ...] = (
                bare_scheduler,
                lambda s: driver_apart(s, watchdog_s=1.0),
                lambda s: driver_apart(s, watchdog_s=1.0, clock=ClockMode.PROCESS),
                lambda s: driver_apart(s, clock=ClockMode.PROCESS),
            )
            if args.in_process:
                cases += (driver_with_emulator, lambda s: driver_with_emulator(s, watchdog_s=1.0))
            for case in cases:
                t = case(args.seconds)
                rows.append((t, suffix))
                print(
                    f"{t.case}{suffix}: {t.cycles} cycles, p50 {t.p50_ms:.3f} ms, p99 {t.p99_ms:.3f} ms, "
                    f"max {t.max_ms:.2f} ms, misses {t.misses} ({_per_minute(t):.1f}/min) "
                    f"{t.faults} [load {os.getloadavg()[0]:.2f}]",
                    flush=True,
                )
    print("\n| case | cycles | p50 [ms] | p99 [ms] | max [ms] | misses (> 3 ms late) | misses/min | faults |")
    print("|---|---:|---:|---:|---:|---:|---:|---|")
    for t, suffix in rows:
        per_min = _per_minute(t)
        print(
            f"| {t.case}{suffix} | {t.cycles} | {t.p50_ms:.3f} | {t.p99_ms:.3f} | {t.max_ms:.2f} "
            f"| {t.misses} | {per_min:.1f} | {t.faults or 'none'} |"
        )
    base = {suffix: t for t, suffix in rows if "baseline" in t.case}
    for t, suffix in rows:
        if "own process" in t.case and suffix in base:
            b = base[suffix]
            print(
                f"{t.case}{suffix}: p99 {t.p99_ms:.3f} ms against the thread's {b.p99_ms:.3f} ms "
                f"(ratio {t.p99_ms / max(b.p99_ms, 1e-9):.3f}); misses {t.misses} against {b.misses}"
            )


if __name__ == "__main__":
    main()
