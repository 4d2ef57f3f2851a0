"""The schema of one recorded control step: :data:`STEP_FIELDS`, and the packed layout derived from it.

Every other view of a step follows this table: the HDF5 datasets
(:mod:`dexskill.sim.recorder`), :class:`~dexskill.sim.StepRecord` and
:class:`~dexskill.sim.Episode` (checked against it at import), the world's
numpy row and the compiled kernel's row (:mod:`dexskill.sim.fast_path`).

Joint order is the Allegro URDF / CAN order: index 0–3, middle 4–7, ring
8–11, thumb 12–15; pads are index, middle, ring, thumb.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from dexskill.devices.tactile import COLUMNS, ROWS
from dexskill.hands.allegro import N_JOINTS

N_PADS = 4


@dataclass(frozen=True)
class FieldSpec:
    """One per-step field of a recording: its dataset is ``(n_steps, *shape)`` of ``dtype``."""

    name: str
    shape: tuple[int, ...]
    dtype: np.dtype[Any]
    unit: str
    frame: str
    description: str
    compressed: bool = False


_F64 = np.dtype(np.float64)
_U16 = np.dtype(np.uint16)

STEP_FIELDS: tuple[FieldSpec, ...] = (
    FieldSpec("t_s", (), _F64, "s", "-", "simulation time of the step"),
    FieldSpec("q_cmd", (N_JOINTS,), _F64, "rad", "joint", "commanded joint positions"),
    FieldSpec("q", (N_JOINTS,), _F64, "rad", "joint", "measured joint positions"),
    FieldSpec("qd", (N_JOINTS,), _F64, "rad/s", "joint", "measured joint velocities"),
    FieldSpec("tau", (N_JOINTS,), _F64, "N m", "joint", "joint torques applied"),
    FieldSpec(
        "tactile_counts",
        (N_PADS, ROWS, COLUMNS),
        _U16,
        "count (1.23 N / 4095)",
        "pad [row, column]",
        "WTS-FT counts of the pads index, middle, ring, thumb, 0 … 4095",
        compressed=True,
    ),
    FieldSpec(
        "contact_point_palm",
        (N_PADS, 3),
        _F64,
        "m",
        "palm",
        "tactile contact point (barycentre) per pad, NaN where the pad has no contact",
    ),
    FieldSpec("contact_force_n", (N_PADS,), _F64, "N", "pad normal", "tactile contact force per pad"),
    FieldSpec(
        "truth_point_world",
        (N_PADS, 3),
        _F64,
        "m",
        "world",
        "true contact point per pad (the simulator's contacts, force-weighted), NaN where the pad "
        "touches nothing",
    ),
    FieldSpec(
        "truth_normal_world",
        (N_PADS, 3),
        _F64,
        "-",
        "world",
        "unit contact normal at the true point, from the fingertip into the object, NaN where none",
    ),
    FieldSpec("truth_force_n", (N_PADS,), _F64, "N", "-", "true total normal force per pad, 0 where none"),
    FieldSpec("object_pos", (3,), _F64, "m", "world", "object position"),
    FieldSpec("object_quat", (4,), _F64, "-", "world", "object orientation, unit quaternion w x y z"),
    FieldSpec(
        "object_vel",
        (6,),
        _F64,
        "m/s, rad/s",
        "world",
        "object linear then angular velocity",
    ),
)
"""The schema of one step, in dataset order. The single source of the layout."""

FIELD_NAMES: tuple[str, ...] = tuple(spec.name for spec in STEP_FIELDS)
"""The field names in :data:`STEP_FIELDS` order."""

TRUTH_FIELDS: tuple[str, ...] = ("truth_point_world", "truth_normal_world", "truth_force_n")
"""The pads' true contacts, added in schema recording/2; a recording/1 episode reads them as NaN."""

StepValues = Sequence[float | np.ndarray]
"""One step as its field values in :data:`STEP_FIELDS` order (``Recorder.append_values``)."""


@dataclass(frozen=True)
class PackedField:
    """Where a field lives in the packed rows: ``row[start:stop]`` of pack ``pack``."""

    spec: FieldSpec
    pack: int
    start: int
    stop: int


@dataclass(frozen=True)
class Pack:
    """The fields of one dtype laid side by side: one flat row of ``width`` per step."""

    dtype: np.dtype[Any]
    width: int
    fields: tuple[PackedField, ...]


def _packs() -> tuple[Pack, ...]:
    """:data:`STEP_FIELDS` grouped by dtype, so that one step is a couple of flat rows.

    Building a record is then one ``np.concatenate`` per dtype, and appending
    it one row copy per dtype, instead of one numpy call per field.
    """
    dtypes = tuple(dict.fromkeys(spec.dtype for spec in STEP_FIELDS))
    placed: list[list[PackedField]] = [[] for _ in dtypes]
    for spec in STEP_FIELDS:
        pack = dtypes.index(spec.dtype)
        start = placed[pack][-1].stop if placed[pack] else 0
        placed[pack].append(PackedField(spec, pack, start, start + math.prod(spec.shape)))
    return tuple(Pack(d, p[-1].stop, tuple(p)) for d, p in zip(dtypes, placed, strict=True))


PACKS: tuple[Pack, ...] = _packs()
"""The packed rows of one step, one per dtype, in order of first appearance in :data:`STEP_FIELDS`."""
PACK_DTYPES: tuple[np.dtype[Any], ...] = tuple(pack.dtype for pack in PACKS)
"""The dtype of each packed row, in order."""
PACK_WIDTHS: tuple[int, ...] = tuple(pack.width for pack in PACKS)
"""The length of each packed row, in order."""
PACKED_FIELDS: dict[str, PackedField] = {
    placed.spec.name: placed
    for placed in sorted(
        (f for pack in PACKS for f in pack.fields), key=lambda f: FIELD_NAMES.index(f.spec.name)
    )
}
"""Every field's place in the packed rows, by name, in :data:`STEP_FIELDS` order."""


def check_step_fields(cls: type, *, before: Sequence[str] = ()) -> type:
    """Check that a dataclass writes out the schema's fields, in its order.

    The dataclasses that hold a step (StepRecord) or an episode (Episode) write their
    fields out for the type checker and the reader; this keeps them the schema's.

    Args:
        cls: the dataclass.
        before: the init fields that come before the schema's.

    Returns:
        ``cls`` unchanged (a TypeError, at import, when its fields differ).
    """
    names = tuple(f.name for f in dataclasses.fields(cls) if f.init)
    if names != (*before, *FIELD_NAMES):
        raise TypeError(f"{cls.__name__} fields {names} differ from STEP_FIELDS {(*before, *FIELD_NAMES)}")
    return cls
