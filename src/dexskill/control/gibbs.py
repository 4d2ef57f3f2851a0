"""Rotations as Gibbs vectors, and the turn of a rotation about the palm's y axis.

:func:`rotation_from_gibbs` turns an increment's Gibbs vector into its rotation;
:func:`twist_about_y` reads the swing–twist angle about y, the measure the
rotation experiment takes of the estimate and of the simulator's truth alike.
"""

from __future__ import annotations

import numpy as np

_EYE3 = np.eye(3)
_EYE3.setflags(write=False)


def rotation_from_gibbs(g: np.ndarray) -> np.ndarray:
    r"""The rotation whose Gibbs vector is g = 2 tan(θ/2) n.

    Cayley's formula, the rotation of the unnormalised quaternion (1, h):

    .. math::

        R = I + \frac{2}{1 + |h|^2} \left([h]_\times + [h]_\times^2\right), \qquad h = g / 2

    Args:
        g: the Gibbs vector (3,).

    Returns:
        The rotation matrix (3, 3).
    """
    x, y, z = (0.5 * float(v) for v in g)
    K = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return _EYE3 + (2.0 / (1.0 + x * x + y * y + z * z)) * (K + K @ K)


def twist_about_y(R: np.ndarray) -> float:
    r"""The swing–twist angle of a rotation matrix about the palm's y axis.

    The twist is 2 atan2(q_y, q_w) of the rotation's quaternion taken with
    q_w ≥ 0. As 4 q_w² = 1 + tr R and 4 q_w q_y = R₀₂ − R₂₀, no quaternion need
    be built:

    .. math::

        \theta_y = 2 \operatorname{atan2}(R_{02} - R_{20},\; 1 + \operatorname{tr} R)

    Args:
        R: the rotation matrix (3, 3), palm frame.

    Returns:
        The twist [rad], in (−π, π].
    """
    return float(2.0 * np.arctan2(R[0, 2] - R[2, 0], 1.0 + R[0, 0] + R[1, 1] + R[2, 2]))
