"""How strong the grasp is right now, from the sensed contacts (beyond seed 001).

:class:`GraspMonitor` turns the contacts the fingertips feel into
:class:`dexskill.grasp.Contact` s with an assumed friction coefficient and
reports a :class:`GraspHealth`: the Ferrari–Canny ε and the friction margin.
docs/rotation.md says how the margin is chosen.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from dexskill.control.touch import SensedContact
from dexskill.core.errors import ConfigError
from dexskill.grasp import Contact, Objective, ferrari_canny_l1, friction_margin, optimize_forces


@dataclass(frozen=True)
class GraspHealth:
    """ε [N per N] and friction margin [N] (NaN when fewer than 2 contacts or infeasible).

    Attributes:
        n_contacts: the contacts that pressed.
        epsilon: the Ferrari–Canny L1 quality; 0 when the contacts no longer form a force-closure grasp.
        friction_margin_n: the smallest μ·c_n − |c_t| [N] over the contacts; NaN when the
            measured forces cannot be balanced inside the cones.
    """

    n_contacts: int
    epsilon: float
    friction_margin_n: float


@dataclass(frozen=True)
class GraspMonitor:
    """``mu``: the friction coefficient assumed for the unknown object; ``band``: normal-force tolerance."""

    mu: float = 0.5
    band: float = 0.2

    def __post_init__(self) -> None:
        if not (np.isfinite(self.mu) and self.mu > 0):
            raise ConfigError(f"mu must be a finite number > 0, got {self.mu}")
        if not (0 < self.band < 1):
            raise ConfigError(f"band must lie in (0, 1), got {self.band}")

    def assess(self, contacts: Sequence[SensedContact]) -> GraspHealth:
        """The grasp's health now.

        The contacts that press become contacts about their centroid with
        friction ``mu`` and each normal force within ±``band`` of what its pad
        measures; the friction margin is that of the self-balancing contact
        forces with the largest smallest margin (no load is known).

        Args:
            contacts: the sensed contacts, palm frame.

        Returns:
            ε and the friction margin; ε 0 and the margin NaN below two pressing contacts.
        """
        present = [c for c in contacts if c.force_n > 0]
        if len(present) < 2:
            return GraspHealth(len(present), 0.0, float("nan"))
        centre = np.mean([c.p_palm for c in present], axis=0)
        model = [
            Contact(
                position=c.p_palm - centre,
                normal=c.normal_palm,
                mu=self.mu,
                min_normal=(1 - self.band) * c.force_n,
                max_normal=(1 + self.band) * c.force_n,
            )
            for c in present
        ]
        quality = ferrari_canny_l1(model)
        solution = optimize_forces(model, np.zeros(6), objective=Objective.MAX_MARGIN)
        margin = (
            float(np.min(friction_margin(solution.c, solution.limits)))
            if solution and solution.c is not None
            else float("nan")
        )
        return GraspHealth(len(present), quality.epsilon, float(margin))
