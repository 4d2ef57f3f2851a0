"""The newest live frame in shared memory: :class:`FrameSlot`, written by the simulation, read by the page.

One writer (the simulation thread) and one reader (the page's process), no lock:
a seqlock. The writer makes the sequence number odd, writes, and makes it even
again; the reader copies the frame and keeps it only if the number was even and
unchanged across the copy, else it reads the next one. A frame written before the
reader came is overwritten: dropped. The page writes back how many it drew and
how many browsers are connected. POSIX shared memory (``multiprocessing.shared_memory``).
"""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from multiprocessing import resource_tracker
from multiprocessing.shared_memory import SharedMemory
from typing import Any

import numpy as np

from dexskill.core.errors import ConfigError
from dexskill.sim import StepRecord, World
from dexskill.sim.step_schema import STEP_FIELDS
from dexskill.viewer.snapshot import Snapshot, pad_sites
from dexskill.viewer.virtual_contacts import VirtualContacts

MAX_BODIES = 256
"""The most bodies a model shown live may have."""
MAX_VALUES = 8
"""The most values of the run's own plot a frame carries."""
SEQ, DRAWN, CLIENTS = 0, 1, 2
"""The header's counters (int64): the frame's sequence number (odd while written), frames drawn, browsers."""
_HEADER = 8


def _layout() -> tuple[dict[str, tuple[int, tuple[int, ...]]], int]:
    fields: list[tuple[str, tuple[int, ...]]] = [(spec.name, spec.shape) for spec in STEP_FIELDS]
    fields += [
        ("generation", ()),
        ("nbody", ()),
        ("xpos_world", (MAX_BODIES, 3)),
        ("xquat_world", (MAX_BODIES, 4)),
        ("pad_pos_world", (4, 3)),
        ("pad_rot_world", (4, 3, 3)),
        ("has_virtual", ()),
        ("virtual_points_palm", (3, 3)),
        ("virtual_planes_palm", (3, 4, 4)),
        ("target_n", ()),
        ("n_values", ()),
        ("values", (MAX_VALUES,)),
    ]
    places, start = {}, 0
    for name, shape in fields:
        places[name] = (start, shape)
        start += math.prod(shape)
    return places, start


_PLACES, _WIDTH = _layout()


@dataclass(frozen=True, eq=False)
class LiveFrame:
    """A frame read from the slot.

    Attributes:
        seq: its sequence number.
        generation: the world it shows: the count of worlds shown before it (``LiveView.show_world``).
        snapshot: the step and the poses.
        target_n: the force target to plot [N].
        values: the run's own plot's values.
    """

    seq: int
    generation: int
    snapshot: Snapshot
    target_n: float
    values: tuple[float, ...]


class FrameSlot:
    """One frame of a live run, shared between the simulation's process and the page's.

    Args:
        name: an existing slot's name, to attach to it (the page's side); None creates one.
    """

    def __init__(self, name: str | None = None) -> None:
        size = 8 * (_HEADER + _WIDTH)
        if name is None:
            self._shm = SharedMemory(create=True, size=size)
        elif sys.version_info >= (3, 13):
            self._shm = SharedMemory(name, track=False)  # type: ignore[call-arg,unused-ignore]
        else:
            # Before 3.13 attaching registers the segment with the resource tracker, which would
            # unlink it when this process ends: the creator owns it.
            register = resource_tracker.register
            resource_tracker.register = lambda *_args, **_kwargs: None
            try:
                self._shm = SharedMemory(name)
            finally:
                resource_tracker.register = register
        self._owner = name is None
        self._header = np.ndarray((_HEADER,), np.int64, self._shm.buf)
        self._data = np.ndarray((_WIDTH,), np.float64, self._shm.buf, offset=8 * _HEADER)
        self._views = {
            key: self._data[start : start + math.prod(shape)].reshape(shape)
            for key, (start, shape) in _PLACES.items()
        }
        if self._owner:
            self._header[:] = 0
        self._model: object = None
        self._sites = np.zeros(4, int)

    @property
    def name(self) -> str:
        """The segment's name, for the other process."""
        return self._shm.name

    @property
    def seq(self) -> int:
        """The sequence number of the frame written last (odd while one is written)."""
        return int(self._header[SEQ])

    def count(self, counter: int) -> int:
        """A counter of the header.

        Args:
            counter: :data:`DRAWN` or :data:`CLIENTS`.

        Returns:
            Its value.
        """
        return int(self._header[counter])

    def set_count(self, counter: int, value: int) -> None:
        """Set a counter of the header (the page's side).

        Args:
            counter: :data:`DRAWN` or :data:`CLIENTS`.
            value: its value.
        """
        self._header[counter] = value

    def write(
        self,
        world: World,
        *,
        generation: int,
        virtual: VirtualContacts | None = None,
        target_n: float = float("nan"),
        values: Sequence[float] = (),
    ) -> None:
        """Copy the world's state in as the newest frame; never waits for the reader.

        Args:
            world: the running world.
            generation: the world's count of worlds shown before it.
            virtual: the running controller's virtual contacts, if one runs.
            target_n: the force target to plot [N].
            values: the run's own plot's values, at most :data:`MAX_VALUES`.

        Raises:
            ConfigError: a model of more than :data:`MAX_BODIES` bodies, or too many values.
        """
        nbody = world.model.nbody
        if nbody > MAX_BODIES or len(values) > MAX_VALUES:
            raise ConfigError(
                f"live view: at most {MAX_BODIES} bodies and {MAX_VALUES} plotted values, "
                f"got {nbody} and {len(values)}"
            )
        if world.model is not self._model:  # the pads' ids, looked up once per model
            self._model, self._sites = world.model, pad_sites(world.model)
        record, data, sites, v = world.step_record(), world.data, self._sites, self._views
        seq = int(self._header[SEQ])
        self._header[SEQ] = seq + 1  # odd: a reader that sees it, or sees it change, throws its copy away
        for spec in STEP_FIELDS:
            v[spec.name][...] = getattr(record, spec.name)
        v["generation"][...] = generation
        v["nbody"][...] = nbody
        v["xpos_world"][:nbody] = data.xpos
        v["xquat_world"][:nbody] = data.xquat
        v["pad_pos_world"][...] = data.site_xpos[sites]
        v["pad_rot_world"][...] = data.site_xmat[sites].reshape(-1, 3, 3)
        v["has_virtual"][...] = virtual is not None
        if virtual is not None:
            v["virtual_points_palm"][...] = virtual.points_palm
            v["virtual_planes_palm"][...] = virtual.planes_palm
        v["target_n"][...] = target_n
        v["n_values"][...] = len(values)
        v["values"][: len(values)] = values
        self._header[SEQ] = seq + 2

    def read(self, after_seq: int) -> LiveFrame | None:
        """The newest frame, if one newer than ``after_seq`` is there whole.

        Args:
            after_seq: the sequence number of the frame read last (0 before any).

        Returns:
            The frame, or None: none newer, or one being written (read again later).
        """
        seq = int(self._header[SEQ])
        if seq == after_seq or seq % 2:
            return None
        data = self._data.copy()
        if int(self._header[SEQ]) != seq:
            return None  # written over while copied
        v = {
            key: data[start : start + math.prod(shape)].reshape(shape)
            for key, (start, shape) in _PLACES.items()
        }
        nbody = int(v["nbody"])
        fields: dict[str, Any] = {
            spec.name: v[spec.name].astype(spec.dtype) if spec.shape else float(v[spec.name])
            for spec in STEP_FIELDS
        }
        step = StepRecord(**fields)
        virtual = (
            VirtualContacts(v["virtual_points_palm"], v["virtual_planes_palm"]) if v["has_virtual"] else None
        )
        snapshot = Snapshot(
            step=step,
            xpos_world=v["xpos_world"][:nbody],
            xquat_world=v["xquat_world"][:nbody],
            pad_pos_world=v["pad_pos_world"],
            pad_rot_world=v["pad_rot_world"],
            virtual=virtual,
        )
        values = tuple(float(x) for x in v["values"][: int(v["n_values"])])
        return LiveFrame(seq, int(v["generation"]), snapshot, float(v["target_n"]), values)

    def close(self) -> None:
        """Let go of the segment; the creator also removes it. Safe to call more than once."""
        if self._shm.buf is None:
            return
        del self._header, self._data, self._views
        self._shm.close()
        if self._owner:
            self._shm.unlink()
