"""The world's per-period work compiled with numba: servo, tactile period, divergence check.

:func:`servo_ctrl` sets the actuators, :func:`period` runs one control period's tactile
work (contact sums, texel forces, counts and contacts) and :func:`unsound_state` says
whether the physics diverged. The tactile work's parts live in
:mod:`~dexskill.sim.contact_kernels`, :mod:`~dexskill.sim.ray_kernels`,
:mod:`~dexskill.sim.tactile_kernels` and :mod:`~dexskill.sim.record_kernel`, their
inputs in :mod:`~dexskill.sim.kernel_inputs`; this module names them all again. They are
the fast path of :class:`dexskill.sim.World`, beside the numpy reference
(``WorldConfig(compiled=False)``).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from dexskill.devices.tactile import (
    DEFAULT_THRESHOLD_N,
    FULL_SCALE_COUNTS,
    FULL_SCALE_FORCE_N,
    NEWTONS_PER_COUNT,
)
from dexskill.hands.allegro import PAD_RADIUS_M
from dexskill.sim.contact_kernels import CONTACT_SLOT, SIN_HALF_ALONG, TAN_HALF_ACROSS, pad_sums
from dexskill.sim.jit import compiled
from dexskill.sim.kernel_inputs import (
    MujocoViews,
    ObjectAddresses,
    PadAddresses,
    PadLayerInputs,
    PeriodOutputs,
    RecordSources,
    SolidInputs,
    StateViews,
)
from dexskill.sim.ray_kernels import (
    KIND_BOX,
    KIND_CYLINDER,
    KIND_ELLIPSOID,
    KIND_POLYTOPE,
    KIND_SPHERE,
)
from dexskill.sim.record_kernel import RECORD_FLOAT_FIELDS, record_row
from dexskill.sim.tactile_kernels import frame_row, texel_forces

__all__ = [
    "CONTACT_SLOT",
    "KIND_BOX",
    "KIND_CYLINDER",
    "KIND_ELLIPSOID",
    "KIND_POLYTOPE",
    "KIND_SPHERE",
    "MAX_STATE_VALUE",
    "RECORD_FLOAT_FIELDS",
    "SIN_HALF_ALONG",
    "STATE_BAD_QPOS",
    "STATE_BAD_QVEL",
    "STATE_SOUND",
    "STATE_WARNING",
    "TAN_HALF_ACROSS",
    "MujocoViews",
    "ObjectAddresses",
    "PadAddresses",
    "PadLayerInputs",
    "PeriodOutputs",
    "RecordSources",
    "SolidInputs",
    "StateViews",
    "frame_row",
    "pad_sums",
    "period",
    "record_row",
    "servo_ctrl",
    "texel_forces",
    "unsound_state",
]


@compiled
def servo_ctrl(
    q_target: np.ndarray,
    q: np.ndarray,
    integral_nm: np.ndarray,
    ki: float,
    dt_s: float,
    limit_nm: float,
    kp: float,
    ctrl: np.ndarray,
) -> None:
    r"""Advance the servo's clamped integral by ``dt_s`` and set the actuators' set points.

    As :class:`dexskill.hands.servo.JointServo`, with the integral clamped to
    ±``limit_nm``:

    .. math::

        \tau_I \leftarrow \tau_I + k_i (q^* - q)\, \Delta t, \qquad
        u = q^* + \tau_I / k_p

    Args:
        q_target: the servo targets q* [rad] (16,).
        q: the measured joint positions [rad] (16,).
        integral_nm: in and out, the integral term τ_I [N m] (16,).
        ki: the integral gain [N m / (rad s)]; 0 leaves the integral as it is.
        dt_s: the control period [s].
        limit_nm: the integral's bound [N m].
        kp: the actuators' position gain [N m / rad].
        ctrl: out, the actuators' set points u [rad] (16,).
    """
    for j in range(q_target.shape[0]):
        if ki > 0.0:
            value = integral_nm[j] + ki * (q_target[j] - q[j]) * dt_s
            integral_nm[j] = min(max(value, -limit_nm), limit_nm)
        ctrl[j] = q_target[j] + integral_nm[j] / kp


@compiled
def period(
    mujoco: tuple[Any, ...],
    pads: tuple[Any, ...],
    obj: tuple[Any, ...],
    solid: tuple[Any, ...],
    layer: tuple[Any, ...],
    outputs: tuple[Any, ...],
    noise: np.ndarray,
    noise_std_n: float,
    sums_given: bool,
) -> int:
    """One control period's tactile work: :func:`pad_sums`, :func:`texel_forces`, :func:`frame_row`.

    Args:
        mujoco: a :class:`MujocoViews`, as a plain tuple.
        pads: a :class:`PadAddresses`, as a plain tuple.
        obj: an :class:`ObjectAddresses`, as a plain tuple.
        solid: a :class:`SolidInputs`, as a plain tuple.
        layer: a :class:`PadLayerInputs`, as a plain tuple.
        outputs: a :class:`PeriodOutputs`, as a plain tuple, written in place.
        noise: standard normal draws (P, texels).
        noise_std_n: the noise's standard deviation [N].
        sums_given: take the pads' sums in ``outputs.sums`` as they are (the caller read
            MuJoCo's contact list) instead of reading the pads' sensors.

    Returns:
        0, or, when a pad's sensor overflowed (and ``sums_given`` is False), the count of
        missed contacts, with nothing else done.
    """
    mj = MujocoViews(*mujoco)
    at = PadAddresses(*pads)
    body = ObjectAddresses(*obj).body
    sd = SolidInputs(*solid)
    pl = PadLayerInputs(*layer)
    out = PeriodOutputs(*outputs)
    sums = out.sums
    if not sums_given:
        missed = pad_sums(
            mj.sensordata,
            at.sensor_adr,
            at.sensor_slots,
            mj.site_xpos,
            mj.site_xmat,
            at.sites,
            TAN_HALF_ACROSS,
            SIN_HALF_ALONG,
            PAD_RADIUS_M,
            sums[:, 0],
            sums[:, 1],
            sums[:, 2:5],
        )
        if missed:
            return missed
    texel_forces(
        mj.site_xpos,
        mj.site_xmat,
        at.sites,
        mj.xpos,
        mj.xmat,
        body,
        sums[:, 1],
        sd.rays[0],
        sd.rays[1],
        sd.kind,
        sd.size,
        sd.planes,
        sd.n_faces,
        sd.boxes[0],
        sd.boxes[1],
        pl.k_area_n_per_m,
        pl.reach_m,
        pl.inv_counts,
        pl.samples_per_texel,
        out.forces,
    )
    frame_row(
        out.forces,
        noise,
        noise_std_n,
        NEWTONS_PER_COUNT,
        FULL_SCALE_COUNTS,
        FULL_SCALE_FORCE_N,
        DEFAULT_THRESHOLD_N,
        pl.texel_centres,
        PAD_RADIUS_M,
        mj.site_xpos,
        mj.site_xmat,
        at.sites,
        out.counts,
        out.contacts[:, :3],
        out.contacts[:, 3],
    )
    return 0


MAX_STATE_VALUE = 1e10
"""Largest |qpos| or |qvel| MuJoCo takes for sound (its ``mjMAXVAL``); beyond it, or NaN, it resets."""

STATE_SOUND = 0
STATE_BAD_QPOS = 1
STATE_BAD_QVEL = 2
STATE_WARNING = 3
"""Codes of :func:`unsound_state`; ``STATE_WARNING + w`` is MuJoCo warning ``w`` (``mjtWarning``)."""


@compiled
def unsound_state(qpos: np.ndarray, qvel: np.ndarray, warnings: np.ndarray, fatal: np.ndarray) -> int:
    """Whether the physics has diverged, in one pass: :data:`STATE_SOUND` (0) when it has not.

    A NaN fails ``abs(x) <= MAX_STATE_VALUE``, so it counts as beyond the bound.

    Args:
        qpos: MuJoCo's ``data.qpos`` (nq,).
        qvel: MuJoCo's ``data.qvel`` (nv,).
        warnings: MuJoCo's warning counters, ``data.warning.number`` (mjNWARNING,).
        fatal: which warnings mean divergence, bool (mjNWARNING,).

    Returns:
        :data:`STATE_BAD_QPOS` or :data:`STATE_BAD_QVEL` for a value that is NaN, infinite or
        beyond :data:`MAX_STATE_VALUE`; else ``STATE_WARNING + w`` for the first fatal
        warning ``w`` whose counter is above 0; else :data:`STATE_SOUND`.
    """
    for i in range(qpos.shape[0]):
        if not abs(qpos[i]) <= MAX_STATE_VALUE:
            return STATE_BAD_QPOS
    for i in range(qvel.shape[0]):
        if not abs(qvel[i]) <= MAX_STATE_VALUE:
            return STATE_BAD_QVEL
    for w in range(warnings.shape[0]):
        if fatal[w] and warnings[w] > 0:
            return STATE_WARNING + w
    return STATE_SOUND
