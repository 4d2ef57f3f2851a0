"""The compiled path's inputs and outputs, grouped and named: views, addresses, solid, layer.

:class:`MujocoViews` and :class:`StateViews` are views of MuJoCo's buffers;
:class:`PadAddresses` and :class:`ObjectAddresses` say where the pads and the object
are; :class:`SolidInputs` and :class:`PadLayerInputs` describe the object's solid and the
pad layer; :class:`PeriodOutputs` and :class:`RecordSources` are what a period writes and
what a record row reads. The kernels take them as plain tuples and name them again
inside (``MujocoViews(*mujoco)``): numba types a plain tuple in C, a named one in Python.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class MujocoViews(NamedTuple):
    """MuJoCo's buffers the tactile work reads: views of one MjData, valid for its life."""

    sensordata: np.ndarray
    site_xpos: np.ndarray
    site_xmat: np.ndarray
    xpos: np.ndarray
    xmat: np.ndarray


class StateViews(NamedTuple):
    """MuJoCo's buffers a record row reads: views of one MjData, valid for its life."""

    qpos: np.ndarray
    qvel: np.ndarray
    qfrc_actuator: np.ndarray
    xmat: np.ndarray
    site_xpos: np.ndarray
    site_xmat: np.ndarray


class PadAddresses(NamedTuple):
    """Where the pads are: ``sensor_adr`` (P,) where each pad's ``contact`` sensor starts in
    ``sensordata``, of ``sensor_slots`` contacts; ``sites`` (P,) the pads' sites."""

    sensor_adr: np.ndarray
    sites: np.ndarray
    sensor_slots: int


class ObjectAddresses(NamedTuple):
    """Where the object is: its body, and its free joint's addresses in ``qpos`` and ``qvel``."""

    body: int
    qpos: int
    qvel: int


class SolidInputs(NamedTuple):
    """The object's collision solid and the pad's rays (``TactileSynthesizer.compiled_solid``).

    ``rays`` (2, S, 3) origins then directions, pad frame; ``kind`` a ``KIND_*`` code
    (:mod:`dexskill.sim.ray_kernels`), ``size`` a primitive's MJCF size; for a polytope
    ``planes`` (pieces, faces, 4), ``n_faces`` (pieces,) and ``boxes`` (2, pieces, 3) low and high corners.
    """

    rays: np.ndarray
    kind: int
    size: np.ndarray
    planes: np.ndarray
    n_faces: np.ndarray
    boxes: np.ndarray


class PadLayerInputs(NamedTuple):
    """The Winkler pad layer and the texels, for the tactile kernels.

    See :func:`dexskill.sim.tactile_kernels.texel_forces` and
    :func:`~dexskill.sim.tactile_kernels.frame_row`;
    ``texel_centres`` (texels, 2) pad frame [m].
    """

    inv_counts: np.ndarray
    k_area_n_per_m: float
    reach_m: float
    samples_per_texel: int
    texel_centres: np.ndarray


class PeriodOutputs(NamedTuple):
    """What a period writes: ``sums`` (P, 5) each pad's total and sensed normal force [N] and
    contact point (world) [m]; ``forces`` (P, texels) texel forces [N]; ``counts`` (P, texels)
    uint16; ``contacts`` (P, 4) each tactile contact's point (world) [m] and force [N]."""

    sums: np.ndarray
    forces: np.ndarray
    counts: np.ndarray
    contacts: np.ndarray


class RecordSources(NamedTuple):
    """Where a record row's values come from besides MuJoCo: ``q_target`` (16,) the servo
    targets; ``contacts``, ``counts`` and ``sums`` (the true contacts) the period's outputs
    (:class:`PeriodOutputs`); ``pad_sites`` (P,) the pads' sites, for the true normals."""

    q_target: np.ndarray
    contacts: np.ndarray
    counts: np.ndarray
    sums: np.ndarray
    pad_sites: np.ndarray
