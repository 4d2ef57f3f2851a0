"""Why equal fingertip forces need spread contact normals (docs/world.md, the tripod finding).

Three point contacts on a 30-mm cylinder, each pushing with 5 ± 0.5 N, friction μ:
with two fingers side by side against the thumb the grasp cannot balance, with the
three normals 120° apart it can — checked with the project's own LP.
"""

import numpy as np
import pytest

from dexskill.grasp import Contact, SolveStatus, optimize_forces

R = 0.03


def _contacts(angles_deg: list[float], y_m: list[float], mu: float) -> list[Contact]:
    out = []
    for angle, y in zip(angles_deg, y_m, strict=True):
        a = np.deg2rad(angle)
        radial = np.array([np.sin(a), 0.0, np.cos(a)])  # the cylinder's axis is y
        out.append(
            Contact(position=R * radial + [0, y, 0], normal=-radial, mu=mu, min_normal=4.5, max_normal=5.5)
        )
    return out


@pytest.mark.parametrize("mu", [0.5, 1.0, 1.5])
def test_two_fingers_against_one_thumb_cannot_balance_at_equal_force(mu: float) -> None:
    contacts = _contacts([0.0, 15.0, 187.5], [0.025, -0.025, 0.0], mu)
    weight = np.array([0.0, 0.0, -1.47, 0.0, 0.0, 0.0])
    assert optimize_forces(contacts, weight).status is SolveStatus.INFEASIBLE


@pytest.mark.parametrize("mu", [0.5, 1.0])
def test_three_normals_120_degrees_apart_balance(mu: float) -> None:
    # In one plane, so that the comparison is about the spread alone (no moments from offsets along the axis).
    contacts = _contacts([0.0, 120.0, 240.0], [0.0, 0.0, 0.0], mu)
    weight = np.array([0.0, 0.0, -1.47, 0.0, 0.0, 0.0])
    solution = optimize_forces(contacts, weight)
    assert solution.status is SolveStatus.OPTIMAL
    assert solution.residual < 1e-9
