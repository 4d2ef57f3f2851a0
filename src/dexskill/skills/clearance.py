"""Whether a hand's links, not its pads, run into the object along a planned path.

:class:`LinkClearance` compiles the hand with the object once and, for postures and object
poses along a plan, reports how deep the deepest link (any hand geom but the four pads)
sinks into the object. :func:`dexskill.skills.transfer.transfer` moves the object's start
away from the palm while it does.
"""

from __future__ import annotations

import mujoco
import numpy as np
from numpy.typing import NDArray

from dexskill.hands import HandModel
from dexskill.hands.allegro import FINGERS, N_JOINTS
from dexskill.sim.object_geometry import ObjectGeometry
from dexskill.sim.objects import ObjectSpec
from dexskill.sim.scene import SceneOptions, scene_mjcf

FloatArray = NDArray[np.float64]


class LinkClearance:
    """The hand and one object in a scene of their own, for penetration queries.

    Args:
        hand: the hand.
        spec: the object.
    """

    def __init__(self, hand: HandModel, spec: ObjectSpec) -> None:
        geometry = ObjectGeometry.from_spec(spec)
        xml = scene_mjcf(
            spec,
            geometry,
            object_pos=np.asarray(hand.grasp_site_palm, dtype=float),
            object_quat=np.array([1.0, 0.0, 0.0, 0.0]),
            options=SceneOptions(),
            hand=hand,
        )
        self.model = mujoco.MjModel.from_xml_string(xml)
        self.data = mujoco.MjData(self.model)
        body = self.model.body("object").id
        self._object_geoms = frozenset(np.flatnonzero(self.model.geom_bodyid == body).tolist())
        pads = {self.model.geom(f"{f.label}_pad").id for f in FINGERS}
        palm_tree = {int(b) for b in range(self.model.nbody) if b != body and b != 0}
        self._link_geoms = frozenset(
            g
            for g in range(self.model.ngeom)
            if int(self.model.geom_bodyid[g]) in palm_tree and g not in pads and g not in self._object_geoms
        )
        self._finger_geoms = [
            frozenset(
                g
                for g in self._link_geoms
                if self.model.body(int(self.model.geom_bodyid[g])).name.startswith(f"{f.label}_link")
            )
            for f in FINGERS
        ]
        joint = self.model.joint("object_free").id
        self._qpos = int(self.model.jnt_qposadr[joint])

    def deepest_m(
        self, q: FloatArray, object_pos: FloatArray, object_quat: FloatArray, finger: int | None = None
    ) -> float:
        """How deep the deepest link sinks into the object [m]; 0 when none touches it.

        Args:
            q: joint angles [rad] (16,).
            object_pos: the object's position, palm frame [m] (3,).
            object_quat: its orientation, w x y z (4,).
            finger: only that finger's links (0 index … 3 thumb); None: every link and the palm.

        Returns:
            The largest penetration of a link geom into an object geom [m].
        """
        return self._overlap(q, object_pos, object_quat, finger)[0]

    def push_m(self, q: FloatArray, object_pos: FloatArray, object_quat: FloatArray) -> FloatArray:
        """Where to move the object to free it of the links: the deepest overlap along its normal [m] (3,).

        Args:
            q: joint angles [rad] (16,).
            object_pos: the object's position, palm frame [m] (3,).
            object_quat: its orientation, w x y z (4,).

        Returns:
            The displacement, palm frame, that takes the object out of the deepest link
            (zero when none touches it).
        """
        return self._overlap(q, object_pos, object_quat, None)[1]

    def _overlap(
        self, q: FloatArray, object_pos: FloatArray, object_quat: FloatArray, finger: int | None
    ) -> tuple[float, FloatArray]:
        self.data.qpos[:N_JOINTS] = q
        self.data.qpos[self._qpos : self._qpos + 3] = object_pos
        self.data.qpos[self._qpos + 3 : self._qpos + 7] = object_quat
        mujoco.mj_forward(self.model, self.data)
        links = self._link_geoms if finger is None else self._finger_geoms[finger]
        deepest = 0.0
        push = np.zeros(3)
        for contact in self.data.contact[: self.data.ncon]:
            g1, g2 = int(contact.geom1), int(contact.geom2)
            if g1 in links and g2 in self._object_geoms:
                sign = 1.0  # MuJoCo's contact normal points from geom1 to geom2: link to object
            elif g2 in links and g1 in self._object_geoms:
                sign = -1.0
            else:
                continue
            depth = -float(contact.dist)
            if depth > deepest:
                deepest = depth
                push = sign * np.asarray(contact.frame[:3]) * depth
        return deepest, push
