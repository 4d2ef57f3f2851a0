"""Timing of the Allegro driver's 333 Hz loop: jitter and deadline misses, against the bare scheduler.

Runs, one after the other in one process, for ``--seconds`` each:

- baseline: the driver's scheduler alone (the same sleep-then-spin wait on
  monotonic deadlines), with an empty cycle;
- driver: :class:`~dexskill.devices.allegro_can.AllegroCan` in its real-time
  thread (SCHED_FIFO where allowed), a controller in the main thread commanding
  a new joint target every period, and the CAN emulator (the hand alone in the
  world, stepped every 3 ms) in another process over python-can's
  ``udp_multicast`` bus: the driver's process holds the driver and the
  controller only, as with a real hand;
- the same with the emulator in the driver's process (the tests' virtual bus),
  sharing its GIL; with the 10 ms watchdog, and with 1 s to time the whole run;

each once on an idle machine and once with a busy-looping subprocess per
other core. Jitter is how late a cycle wakes after its deadline; a miss is a
cycle more than a period late.

    python bench/bench_can_loop.py [--seconds 60]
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


def _figures(case: str, lateness_s: list[float], misses: int, faults: str = "") -> Timing:
    late = np.array(lateness_s) * 1000
    return Timing(
        case,
        late.size,
        float(np.percentile(late, 50)),
        float(np.percentile(late, 99)),
        float(late.max()),
        misses,
        faults,
    )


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


def _control(hand: AllegroCan, seconds: float) -> str:
    """A controller's load: a new target every period, the medial joints swinging ±0.2 rad at 0.5 Hz.

    Returns the fault that ended it early, or "".
    """
    start = hand.time_s
    try:
        for k in range(round(seconds / PERIOD_S)):
            target = HOME_POSE.copy()
            target[2::4] += 0.2 * np.sin(2 * np.pi * 0.5 * k * PERIOD_S)
            hand.command_joints(target)
            hand.tactile_frames()
            hand.step(1)
    except Exception as exc:  # a watchdog fault is a result here, not a crash
        return f"{type(exc).__name__} at {hand.time_s - start:.2f} s: {exc}"
    return ""


def _timing(name: str, hand: AllegroCan, faults: str) -> Timing:
    stats = hand.stats
    if not stats.realtime:
        faults = f"SCHED_FIFO refused; {faults}"
    return _figures(name, list(stats.lateness_s), stats.deadline_misses, faults)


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


def driver_apart(seconds: float, *, watchdog_s: float = 0.010) -> Timing:
    """The driver and the controller in this process; the emulator in a subprocess over udp_multicast.

    With the 10 ms watchdog a pause of the emulator's process ends the run with a fault;
    ``watchdog_s=1.0`` times the driver's loop for the whole run.
    """
    group = f"239.74.{os.getpid() % 250}.{(os.getpid() // 250) % 250 + 1}"
    proc = subprocess.Popen([sys.executable, __file__, "--emulate", group])
    try:
        bus = can.Bus(interface="udp_multicast", channel=group)
        _wait_for_hand(bus, timeout_s=60.0)  # the subprocess imports and builds its world
        with AllegroCan(bus, AllegroCanConfig(clock=ClockMode.REALTIME, watchdog_s=watchdog_s)) as hand:
            faults = _control(hand, seconds)
            suffix = "" if watchdog_s == 0.010 else f", watchdog {watchdog_s:g} s"
            return _timing(f"driver + controller; emulator in another process{suffix}", hand, faults)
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
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--switch-interval-s", type=float, default=None)
    parser.add_argument("--emulate", metavar="GROUP", help=argparse.SUPPRESS)
    parser.add_argument("--only-apart", action="store_true", help="time only the emulator-apart cases")
    args = parser.parse_args()
    if args.emulate:
        emulator_process(args.emulate)
        return
    if args.switch_interval_s is not None:
        sys.setswitchinterval(args.switch_interval_s)
    print(f"GIL switch interval {sys.getswitchinterval() * 1000:g} ms", flush=True)
    rows = []
    print(f"load average before: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores", flush=True)
    for loaded in (False, True):
        with other_cores_busy() if loaded else contextlib.nullcontext(0) as busy:
            suffix = f", {busy} other core(s) busy" if loaded else ""
            cases: tuple[Callable[[float], Timing], ...] = (
                bare_scheduler,
                driver_apart,
                lambda s: driver_apart(s, watchdog_s=1.0),
            )
            if not args.only_apart:
                cases += (driver_with_emulator, lambda s: driver_with_emulator(s, watchdog_s=1.0))
            for case in cases:
                t = case(args.seconds)
                rows.append((t, suffix))
                print(
                    f"{t.case}{suffix}: {t.cycles} cycles, p50 {t.p50_ms:.3f} ms, p99 {t.p99_ms:.3f} ms, "
                    f"max {t.max_ms:.2f} ms, misses {t.misses} {t.faults}",
                    flush=True,
                )
    print("\n| case | cycles | p50 [ms] | p99 [ms] | max [ms] | misses (> 3 ms late) | faults |")
    print("|---|---:|---:|---:|---:|---:|---|")
    for t, suffix in rows:
        print(
            f"| {t.case}{suffix} | {t.cycles} | {t.p50_ms:.3f} | {t.p99_ms:.3f} | {t.max_ms:.2f} "
            f"| {t.misses} "
            f"| {t.faults or 'none'} |"
        )
    base = {suffix: t for t, suffix in rows if t.case == "bare scheduler"}
    for t, suffix in rows:
        if t.case != "bare scheduler":
            bare = base[suffix].p99_ms
            print(f"p99 {t.case}{suffix}: {t.p99_ms:.3f} ms against the bare scheduler's {bare:.3f} ms")


if __name__ == "__main__":
    main()
