"""An increment read from two contacts: across their line from the displacements, along it from the normals.

When only index and middle touch, their displacements leave the turn about the
line between them unseen; :func:`turn_about_contact_line` reads it from the
turn of their normals instead and returns a :class:`ContactLineTurn`.
docs/rotation.md says when that reading errs and by how much.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dexskill.control.gibbs import rotation_from_gibbs


@dataclass(frozen=True, eq=False)
class ContactLineTurn:
    """An increment read from two contacts: its Gibbs vector, across their line and along it.

    Attributes:
        across: the part g⊥ square to the line, from the displacements (3,).
        along: the part along it, 2 tan(θ/2), from the normals' turn θ [rad].
        line_u: the unit vector from the first contact's point to the second's (3,).
    """

    across: np.ndarray
    along: float
    line_u: np.ndarray

    @property
    def gibbs(self) -> np.ndarray:
        """The whole increment's Gibbs vector g = g⊥ + 2 tan(θ/2) u (3,)."""
        return self.across + self.along * self.line_u


def turn_about_contact_line(
    points_palm: np.ndarray,
    displacements: np.ndarray,
    normals_start_palm: np.ndarray,
    normals_end_palm: np.ndarray,
) -> ContactLineTurn:
    r"""The increment from two contacts (their points and normals), split about their line.

    With u the unit vector along the line between the points and L its length,
    the rotation across the line is exact from the displacements (for a rigid
    motion δ₁ − δ₀ = g × (p₁ − p₀)). Along the line they say nothing; there the
    turn θ is the mean turn of the two normals about u once g⊥'s rotation is
    taken out of them:

    .. math::

        g_\perp = \frac{u \times (\delta_1 - \delta_0)}{L}, \qquad
        g = g_\perp + 2 \tan(\theta / 2)\, u

    exact for a turn about the line alone, second order otherwise.

    Args:
        points_palm: the two points, placed halfway as
            :func:`dexskill.control.rigid_motion.contact_displacements` gives them, palm frame [m] (2, 3).
        displacements: their displacements [m] (2, 3).
        normals_start_palm: the contacts' unit normals at the start (2, 3).
        normals_end_palm: the same at the end (2, 3).

    Returns:
        The increment, across the line and along it.

    Raises:
        ValueError: the points or displacements are not (2, 3), or the two points coincide.
    """
    points = np.asarray(points_palm, dtype=float)
    deltas = np.asarray(displacements, dtype=float)
    if points.shape != (2, 3) or deltas.shape != (2, 3):
        raise ValueError(
            f"need two points and displacements of shape (2, 3), got {points.shape} and {deltas.shape}"
        )
    line = points[1] - points[0]
    length = math.sqrt(float(line @ line))
    if length < 1e-6:
        raise ValueError("the two contacts coincide: no line between them")
    u = line / length
    g_across = np.cross(u, deltas[1] - deltas[0]) / length
    # A normal not square to the line turns about it under g⊥ too: take that turn out first.
    across = rotation_from_gibbs(g_across)
    turns = []
    for a, b in zip(
        np.asarray(normals_start_palm, dtype=float), np.asarray(normals_end_palm, dtype=float), strict=True
    ):
        a = across @ a
        a = a - (a @ u) * u
        b = b - (b @ u) * u
        turns.append(math.atan2(float(u @ np.cross(a, b)), float(a @ b)))
    theta = 0.5 * (turns[0] + turns[1])
    return ContactLineTurn(g_across, 2.0 * math.tan(0.5 * theta), u)
