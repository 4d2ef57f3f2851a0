"""How far the object has turned, from touch and joints alone (beyond seed 001, which could not say).

While a contact sticks, the object's material point at the contact moves with
the fingertip's material point there, whatever the object's shape. Between two
iterations the sensed contacts give those fingertip points (tactile
barycentre, placed on the fingertip by the measured joints); the new joint
angles say where each has gone. A small rigid motion of the object — a
translation δt and a rotation δω — must explain those displacements in the
contacts' tangent planes (the normal components are the pads' compression,
not object motion):

    t_a · (δt + δω × (c_i − c̄)) = t_a · δ_i      for each contact i, tangent a

Three contacts give six equations for the six unknowns (least squares when
there are more). The increments are composed into the object's rotation, and
its turn about the palm's y axis is read from that as the swing–twist angle,
the same measure the experiment takes of the simulator's truth. Solving for the
full δω matters: a turn about y alone would have to absorb the object's small
tilts about x and z, and overshoots by half again (measured). An increment
during which a finger lost or found its contact is skipped (and counted). Slip
breaks the assumption; the error that results is what the experiment reports.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from dexskill.control.touch import SensedContact, sense_contacts
from dexskill.devices.tactile import TactileFrame
from dexskill.grasp.contact import default_tangent
from dexskill.hands.allegro import Finger, forward_kinematics


def rigid_increment(
    before: Sequence[SensedContact], after_points: Sequence[np.ndarray]
) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares (δt [m] (3,), δω [rad] (3,)) from contacts and where their fingertip points went."""
    if len(before) < 3:
        raise ValueError("a rigid increment needs at least three contacts")
    centre = np.mean([c.p_palm for c in before], axis=0)
    rows, rhs = [], []
    for contact, moved in zip(before, after_points, strict=True):
        delta = np.asarray(moved) - contact.p_palm
        t1 = default_tangent(contact.normal_palm)
        t2 = np.cross(contact.normal_palm, t1)
        r = contact.p_palm - centre
        for t in (t1, t2):
            rows.append(np.concatenate([t, np.cross(r, t)]))  # t · (δω × r) = δω · (r × t)
            rhs.append(t @ delta)
    solution, *_ = np.linalg.lstsq(np.array(rows), np.array(rhs), rcond=None)
    return solution[:3], solution[3:]


def twist_about_y(R: np.ndarray) -> float:
    """The swing–twist angle [rad] of a rotation matrix about the palm's y axis."""
    w, _x, y, _z = _quaternion(R)
    return float(2.0 * np.arctan2(y, w)) if w >= 0 else float(2.0 * np.arctan2(-y, -w))


def _quaternion(R: np.ndarray) -> tuple[float, float, float, float]:
    x, y, z, w = Rotation.from_matrix(R).as_quat()
    return float(w), float(x), float(y), float(z)


@dataclass
class RotationEstimator:
    """Accumulates the object's turn about the palm's y axis [rad] from successive (q, frames)."""

    fingers: tuple[Finger, ...] = (Finger.INDEX, Finger.MIDDLE, Finger.THUMB)
    angle_rad: float = field(init=False, default=0.0)
    max_increment_rad: float = 0.05
    """An increment larger than this (≈ 3°, several times what one iteration turns) is slip, not a turn."""
    R_turned: np.ndarray = field(init=False, default_factory=lambda: np.eye(3))
    updates: int = field(init=False, default=0)
    skipped: int = field(init=False, default=0)
    _last: list[SensedContact] = field(init=False, default_factory=list)

    def reset(self, q: np.ndarray, frames: Sequence[TactileFrame]) -> None:
        """Start from zero at this configuration."""
        self.angle_rad = 0.0
        self.R_turned = np.eye(3)
        self.updates = 0
        self.skipped = 0
        self._last = self._sense(q, frames)

    @property
    def contacts(self) -> list[SensedContact]:
        """The contacts sensed at the last reset or update."""
        return list(self._last)

    def _sense(self, q: np.ndarray, frames: Sequence[TactileFrame]) -> list[SensedContact]:
        return [c for c in sense_contacts(q, frames, self.fingers).values() if c is not None]

    def update(self, q: np.ndarray, frames: Sequence[TactileFrame]) -> float:
        """Move on to the new measurement; returns the accumulated angle [rad].

        An increment counts only when every finger touched at both ends of it: a
        contact that was lost (or has just been made) was not sticking, and two
        contacts alone let a roll about the line between them pass for a turn.
        """
        now = self._sense(q, frames)
        touching = {c.finger for c in now}
        if len(self._last) == len(self.fingers) and touching == {c.finger for c in self._last}:
            kin = forward_kinematics(q)
            moved = [kin.point(c.finger, c.p_distal) for c in self._last]
            _dt, domega = rigid_increment(self._last, moved)
            if float(np.linalg.norm(domega)) <= self.max_increment_rad:
                self.R_turned = Rotation.from_rotvec(domega).as_matrix() @ self.R_turned
                self.angle_rad = twist_about_y(self.R_turned)
                self.updates += 1
            else:
                self.skipped += 1  # a contact sliding away, not a turn: ζ = 1 mm turns the object ~1°
        else:
            self.skipped += 1
        self._last = now
        return self.angle_rad
