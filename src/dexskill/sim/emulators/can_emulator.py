"""An Allegro v4 hand on a CAN bus, its physics a :class:`~dexskill.sim.World` driven by torque.

The emulator answers the v4 protocol (:mod:`dexskill.devices.allegro_protocol`)
on a python-can bus: hand info, serial, the period, servo on and off. Each
torque it receives is applied to the world's joints for a whole control
period (``qfrc_applied``), the world built by :func:`torque_world` so that
its own servo is idle and gravity is the PC's to compensate. ``paced=False``
steps the world when the thumb's torque frame (the last of a set) arrives;
``paced=True`` steps it every period of wall time, as a real hand streams.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import can
import numpy as np

from dexskill.devices import allegro_protocol as proto
from dexskill.hands.allegro import N_JOINTS
from dexskill.hands.allegro_mjcf import ServoGains
from dexskill.hands.servo import ServoConfig
from dexskill.sim.emulators.faults import NO_FAULTS, BusFaults
from dexskill.sim.scene import SceneOptions
from dexskill.sim.world import World
from dexskill.sim.world_config import WorldConfig

IDLE_KP = 1e-6
"""The world's actuator stiffness under torque control [N m/rad]: its servo does (almost) nothing."""

TORQUE_WORLD = WorldConfig(
    scene=SceneOptions(gains=ServoGains(kp=IDLE_KP, kv=0.0)),
    servo=ServoConfig(ki=0.0, gravity_compensation=False),
)
"""A world whose joints move only by the torques applied to them; gravity acts on the links."""


@dataclass
class EmulatorStats:
    """What the emulator did: periods stepped, frames received and sent, faults injected."""

    periods: int = 0
    torque_frames: int = 0
    position_frames: int = 0
    dropped: int = 0
    delayed: int = 0
    flipped: int = 0


class AllegroEmulator:
    """The hand's side of the bus.

    Args:
        world: a world built with :data:`TORQUE_WORLD`'s config (the emulator applies torques).
        bus: the emulator's end of the bus (a python-can virtual bus).
        paced: step every period of wall time instead of on each torque set.
        faults: what to inject into the position frames.
        rng: draws the faults.
        after_step: called after each period, before the positions go out (the tactile ports).
        max_torque_nm: the motors' limit [N m].
    """

    def __init__(
        self,
        world: World,
        bus: can.BusABC,
        *,
        paced: bool = False,
        faults: BusFaults = NO_FAULTS,
        rng: np.random.Generator | None = None,
        after_step: Callable[[World], None] | None = None,
        max_torque_nm: float = 0.7,
        device_id: int = 0,
    ) -> None:
        self.world = world
        self.bus = bus
        self.paced = paced
        self.faults = faults
        self._rng = rng if rng is not None else np.random.default_rng(0)
        self._after_step = after_step
        self._max_torque_nm = max_torque_nm
        self._device = device_id
        self.torques_nm = np.zeros(N_JOINTS)
        self.servo_on = False
        self.streaming = False
        self.stats = EmulatorStats()
        self._held: list[can.Message] = []
        self._running = False
        self._thread: threading.Thread | None = None
        self.error: BaseException | None = None
        """What ended the emulator's thread, if it failed (a diverged world)."""

    def start(self) -> None:
        """Answer the bus from a thread of its own."""
        self._running = True
        self._thread = threading.Thread(target=self._run, name="allegro-emulator", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Stop the thread and shut the bus."""
        self._running = False
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None
        self.bus.shutdown()

    @property
    def stalled(self) -> bool:
        """Whether the stall fault has begun: the hand answers nothing."""
        return self.world.time_s >= self.faults.stall_after_s

    def _run(self) -> None:
        try:
            if self.paced:
                self._run_paced()
            else:
                while self._running:
                    msg = self.bus.recv(timeout=0.02)
                    if msg is not None and self._handle(msg):
                        self._period()
        except BaseException as exc:  # the driver sees a silent hand; the run reports the cause
            self.error = exc

    def _run_paced(self) -> None:
        period = self.world.control_period_s
        deadline = time.monotonic() + period
        while self._running:
            while (msg := self.bus.recv(timeout=max(0.0, deadline - time.monotonic()))) is not None:
                self._handle(msg)
            if self.streaming:
                self._period()
            deadline += period

    def _handle(self, msg: can.Message) -> bool:
        """Act on one frame; True when it completes a torque set (the thumb's)."""
        message, device = proto.message_of(msg.arbitration_id)
        if device != self._device or self.stalled:
            return False
        if msg.is_remote_frame:
            if message == proto.MSG_HAND_INFO:
                info = proto.HandInfo(4, 0x0104, False, 30, self.servo_on, False, False)
                self._send(proto.MSG_HAND_INFO, info.to_bytes())
            elif message == proto.MSG_SERIAL:
                self._send(proto.MSG_SERIAL, b"EMULATED")
            elif proto.MSG_POSITION <= message < proto.MSG_POSITION + 4:
                self._send_positions(fingers=(message - proto.MSG_POSITION,))
            return False
        if message == proto.MSG_SERVO_ON:
            self.servo_on = True
            if self.streaming:
                self._send_positions()
        elif message == proto.MSG_SERVO_OFF:
            self.servo_on = False
            self.torques_nm[:] = 0.0
        elif message == proto.MSG_SET_PERIOD:
            self.streaming = len(msg.data) >= 2 and int.from_bytes(bytes(msg.data[:2]), "little") > 0
            if self.streaming and self.servo_on:
                self._send_positions()
        elif proto.MSG_TORQUE <= message < proto.MSG_TORQUE + 4 and len(msg.data) == 8:
            finger = message - proto.MSG_TORQUE
            tau = proto.decode_counts(msg.data) / proto.PWM_PER_NM
            self.torques_nm[4 * finger : 4 * finger + 4] = tau if self.servo_on else 0.0
            self.stats.torque_frames += 1
            return finger == 3 and self.servo_on
        return False

    def _period(self) -> None:
        """One control period under the last torques, then the positions (and the tactile ports)."""
        if self.stalled:
            return
        tau = np.clip(self.torques_nm, -self._max_torque_nm, self._max_torque_nm)
        self.world.data.qfrc_applied[:N_JOINTS] = tau
        self.world.step(1)
        self.stats.periods += 1
        if self._after_step is not None:
            self._after_step(self.world)
        if self.streaming and not self.stalled:
            self._send_positions()

    def _send_positions(self, fingers: tuple[int, ...] = (0, 1, 2, 3)) -> None:
        held, self._held = self._held, []
        for msg in held:
            self._put(msg)
        counts = proto.positions_to_counts(self.world.joint_positions())
        f = self.faults
        for finger in fingers:
            data = bytearray(proto.encode_counts(counts[4 * finger : 4 * finger + 4]))
            if f.drop_probability and self._rng.random() < f.drop_probability:
                self.stats.dropped += 1
                continue
            if f.bitflip_probability and self._rng.random() < f.bitflip_probability:
                byte = 2 * int(self._rng.integers(4)) + 1  # a high byte: bits 12–15 of one joint
                data[byte] ^= 1 << int(self._rng.integers(4, 8))
                self.stats.flipped += 1
            msg = self._message(proto.MSG_POSITION + finger, bytes(data))
            if f.delay_probability and self._rng.random() < f.delay_probability:
                self._held.append(msg)
                self.stats.delayed += 1
                continue
            self._put(msg)
            self.stats.position_frames += 1

    def _message(self, message: int, data: bytes) -> can.Message:
        return can.Message(
            arbitration_id=proto.arbitration_id(message, self._device), data=data, is_extended_id=False
        )

    def _send(self, message: int, data: bytes) -> None:
        self._put(self._message(message, data))

    def _put(self, msg: can.Message) -> None:
        self.bus.send(msg)
