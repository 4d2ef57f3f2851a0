"""Truth statics: what the simulator's contacts allow the grasping fingers' forces to be.

Diagnostics the controllers never read: they see only tactile frames and joints.
"""

from __future__ import annotations

import numpy as np

from dexskill.control import REGULATED_FINGERS
from dexskill.grasp import Contact, ContactModel, nearest_to_targets
from dexskill.sim.world import World


def force_floor(world: World, targets_n: np.ndarray) -> float:
    """The smallest max |F_i − F_d,i| over index, middle and thumb that statics allows now [N].

    Built from the simulator's contacts (truth, never shown to the controller):
    every hand–object contact with MuJoCo's friction and torsion coefficients, the
    contacts on each grasping fingertip's pad summed against its target
    (:func:`dexskill.grasp.nearest_to_targets`). The load is what the contacts
    carry now — the object's weight and its inertia, read as the net contact
    wrench — so the simulator's own contact forces are one of the sets the LP
    ranges over, and never beat it.

    Args:
        world: the world, read for its true contacts and the object's weight.
        targets_n: F_d of index, middle and thumb, shape (3,) [N].

    Returns:
        The floor [N]; NaN when a fingertip does not touch; inf if the LP finds
        nothing (it should not: the true forces are feasible).
    """
    com, _gravity = world.object_weight()
    contacts: list[Contact] = []
    groups: dict[int, list[int]] = {f.value: [] for f in REGULATED_FINGERS}
    load = np.zeros(6)  # W c = -f: f is what the contacts balance, minus their net wrench about the com
    for c in world.object_contacts():
        model = ContactModel.SOFT_FINGER if c.torsion_mu > 0 else ContactModel.POINT_FRICTION
        if c.pad in groups:
            groups[c.pad].append(len(contacts))
        arm = c.point - com
        contacts.append(Contact(arm, c.normal, model=model, mu=c.mu, torsion_mu=c.torsion_mu))
        load[:3] -= c.force
        load[3:] -= np.cross(arm, c.force)
    if any(not members for members in groups.values()):
        return float("nan")
    pads = [groups[f.value] for f in REGULATED_FINGERS]
    return nearest_to_targets(contacts, load, targets_n, groups=pads).spread_n
