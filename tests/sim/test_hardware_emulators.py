"""The drivers on the byte-level emulators: the PID through the bus, the guards, and every injected fault.

The hand alone (no object) keeps each test short; the rotation on the emulators
is tests/sim/test_emulated_rotation.py.
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import signal
import threading
import time
from types import SimpleNamespace

import can
import numpy as np
import pytest

from dexskill.core.errors import ConfigError, DeviceError, SafetyStop
from dexskill.devices import allegro_protocol as proto
from dexskill.devices.allegro_can import AllegroCanConfig, ClockMode, FaultKind, open_bus
from dexskill.devices.wts_ft import SensorUnplugged, WtsFt, WtsFtSet
from dexskill.hands.allegro import HOME_POSE
from dexskill.sim.emulators import BusFaults, EmulatedRig, WtsEmulator
from dexskill.sim.world import World

OPEN = SimpleNamespace(q_preshape=HOME_POSE, object_pos=np.zeros(3), object_quat=np.array([1.0, 0, 0, 0]))
TARGET = HOME_POSE + np.array([0.1, 0.2, -0.2, 0.1] * 3 + [0.1, 0.1, 0.1, -0.1])


@contextlib.contextmanager
def rig(faults: BusFaults | None = None, *, paced: bool = False, **driver):
    config = AllegroCanConfig(clock=ClockMode.LOCKSTEP, **driver)
    r = EmulatedRig(faults=faults or BusFaults(), driver=config, paced=paced)
    world = r.world(OPEN, None, seed=0)
    with r.emulate(world) as parts:
        yield world, parts


def test_the_pid_through_the_bus_follows_the_world_s_own_servo():
    # Two paths: torques computed on the PC and sent as bytes, against MuJoCo's position actuator.
    direct = World(q_initial=HOME_POSE)
    direct.command_joints(TARGET)
    direct.step(200)
    with rig() as (world, parts):
        parts.driver.command_joints(TARGET)
        parts.driver.step(200)
        assert world.time_s == pytest.approx(direct.time_s)
        assert np.max(np.abs(world.joint_positions() - TARGET)) < 0.02
        assert np.max(np.abs(world.joint_positions() - direct.joint_positions())) < 0.01
        # The driver reads what the world holds, to the encoder's count.
        assert np.max(np.abs(parts.driver.joint_positions() - world.joint_positions())) <= proto.RAD_PER_COUNT
        # What the hand applies is what the driver sent.
        assert np.array_equal(parts.emulator.torques_nm, parts.driver.torques_nm)


def test_torques_are_clamped_and_targets_beyond_a_limit_refused():
    with rig(torque_limit_nm=0.1) as (_, parts):
        far = TARGET.copy()
        far[1] = 1.5
        parts.driver.command_joints(far)
        parts.driver.step(2)
        assert np.max(np.abs(parts.driver.torques_nm)) == pytest.approx(0.1)
        bad = far.copy()
        bad[12] = 0.0  # the thumb's first joint starts at 0.263 rad
        with pytest.raises(SafetyStop, match=r"joint 12 command 0\.0000 rad is outside its limits"):
            parts.driver.command_joints(bad)
        assert np.array_equal(parts.driver.q_target, far)


def test_ten_percent_frame_loss_is_ridden_out():
    with rig(BusFaults(drop_probability=0.1)) as (world, parts):
        parts.driver.command_joints(TARGET)
        parts.driver.step(300)
        stats = parts.driver.stats
        assert parts.driver.latched is None
        assert stats.incomplete_cycles > 0.2 * stats.cycles  # 1 − 0.9⁴ ≈ 34 % of periods miss a frame
        assert np.max(np.abs(world.joint_positions() - TARGET)) < 0.02


def test_bit_flipped_frames_are_rejected_and_counted():
    with rig() as (world, parts):
        # From the first period on: a flip during the start-up is read again until two frames agree.
        parts.emulator.faults = BusFaults(bitflip_probability=0.05)
        parts.driver.command_joints(TARGET)
        worst = 0.0
        for _ in range(200):
            parts.driver.step(1)
            worst = max(
                worst, float(np.max(np.abs(parts.driver.joint_positions() - world.joint_positions())))
            )
        flipped = parts.emulator.stats.flipped
        assert flipped > 0
        assert parts.driver.stats.rejected_frames == flipped
        assert sum(f.kind is FaultKind.CORRUPT_FRAME for f in parts.driver.faults) == flipped
        assert worst < 0.05  # a flipped angle never reached the controller (the last good one stands)


def _frames(listener: can.BusABC) -> list[can.Message]:
    out = []
    while (msg := listener.recv(timeout=0)) is not None:
        out.append(msg)
    return out


def test_a_stalled_bus_zeroes_the_torque_within_10_ms():
    # In lock step the hand's clock is the world's: the watchdog's 10 ms are three silent periods.
    with rig(reply_timeout_s=0.02) as (world, parts):
        listener = can.Bus(interface="virtual", channel=parts.channel)
        parts.driver.command_joints(TARGET)
        parts.driver.step(20)
        stalled_at_s = parts.driver.time_s
        parts.emulator.faults = BusFaults(stall_after_s=world.time_s)
        with pytest.raises(DeviceError, match=r"watchdog: no position frame for .* ms \(watchdog 10 ms\)"):
            parts.driver.step(100)
        fault = parts.driver.latched
        frames = _frames(listener)
        listener.shutdown()
    assert fault is not None and fault.kind is FaultKind.WATCHDOG
    assert 0 < fault.time_s - stalled_at_s <= 0.010
    torque_sets = [m for m in frames if proto.message_of(m.arbitration_id)[0] == proto.MSG_TORQUE + 3]
    live = [any(m.data) for m in torque_sets]
    assert live[0] and not live[-1]
    first_zero = live.index(False)
    assert not any(live[first_zero:])  # zero from the fault on
    assert first_zero <= 20 + 3  # the stall began after the 20th set: zero by the third silent period


def test_the_real_time_loop_runs_the_pid_and_stops_on_an_emergency_stop():
    # The driver's own thread paces the cycle (a generous watchdog: this machine's other load is no fault).
    with rig(paced=True, watchdog_s=0.2) as (world, parts):
        parts.driver.command_joints(TARGET)
        parts.driver.step(200)
        assert np.max(np.abs(world.joint_positions() - TARGET)) < 0.05
        assert len(parts.driver.stats.lateness_s) >= 200
        threading.Timer(0.02, parts.driver.emergency_stop, args=("test button",)).start()
        with pytest.raises(SafetyStop, match="emergency stop: test button"):
            parts.driver.step(100_000)
        assert not np.any(parts.driver.torques_nm)


def test_an_emergency_stop_from_another_thread_zeroes_the_torque():
    with rig() as (_, parts):
        parts.driver.command_joints(TARGET)
        parts.driver.step(10)
        threading.Timer(0.02, parts.driver.emergency_stop, args=("test button",)).start()
        with pytest.raises(SafetyStop, match="emergency stop: test button"):
            for _ in range(100_000):
                parts.driver.step(1)
        assert not np.any(parts.driver.torques_nm)
        for _ in range(1000):  # the emulator's thread takes the zeros when it next reads the bus
            if not np.any(parts.emulator.torques_nm):
                break
            time.sleep(0.001)
        assert not np.any(parts.emulator.torques_nm)  # the hand got the zeros


def test_sigint_stops_the_hand_and_the_driver_restores_the_handler():
    before = signal.getsignal(signal.SIGINT)
    with rig() as (_, parts):
        parts.driver.command_joints(TARGET)
        threading.Timer(0.05, os.kill, args=(os.getpid(), signal.SIGINT)).start()
        with pytest.raises(KeyboardInterrupt):
            for _ in range(100_000):
                parts.driver.step(1)
        assert parts.driver.latched is not None and "SIGINT" in parts.driver.latched.detail
        assert not np.any(parts.driver.torques_nm)
    assert signal.getsignal(signal.SIGINT) is before


def test_no_such_can_channel_is_named():
    with pytest.raises(ConfigError, match=r"no such CAN channel 'nosuchcan7' \(interface socketcan\)"):
        open_bus("socketcan", "nosuchcan7")
    with pytest.raises(ConfigError, match="allowed: socketcan, pcan, virtual"):
        open_bus("kvaser", "0")


def test_a_silent_bus_is_no_hand():
    channel = "dexskill-test-empty"
    from dexskill.devices.allegro_can import AllegroCan

    with (
        pytest.raises(DeviceError, match=r"no Allegro v4 hand answered the hand-info request within 0\.05 s"),
        AllegroCan(open_bus("virtual", channel), AllegroCanConfig(reply_timeout_s=0.05)),
    ):
        pass


# ---------------------------------------------------------------------------------------------- WTS-FT


@contextlib.contextmanager
def pads(*tags: str, **kwargs):
    emulators = [WtsEmulator(tag, **kwargs) for tag in tags]
    try:
        yield emulators
    finally:
        for e in emulators:
            e.close()


def test_pads_are_identified_by_their_tags_and_must_come_in_order():
    with pads("index", "middle", "ring", "thumb") as ems:
        ports = [e.port for e in ems]
        swapped = [ports[1], ports[0], *ports[2:]]
        with pytest.raises(
            ConfigError, match=rf"port '{ports[1]}' is the middle fingertip, given in the index's"
        ):
            WtsFtSet.open(swapped)
        tactile = WtsFtSet.open(ports)
        assert [s.finger.label for s in tactile.sensors] == ["index", "middle", "ring", "thumb"]
        tactile.close()


def test_a_port_with_another_matrix_is_not_a_wts_ft():
    not_ours = r"is not a WTS-FT of the Allegro's tips: matrix 16 × 16"
    with pads("index", matrix=(16, 16, 100, 100)) as (e,), pytest.raises(ConfigError, match=not_ours):
        WtsFt.open(e.port)
    no_finger = "device tag 'pinky' names no finger; allowed: index, middle"
    with pads("pinky") as (e,), pytest.raises(ConfigError, match=no_finger):
        WtsFt.open(e.port)


def test_corrupt_tactile_frames_are_rejected_and_counted():
    rng = np.random.default_rng(3)
    with pads("ring", corrupt_probability=0.3, rng=rng) as (e,), WtsFt.open(e.port) as sensor:
        sensor.start()
        sent = []
        for k in range(1, 60):
            counts = rng.integers(0, 4096, size=(8, 4))
            e.publish(counts, k)
            sent.append(counts)
            sensor.poll(wait_for_ms=k, wait_s=0.005)
        sensor.poll(wait_for_ms=59, wait_s=0.2)
        assert e.frames_corrupted > 0
        assert sensor.stats.corrupt == e.frames_corrupted
        assert sensor.stats.frames == e.frames_sent - e.frames_corrupted
        if sensor.latest_stamp_ms == 59:
            assert np.array_equal(sensor.latest.counts, sent[-1])


def test_an_unplugged_pad_is_a_named_error():
    with pads("thumb") as (e,), WtsFt.open(e.port, timeout_s=0.05) as sensor:
        sensor.start()
        e.publish(np.zeros((8, 4)), 1)
        sensor.poll(wait_for_ms=1, wait_s=0.2)
        e.unplug()
        with pytest.raises(SensorUnplugged, match=rf"WTS-FT {e.port} \(thumb\)"):
            sensor.poll(wait_for_ms=2, wait_s=0.2)


def test_fault_settings_are_checked():
    with pytest.raises(ConfigError, match="drop_probability: must be <= 1"):
        BusFaults(drop_probability=1.5)
    with pytest.raises(ConfigError, match="unplug_finger must be 0…3"):
        dataclasses.replace(BusFaults(), unplug_finger=4)
