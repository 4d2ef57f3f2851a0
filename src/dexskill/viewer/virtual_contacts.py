"""The virtual contact points P_I, P_M, P_T and each finger's working plane Π_i, as the page draws them.

Seed 001's controller moves a point per finger within that finger's plane; the
page shows where it is. A running controller gives its own points
(:meth:`VirtualContacts.of_controller`); without one (the closing routine, a
recording that predates them) they are the pads' centres of the commanded
joints (:meth:`VirtualContacts.of_commanded`). Palm frame, which is the world frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dexskill.control.force_regulation import REGULATED_FINGERS
from dexskill.control.virtual_contact import VirtualContactController
from dexskill.hands.allegro import forward_kinematics
from dexskill.hands.working_plane import default_tool_point
from dexskill.sim import Recorder

POINT_SERIES = "virtual_point_palm"
"""The recording's optional series of the controller's P_i [m], palm frame, (k, 3, 3)."""
PLANE_SERIES = "working_plane_palm"
"""The recording's optional series of each finger's plane pose Σ_i, palm frame, (k, 3, 4, 4)."""
MAX_SERIES_AGE_S = 0.2
"""A replayed step older than this beyond the last recorded P_i [s] shows its commanded joints' instead."""


@dataclass(frozen=True, eq=False)
class VirtualContacts:
    """P_i and Π_i of index, middle and thumb (:data:`REGULATED_FINGERS` order).

    Attributes:
        points_palm: the virtual contact points [m], palm frame, (3, 3).
        planes_palm: each working plane's frame Σ_i (its x and z span the plane), palm frame, (3, 4, 4).
    """

    points_palm: np.ndarray
    planes_palm: np.ndarray

    def __post_init__(self) -> None:
        if self.points_palm.shape != (3, 3) or self.planes_palm.shape != (3, 4, 4):
            raise ValueError(
                f"virtual contacts: points (3, 3) and planes (3, 4, 4) expected, got "
                f"{self.points_palm.shape} and {self.planes_palm.shape}"
            )

    @classmethod
    def of_controller(cls, controller: VirtualContactController) -> VirtualContacts:
        """The controller's own points, and the planes of its commanded joints.

        Args:
            controller: the running rotation controller.

        Returns:
            Its virtual contacts.
        """
        points = controller.virtual_points
        kin = forward_kinematics(controller.q_command)
        return cls(
            np.array([points[f] for f in REGULATED_FINGERS]),
            np.array([kin.T_palm_plane(f) for f in REGULATED_FINGERS]),
        )

    @classmethod
    def of_commanded(cls, q_cmd: np.ndarray) -> VirtualContacts:
        """The pads' centres and the planes of commanded joints: what a controller starts from.

        Args:
            q_cmd: commanded joints [rad] (16,).

        Returns:
            The virtual contacts those joints command.
        """
        kin = forward_kinematics(np.asarray(q_cmd, dtype=float))
        return cls(
            np.array([kin.point(f, default_tool_point(f)) for f in REGULATED_FINGERS]),
            np.array([kin.T_palm_plane(f) for f in REGULATED_FINGERS]),
        )


def record_virtual_contacts(recorder: Recorder, t_s: float, controller: VirtualContactController) -> None:
    """Append the controller's P_i and Π_i to the open episode's optional series.

    Args:
        recorder: the recorder, an episode open.
        t_s: the simulation time [s].
        controller: the running rotation controller.

    Raises:
        ConfigError: no episode is open.
        StoreError: the series cannot be written.
    """
    virtual = VirtualContacts.of_controller(controller)
    recorder.append_series(
        POINT_SERIES,
        t_s,
        virtual.points_palm,
        unit="m",
        frame="palm",
        description="the rotation controller's virtual contact points P_I, P_M, P_T",
    )
    recorder.append_series(
        PLANE_SERIES,
        t_s,
        virtual.planes_palm,
        unit="m",
        frame="palm",
        description="each finger's working-plane frame Σ_i (x and z span the plane), index, middle, thumb",
    )
