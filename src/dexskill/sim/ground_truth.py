"""Ground truth of the hand–object contacts, read from MuJoCo's model and data.

For metrics, recording and the operator's glove, never for a model-free
controller: per pad the normal force and its force-weighted point, every
hand–object contact with its force and friction, each finger's net force on
the object, and the joint torques the contacts load the fingers with.
Pure functions of the model, the data and the world's index tables.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from dexskill.devices.tactile import TactileContact
from dexskill.hands.allegro import N_JOINTS, PAD_RADIUS_M, pad_surface
from dexskill.sim import kernels

_TAN_SIN_HALF = (kernels.TAN_HALF_ACROSS, kernels.SIN_HALF_ALONG)  # the pad's sensing area
_PADS = np.arange(4)


@dataclass(frozen=True)
class PadContact:
    """Ground truth of one pad: the force-weighted contact point (world) and the normal force [N] on it."""

    point_world: np.ndarray | None
    normal_force_n: float
    sensed_force_n: float


@dataclass(frozen=True, eq=False)
class ObjectContact:
    """Ground truth of one hand–object contact point, world frame.

    ``pad`` is the fingertip pad (0–3, hand finger order) the contact lies on,
    or None for any other part of the hand; ``normal`` points into the object;
    ``force`` is the whole force the hand applies to the object there [N];
    ``mu`` and ``torsion_mu`` are the friction coefficients MuJoCo applies.
    """

    pad: int | None
    point: np.ndarray
    normal: np.ndarray
    normal_force_n: float
    force: np.ndarray
    mu: float
    torsion_mu: float


def pad_force_sums(
    data: mujoco.MjData, pad_of_geom: np.ndarray, pad_sites: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per pad: total normal force, normal force on the sensing area, force-weighted point.

    Args:
        data: the world's MuJoCo data, after the physics.
        pad_of_geom: each geom's pad (0–3), or -1, (ngeom,).
        pad_sites: the pads' site ids, (4,).

    Returns:
        The total normal force [N] (4,), the normal force on the sensing area [N] (4,) and
        the force-weighted contact point, world frame [m] (4, 3), NaN where a pad carries
        nothing.
    """
    d = data
    points = np.full((4, 3), np.nan)
    ncon = d.ncon
    if ncon == 0:
        return np.zeros(4), np.zeros(4), points
    con = d.contact
    efc = con.efc_address[:ncon]
    geom = con.geom[:ncon]
    pad = np.maximum(pad_of_geom[geom[:, 0]], pad_of_geom[geom[:, 1]])
    hit = np.flatnonzero((pad >= 0) & (efc >= 0))
    if hit.size == 0:
        return np.zeros(4), np.zeros(4), points
    pad = pad[hit]
    pos = con.pos[hit]
    # Elliptic cones: the first row is the normal force. One column per pad: (n, 4).
    per_pad = np.equal.outer(pad, _PADS) * np.maximum(d.efc_force[efc[hit]], 0.0)[:, None]
    total = per_pad.sum(axis=0)
    sites = pad_sites[pad]
    # Each contact from the centre of the spherical fingertip, pad axes.
    v = np.einsum("ca,cab->cb", pos - d.site_xpos[sites], d.site_xmat[sites].reshape(-1, 3, 3))
    v[:, 2] += PAD_RADIUS_M
    # Inside the sensing area (the texels and half a pitch around), without the trigonometry:
    # |atan2(x, z)| <= A is z > 0 and |x| <= tan(A) z, and |arcsin(y / |v|)| <= B is |y| <= sin(B) |v|
    # (both half-angles are below 90 degrees).
    inside = (np.abs(v[:, 0]) <= _TAN_SIN_HALF[0] * v[:, 2]) & (
        np.abs(v[:, 1]) <= _TAN_SIN_HALF[1] * np.sqrt(np.einsum("ca,ca->c", v, v))
    )
    sensed = inside @ per_pad
    loaded = total > 0
    points[loaded] = (pos.T @ per_pad[:, loaded] / total[loaded]).T
    return total, sensed, points


def pad_contacts(total: np.ndarray, sensed: np.ndarray, points: np.ndarray) -> tuple[PadContact, ...]:
    """The four pads' :class:`PadContact` from the sums of :func:`pad_force_sums`.

    Args:
        total: each pad's total normal force [N] (4,).
        sensed: each pad's normal force on its sensing area [N] (4,).
        points: each pad's force-weighted point, world frame [m] (4, 3); NaN for none.

    Returns:
        One contact per pad, in finger order.
    """
    totals, senseds = total.tolist(), sensed.tolist()
    return tuple(
        PadContact(None if np.isnan(points[i, 0]) else points[i].copy(), totals[i], senseds[i])
        for i in range(4)
    )


def pad_poses(data: mujoco.MjData, pad_sites: np.ndarray) -> np.ndarray:
    """Pad frames in the palm (= world) frame, from the simulated links.

    Args:
        data: the world's MuJoCo data.
        pad_sites: the pads' site ids, (4,).

    Returns:
        The poses T_palm_pad, (4, 4, 4).
    """
    T = np.empty((4, 4, 4))
    T[:, 3] = (0.0, 0.0, 0.0, 1.0)
    T[:, :3, :3] = data.site_xmat[pad_sites].reshape(4, 3, 3)
    T[:, :3, 3] = data.site_xpos[pad_sites]
    return T


def surface_point_palm(T_palm_pad: np.ndarray, contact: TactileContact) -> np.ndarray:
    """A tactile barycentre as a point on the rounded fingertip, palm frame.

    Args:
        T_palm_pad: the pad's pose in the palm frame, (4, 4).
        contact: the pad's tactile contact (its barycentre in matrix coordinates).

    Returns:
        The point [m] (3,).
    """
    point, _normal = pad_surface(contact.point_pad)
    return np.asarray(T_palm_pad[:3, :3] @ point + T_palm_pad[:3, 3])


def contact_forces(
    model: mujoco.MjModel, data: mujoco.MjData, object_geoms: frozenset[int]
) -> Iterator[tuple[Any, int, float, float, np.ndarray]]:
    """Each hand–object contact with its forces, world frame.

    Args:
        model: the world's MuJoCo model.
        data: its data, after the physics.
        object_geoms: the object's geom ids.

    Yields:
        Per contact: MuJoCo's record, the hand's geom, +1 when the contact frame's normal
        points from the hand into the object (−1 the other way), the normal force [N], and
        the force the hand exerts on the object, world frame [N] (3,).
    """
    f6 = np.zeros(6)
    for k in range(data.ncon):
        c = data.contact[k]
        g1, g2 = int(c.geom[0]), int(c.geom[1])
        if (g1 in object_geoms) == (g2 in object_geoms):
            continue
        # MuJoCo gives the force geom1 exerts on geom2, in the contact frame (normal geom1 → geom2).
        mujoco.mj_contactForce(model, data, k, f6)
        hand, towards_object = (g1, 1.0) if g2 in object_geoms else (g2, -1.0)
        on_object = towards_object * (c.frame.reshape(3, 3).T @ f6[:3])
        yield c, hand, towards_object, float(f6[0]), on_object


def hand_contacts(
    model: mujoco.MjModel, data: mujoco.MjData, object_geoms: frozenset[int]
) -> list[tuple[int, np.ndarray, np.ndarray]]:
    """Every hand–object contact as the hand feels it, world frame.

    Args:
        model: the world's MuJoCo model.
        data: its data, after the physics.
        object_geoms: the object's geom ids.

    Returns:
        Per contact: the hand's body id, the contact point [m] (3,) and the force on the
        hand [N] (3,).
    """
    out = []
    for c, hand_geom, _towards_object, _normal_n, on_object in contact_forces(model, data, object_geoms):
        # The hand feels the opposite of what it exerts on the object.
        out.append((int(model.geom_bodyid[hand_geom]), np.array(c.pos), -on_object))
    return out


def object_contacts(
    model: mujoco.MjModel, data: mujoco.MjData, object_geoms: frozenset[int], pad_of_geom: np.ndarray
) -> list[ObjectContact]:
    """Every hand–object contact the physics holds now: where, which way, how hard, what friction.

    Args:
        model: the world's MuJoCo model.
        data: its data, after the physics.
        object_geoms: the object's geom ids.
        pad_of_geom: each geom's pad (0–3), or -1, (ngeom,).

    Returns:
        One :class:`ObjectContact` per contact.
    """
    out = []
    for c, hand_geom, towards_object, normal_n, on_object in contact_forces(model, data, object_geoms):
        pad = int(pad_of_geom[hand_geom])
        out.append(
            ObjectContact(
                pad=None if pad < 0 else pad,
                point=np.array(c.pos),
                normal=towards_object * np.array(c.frame[:3]),
                normal_force_n=normal_n,
                force=on_object,
                mu=float(c.friction[0]),
                torsion_mu=float(c.friction[2]),
            )
        )
    return out


def feedback_torques(model: mujoco.MjModel, data: mujoco.MjData, object_geoms: frozenset[int]) -> np.ndarray:
    r"""Joint torques the contacts load each finger with, summed over the hand's contacts.

    .. math::

        \tau = \sum_k J_k^\top f_k

    with :math:`J_k` the positional Jacobian at contact k and :math:`f_k` the force on the hand.

    Args:
        model: the world's MuJoCo model.
        data: its data, after the physics.
        object_geoms: the object's geom ids.

    Returns:
        The torques [N m] (16,).
    """
    tau = np.zeros(N_JOINTS)
    jacp = np.zeros((3, model.nv))
    for body, point, f_on_hand in hand_contacts(model, data, object_geoms):
        jacp[:] = 0.0
        mujoco.mj_jac(model, data, jacp, None, point, body)
        tau += jacp[:, :N_JOINTS].T @ f_on_hand
    return tau


def finger_wrenches(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    object_geoms: frozenset[int],
    finger_of_body: Mapping[int, int],
    object_body: int,
) -> tuple[np.ndarray, np.ndarray]:
    """Each finger's net force on the object and its moment about the object's centre of mass.

    Contacts on the palm are left out.

    Args:
        model: the world's MuJoCo model.
        data: its data, after the physics.
        object_geoms: the object's geom ids.
        finger_of_body: each finger link's body id → the finger's index (0–3).
        object_body: the object's body id.

    Returns:
        The forces [N] (4, 3) and the moments [N m] (4, 3), world frame.
    """
    forces = np.zeros((4, 3))
    moments = np.zeros((4, 3))
    com = data.xipos[object_body]
    for body, point, f_on_hand in hand_contacts(model, data, object_geoms):
        i = finger_of_body.get(body)
        if i is None:
            continue  # the palm
        f_obj = -f_on_hand
        forces[i] += f_obj
        moments[i] += np.cross(point - com, f_obj)
    return forces, moments
