"""The emulated rig: a world behind an Allegro CAN emulator and four WTS-FT ptys, and the drivers on them.

:class:`EmulatedRig` is a hand backend for
:func:`dexskill.experiments.inhand_rotation.run_rotation`: it builds the run's
world under torque control (:data:`TORQUE_WORLD`) and connects the real
drivers, :class:`~dexskill.devices.allegro_can.AllegroCan` on a python-can
virtual bus and :class:`~dexskill.devices.wts_ft.WtsFtSet` on the ptys, so
the controller reaches the physics only through bytes.
"""

from __future__ import annotations

import dataclasses
import itertools
import os
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Protocol

import can
import numpy as np

from dexskill.core.errors import DexskillError
from dexskill.devices.allegro_can import AllegroCan, AllegroCanConfig, ClockMode, open_bus
from dexskill.devices.wts_ft import FINGER_ORDER, WtsFtSet
from dexskill.sim.emulators.can_emulator import TORQUE_WORLD, AllegroEmulator
from dexskill.sim.emulators.faults import NO_FAULTS, BusFaults
from dexskill.sim.emulators.wts_emulator import WtsEmulator
from dexskill.sim.objects import ObjectSpec
from dexskill.sim.world import World

_CHANNELS = itertools.count()
HAND_OVER_S = 0.4
"""How long the pads must feel the grip before :meth:`EmulatedRig.serve`'s hand lets go [s]."""
HAND_OVER_PADS = (0, 1, 3)
"""The pads that must feel it: index, middle, thumb (the fingers that turn the object)."""


class Placement(Protocol):
    """Where a run puts the object and how the hand opens (a ``GraspSetup``)."""

    @property
    def q_preshape(self) -> np.ndarray:
        """The open hand's joints [rad] (16,)."""
        ...

    @property
    def object_pos(self) -> np.ndarray:
        """The object's start in the palm frame [m] (3,)."""
        ...

    @property
    def object_quat(self) -> np.ndarray:
        """Its start orientation (w, x, y, z)."""
        ...


@dataclass(frozen=True)
class ServedHand:
    """The hand's side of a rig: the CAN emulator, the pads' emulators and the virtual bus's channel."""

    emulator: AllegroEmulator
    pads: tuple[WtsEmulator, ...]
    channel: str


@dataclass(frozen=True)
class RigParts:
    """A running rig: the driver, the hand's emulator, the pads' emulators and drivers, the channel."""

    driver: AllegroCan
    emulator: AllegroEmulator
    pads: tuple[WtsEmulator, ...]
    tactile: WtsFtSet
    channel: str


@dataclass(frozen=True)
class EmulatedRig:
    """The emulators and the drivers for one run.

    Attributes:
        faults: what the emulators inject.
        seed: the faults' seed.
        driver: the CAN driver's config; LOCKSTEP unless ``paced``.
        paced: the emulated hand steps every period of wall time and the driver runs its
            real-time thread (slower than the world alone; the bench's setting).
    """

    faults: BusFaults = NO_FAULTS
    seed: int = 0
    driver: AllegroCanConfig = field(default_factory=lambda: AllegroCanConfig(clock=ClockMode.LOCKSTEP))
    paced: bool = False

    def world(self, setup: Placement, spec: ObjectSpec | None, *, seed: int) -> World:
        """The run's world under torque control, the object held where ``setup`` puts it.

        Args:
            setup: the object's place and the open hand.
            spec: the object (None: the hand alone).
            seed: the tactile noise's seed.

        Returns:
            The world at time 0.
        """
        world = World(
            spec,
            config=TORQUE_WORLD,
            q_initial=setup.q_preshape,
            object_pos=setup.object_pos,
            object_quat=setup.object_quat,
            rng=np.random.default_rng(seed),
        )
        world.command_joints(setup.q_preshape)
        return world

    @contextmanager
    def connect(self, world: World) -> Iterator[AllegroCan]:
        """Start the emulators on ``world`` and yield the CAN driver, its tactile side on the ptys.

        Args:
            world: a world :meth:`world` built.

        Yields:
            The started driver; closed, with the emulators stopped, on leaving.

        Raises:
            DexskillError: what the drivers detect; the emulator's own failure (a diverged world) instead
                when that is what silenced the hand.
        """
        with self.emulate(world) as parts:
            yield parts.driver

    @contextmanager
    def serve(
        self, world: World, *, channel: str | None = None, hand_over_n: float | None = None
    ) -> Iterator[ServedHand]:
        """The hand's side alone: the CAN emulator on a virtual ``channel`` and the four pads' ptys.

        A driver connects to them as to the hardware (``rotate --hand can:virtual:CHANNEL``).

        Args:
            world: a world :meth:`world` built.
            channel: the virtual bus's name; a fresh one by default.
            hand_over_n: let go of the object once the index, middle and thumb pads each feel this
                force [N] for :data:`HAND_OVER_S` (a person handing it over; on the emulated rig the
                run itself releases it).

        Yields:
            The emulator, the pads and the channel; stopped on leaving.
        """
        rng = np.random.default_rng(self.seed)
        f = self.faults
        pads = [
            WtsEmulator(tag, corrupt_probability=f.tactile_corrupt_probability, rng=rng)
            for tag in FINGER_ORDER
        ]
        channel = channel or f"dexskill-rig-{os.getpid()}-{next(_CHANNELS)}"

        gripped_since_s: float | None = None
        handed_over = hand_over_n is None

        def publish(w: World) -> None:
            nonlocal gripped_since_s, handed_over
            if not handed_over:
                felt_n = min(float(w.tactile_frames()[i].forces_n.sum()) for i in HAND_OVER_PADS)
                if hand_over_n is None or felt_n < hand_over_n:
                    gripped_since_s = None
                elif gripped_since_s is None:
                    gripped_since_s = w.time_s
                elif w.time_s - gripped_since_s >= HAND_OVER_S:
                    w.release_object()
                    handed_over = True
            if w.time_s >= f.unplug_after_s:
                pads[f.unplug_finger].unplug()
            stamp_ms = round(w.time_s * 1000)
            for pad, frame in zip(pads, w.tactile_frames(), strict=True):
                pad.publish(frame.counts, stamp_ms)

        emulator = AllegroEmulator(
            world,
            can.Bus(interface="virtual", channel=channel, receive_own_messages=False),
            paced=self.paced,
            faults=f,
            rng=rng,
            after_step=publish,
        )
        publish(world)
        emulator.start()
        try:
            yield ServedHand(emulator, tuple(pads), channel)
        finally:
            emulator.stop()
            for pad in pads:
                pad.close()

    @contextmanager
    def emulate(self, world: World) -> Iterator[RigParts]:
        """:meth:`connect`, yielding the emulators beside the driver (for tests and the bench).

        Args:
            world: a world :meth:`world` built.

        Yields:
            The driver, the CAN emulator, the pads and the bus's channel.
        """
        config = self.driver
        if self.paced:
            config = dataclasses.replace(config, clock=ClockMode.REALTIME)
        with self.serve(world) as served:
            tactile: WtsFtSet | None = None
            try:
                tactile = WtsFtSet.open([p.port for p in served.pads])
                tactile.start()
                with AllegroCan(open_bus("virtual", served.channel), config, tactile=tactile) as driver:
                    yield RigParts(driver, served.emulator, served.pads, tactile, served.channel)
            except DexskillError:
                if served.emulator.error is not None:
                    raise served.emulator.error from None
                raise
            finally:
                if tactile is not None:
                    tactile.close()
