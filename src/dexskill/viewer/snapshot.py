"""One frame the page draws: :class:`Snapshot`, the step's record plus every body's and pad's pose.

The simulation thread takes one from a running world (:meth:`Snapshot.of_world`,
a few copies, no rendering); a replay computes the poses from the recorded joints
and object pose (:class:`Kinematics`), so both modes draw the same thing.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from dexskill.hands.allegro import N_JOINTS
from dexskill.sim import StepRecord, World
from dexskill.sim.scene import SceneIds
from dexskill.viewer.virtual_contacts import VirtualContacts


@dataclass(frozen=True, eq=False)
class Snapshot:
    """A frame for the page.

    Attributes:
        step: the recorded step (joints, tactile counts, contacts, object pose).
        xpos_world: every body's position [m], world frame, (nbody, 3).
        xquat_world: every body's orientation w x y z, world frame, (nbody, 4).
        pad_pos_world: each pad's centre [m], world frame, (4, 3).
        pad_rot_world: each pad's axes as columns, world frame, (4, 3, 3).
        virtual: the virtual contact points and working planes; None: those of the step's
            commanded joints (:meth:`VirtualContacts.of_commanded`).
    """

    step: StepRecord
    xpos_world: np.ndarray
    xquat_world: np.ndarray
    pad_pos_world: np.ndarray
    pad_rot_world: np.ndarray
    virtual: VirtualContacts | None = None

    @property
    def virtual_contacts(self) -> VirtualContacts:
        """P_i and Π_i of this frame: :attr:`virtual`, or those of the commanded joints."""
        return self.virtual if self.virtual is not None else VirtualContacts.of_commanded(self.step.q_cmd)

    @classmethod
    def of_world(cls, world: World, *, virtual: VirtualContacts | None = None) -> Snapshot:
        """The world's current state, copied so that the next step cannot change it.

        Args:
            world: the running world.
            virtual: the running controller's virtual contacts, if one runs.

        Returns:
            Its snapshot.
        """
        data, sites = world.data, pad_sites(world.model)
        return cls(
            step=world.step_record(),
            xpos_world=data.xpos.copy(),
            xquat_world=data.xquat.copy(),
            pad_pos_world=data.site_xpos[sites].copy(),
            pad_rot_world=data.site_xmat[sites].reshape(-1, 3, 3).copy(),
            virtual=virtual,
        )


def pad_sites(model: mujoco.MjModel) -> np.ndarray:
    """The pads' site ids, index, middle, ring, thumb.

    Args:
        model: the world's model.

    Returns:
        The ids (4,).
    """
    return SceneIds.lookup(model, has_object=False).pad_sites


class Kinematics:
    """Poses of every body from a recorded step, on a private copy of the world's model.

    Args:
        model: the world's model (only read).
        has_object: the model holds the object's free joint.
    """

    def __init__(self, model: mujoco.MjModel, *, has_object: bool) -> None:
        self._model = model
        self._data = mujoco.MjData(model)
        ids = SceneIds.lookup(model, has_object=has_object)
        self._object_qpos = ids.object_qpos
        self._sites = ids.pad_sites

    def snapshot(self, step: StepRecord, *, virtual: VirtualContacts | None = None) -> Snapshot:
        """The frame of ``step``: its joints and object pose put into the model, forward kinematics run.

        Args:
            step: a recorded step.
            virtual: the controller's virtual contacts recorded for it, if any.

        Returns:
            The step with every body's and pad's pose.
        """
        data = self._data
        data.qpos[:N_JOINTS] = step.q
        if self._object_qpos >= 0 and np.all(np.isfinite(step.object_pos)):
            data.qpos[self._object_qpos : self._object_qpos + 3] = step.object_pos
            data.qpos[self._object_qpos + 3 : self._object_qpos + 7] = step.object_quat
        mujoco.mj_kinematics(self._model, data)
        return Snapshot(
            step=step,
            xpos_world=data.xpos.copy(),
            xquat_world=data.xquat.copy(),
            pad_pos_world=data.site_xpos[self._sites].copy(),
            pad_rot_world=data.site_xmat[self._sites].reshape(-1, 3, 3).copy(),
            virtual=virtual,
        )
