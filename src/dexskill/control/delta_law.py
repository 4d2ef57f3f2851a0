"""The Δd force law of Algorithm 1: how far a virtual contact point moves for a force error.

:func:`delta_d` gives the change of a finger's distance to the thumb for the
error e = F − F_d; :class:`DeltaLaw` chooses the intended form or seed 001's as
printed. docs/rotation.md compares the two.
"""

from __future__ import annotations

from enum import Enum
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from dexskill.control.virtual_contact_config import VirtualContactConfig


class DeltaLaw(Enum):
    """Which form of the Δd force law runs: the intended one, or seed 001's as printed (docs/rotation.md)."""

    INTENDED = "intended"
    PRINTED = "printed"


def delta_d(error_n: float, config: VirtualContactConfig, *, deadband_n: float | None = None) -> float:
    r"""The adjustment Δd [m] of the distance to the thumb for a force error e = F − F_d [N].

    Positive Δd moves the virtual point towards the thumb (more force). The
    intended law (:attr:`DeltaLaw.INTENDED`) and the printed one
    (:attr:`DeltaLaw.PRINTED`), with λ = ``config.lambda_m_per_n``:

    .. math::

        \Delta d_\text{intended} = \begin{cases} 2\lambda(|e| + e^2) & e \le 0 \\
            -\lambda e & e > 0 \end{cases}
        \qquad
        \Delta d_\text{printed} = \begin{cases} 2\lambda(e + e^2) & e \le 0 \\
            -\lambda e & e > 0 \end{cases}

    Within the deadband nothing moves; with ``deadband_n`` given, the law acts
    on the part of the error outside the band. The result is clipped to
    ±``config.max_step_m``.

    Args:
        error_n: the force error e = F − F_d [N].
        config: λ, the law, the step bound and the regulation's deadband.
        deadband_n: the band [N] around F_d in which nothing moves; None:
            ``config.regulation.deadband_n``, applied to the whole error.

    Returns:
        Δd [m], positive towards the thumb.
    """
    lam = config.lambda_m_per_n
    e = float(error_n)
    band = config.regulation.deadband_n if deadband_n is None else deadband_n
    if abs(e) <= band:
        return 0.0
    if deadband_n is not None:
        e -= np.sign(e) * band
    if config.law is DeltaLaw.PRINTED:
        raw = 2.0 * lam * (e + e * e) if e <= 0 else -lam * e
    else:
        raw = 2.0 * lam * (abs(e) + e * e) if e <= 0 else -lam * e
    return max(-config.max_step_m, min(config.max_step_m, float(raw)))
