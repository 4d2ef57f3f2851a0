"""A contact at the edge of its pad: the limit of a turn that touch alone can see.

:class:`PadEdgeWatch` follows each finger's tactile barycentre from one
iteration to the next and names the fingers whose contact sits at the edge of
the sensing area and keeps moving outwards.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np

from dexskill.control.direction import Direction
from dexskill.devices.tactile import COLUMNS, ROWS, TEXEL_PITCH_M, TactileFrame
from dexskill.hands.allegro import Finger

_EDGE_CENTRES = np.array([(COLUMNS - 1) / 2, (ROWS - 1) / 2]) * TEXEL_PITCH_M
"""Pad coordinates [m] of the outermost texel centres, across and along: a barycentre cannot go beyond."""
_EDGE_CENTRES_XY = (float(_EDGE_CENTRES[0]), float(_EDGE_CENTRES[1]))

EDGE_GRACE_ITERATIONS = 6
"""Iterations a direction must have run before the edge is judged: a reversal can start."""
EDGE_MOTION_M = 5e-5
"""The outward motion [m] of a barycentre over one iteration that counts as moving."""


@dataclass
class PadEdgeWatch:
    """Which fingers' contacts have reached the edge of their pads while turning.

    Its state is the barycentres of the last iteration and how long the direction has run.
    """

    _last_pad_points: dict[Finger, tuple[float, float] | None] = field(init=False, default_factory=dict)
    _last_direction: Direction = field(init=False, default=Direction.STOP)
    _same_direction: int = field(init=False, default=0)

    def fingers_at_edge(
        self,
        frames: Sequence[TactileFrame],
        fingers: Iterable[Finger],
        direction: Direction,
        margin_m: float,
    ) -> tuple[Finger, ...]:
        """The fingers whose contact sits at the edge of the sensing area and moved outwards.

        Turning on would roll such a contact off the pad: the force would read
        zero while the finger still presses. Judged only once ``direction`` has
        run for :data:`EDGE_GRACE_ITERATIONS`, since just after a reversal the
        pads' compliance can still carry a contact outwards by a hair. The
        points are remembered only when no finger is at the edge.

        Args:
            frames: the hand's tactile frames, indexed by ``Finger.value``.
            fingers: the fingers to watch.
            direction: the commanded direction this iteration.
            margin_m: a barycentre this close [m] to the outermost texel centres is at the edge.

        Returns:
            The fingers at the edge, in the order of ``fingers``; empty when none is.
        """
        now: dict[Finger, tuple[float, float] | None] = {}
        for finger in fingers:
            contact = frames[finger.value].contact()
            now[finger] = (
                None if contact is None else (float(contact.point_pad[0]), float(contact.point_pad[1]))
            )
        # Two floats per finger at the control rate: plain Python, not numpy.
        limit_x, limit_y = _EDGE_CENTRES_XY[0] - margin_m, _EDGE_CENTRES_XY[1] - margin_m
        self._same_direction = self._same_direction + 1 if direction is self._last_direction else 0
        self._last_direction = direction
        out = []
        if direction is not Direction.STOP and self._same_direction >= EDGE_GRACE_ITERATIONS:
            for finger, point in now.items():
                before = self._last_pad_points.get(finger)
                if point is None or before is None:
                    continue
                x, y = abs(point[0]), abs(point[1])
                if (x >= limit_x and x > abs(before[0]) + EDGE_MOTION_M) or (
                    y >= limit_y and y > abs(before[1]) + EDGE_MOTION_M
                ):
                    out.append(finger)
        if not out:
            self._last_pad_points = now
        return tuple(out)
