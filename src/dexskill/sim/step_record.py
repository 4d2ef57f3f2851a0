"""One recorded control step, :class:`StepRecord`: the schema's fields, checked, copied and packed."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from dexskill.core.errors import ConfigError
from dexskill.devices.tactile import FULL_SCALE_COUNTS
from dexskill.sim.step_schema import PACKS, FieldSpec, check_step_fields

# StepRecord.__post_init__ runs at the control rate: give it plain tuples, not attribute chains.
_BUILD = tuple(
    (
        pack.dtype,
        pack.dtype.kind == "u",
        tuple((slot.spec.name, slot.spec, bool(slot.spec.shape)) for slot in pack.fields),
        tuple(
            (slot.spec.name, slot.start, slot.stop, slot.spec.shape if len(slot.spec.shape) > 1 else None)
            for slot in pack.fields
            if slot.spec.shape
        ),
    )
    for pack in PACKS
)


def _flat(value: Any, spec: FieldSpec) -> np.ndarray:
    """``value`` checked against ``spec`` (shape, kind, count range) and flattened; or ConfigError."""
    if type(value) is np.ndarray and value.dtype == spec.dtype and value.shape == spec.shape:
        return value if value.ndim == 1 else value.reshape(-1)
    raw = np.asarray(value)
    if raw.shape != spec.shape:
        raise ConfigError(f"StepRecord.{spec.name} must have shape {spec.shape}, got {raw.shape}")
    if raw.dtype != spec.dtype:
        kind = raw.dtype.kind
        if kind not in "biuf":
            raise ConfigError(f"StepRecord.{spec.name} must be real numbers, got dtype {raw.dtype}")
        # Casting to a narrower integer would wrap around: check the values first.
        if spec.dtype.kind == "u" and not (
            np.all(raw == np.round(raw)) and raw.min() >= 0 and raw.max() <= FULL_SCALE_COUNTS
        ):
            raise ConfigError(
                f"StepRecord.{spec.name} must hold whole counts in 0…{FULL_SCALE_COUNTS}, "
                f"got {raw.min()}…{raw.max()}"
            )
    return raw.reshape(-1) if raw.ndim > 1 else raw


@dataclass(frozen=True, eq=False)
class StepRecord:
    """One control step of an episode. Shapes and units are those of :data:`STEP_FIELDS`.

    Arrays are copied on construction (a caller may pass views of simulator
    buffers that change on the next step) and made read-only. Values other
    than the shape, dtype and count range are stored as given: NaN in a joint
    state is worth recording when a simulation diverges; ``contact_point_palm``
    and the truth fields use NaN for "no contact" by convention.

    Attributes:
        t_s: simulation time [s], finite.
        q_cmd, q, qd, tau: (16,) commanded / measured joint positions [rad],
            velocities [rad/s], applied torques [N m]; joints index 0–3,
            middle 4–7, ring 8–11, thumb 12–15.
        tactile_counts: (4, 8, 4) uint16 WTS-FT counts, pads index, middle,
            ring, thumb, indexed [pad, row, column].
        contact_point_palm: (4, 3) contact point per pad, palm frame [m].
        contact_force_n: (4,) contact force per pad [N].
        truth_point_world: (4, 3) each pad's true, force-weighted contact point, world
            frame [m]; NaN where the pad touches nothing.
        truth_normal_world: (4, 3) the unit normal there, from the fingertip into the object,
            world frame; NaN where none.
        truth_force_n: (4,) each pad's true total normal force [N].
        object_pos: (3,) object position, world frame [m].
        object_quat: (4,) object orientation w x y z, world frame.
        object_vel: (6,) object linear [m/s] then angular [rad/s] velocity, world frame.
    """

    t_s: float
    q_cmd: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    tau: np.ndarray
    tactile_counts: np.ndarray
    contact_point_palm: np.ndarray
    contact_force_n: np.ndarray
    truth_point_world: np.ndarray
    truth_normal_world: np.ndarray
    truth_force_n: np.ndarray
    object_pos: np.ndarray
    object_quat: np.ndarray
    object_vel: np.ndarray
    _packed: tuple[np.ndarray, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        try:
            t_s = float(self.t_s)
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"StepRecord.t_s must be a number [s], got {self.t_s!r}") from exc
        if not math.isfinite(t_s):
            raise ConfigError(f"StepRecord.t_s must be finite, got {t_s}")
        object.__setattr__(self, "t_s", t_s)
        # The packed rows are the record's own copy; the array fields are read-only views into them.
        packs = []
        for dtype, is_counts, inputs, views in _BUILD:
            parts = [_flat(getattr(self, name), spec) if shaped else (t_s,) for name, spec, shaped in inputs]
            row = np.concatenate(parts, dtype=dtype, casting="unsafe")
            if is_counts and row.max() > FULL_SCALE_COUNTS:
                names = ", ".join(name for name, _, _ in inputs)
                raise ConfigError(
                    f"StepRecord {names}: counts must lie in 0…{FULL_SCALE_COUNTS}, got {row.max()}"
                )
            row.flags.writeable = False
            for name, start, stop, shape in views:
                object.__setattr__(
                    self, name, row[start:stop] if shape is None else row[start:stop].reshape(shape)
                )
            packs.append(row)
        object.__setattr__(self, "_packed", tuple(packs))

    @property
    def packed_rows(self) -> tuple[np.ndarray, ...]:
        """The record's packed rows, one per dtype (``step_schema.PACKS``), read-only."""
        return self._packed


check_step_fields(StepRecord)
