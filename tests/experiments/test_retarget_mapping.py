"""The retargeted glove → Allegro mapping: its force display does the virtual work of the joints it moves."""

import numpy as np

from dexskill.experiments.retarget_mapping import RetargetMapping
from dexskill.hands.human import UserProfile
from dexskill.hands.retarget import human_pose


def test_force_display_is_the_transpose_of_the_retargeted_map() -> None:
    """τ_θ · δθ = τ_q · δq for δq the retargeter's own answer to δθ (re-solved, not linearised)."""
    mapping = RetargetMapping(UserProfile("u", hand_length_m=0.18))
    theta = np.deg2rad([[25.0, 30.0, 20.0], [25.0, 30.0, 20.0], [20.0, 20.0, 14.0]])
    q = mapping.to_allegro(theta, 0.05)
    tau_q = np.random.default_rng(0).normal(0.0, 0.1, 16)
    tau_theta = mapping.to_human_torques(tau_q)
    eps = 1e-4
    rt = mapping.retargeter
    for k in range(9):
        d = np.zeros((3, 3))
        d.flat[k] = eps
        plus = rt.step(human_pose(theta + d, 0.05), q).q_rad
        minus = rt.step(human_pose(theta - d, 0.05), q).q_rad
        work_q = tau_q @ (plus - minus) / (2 * eps)
        # The re-solves converge to 1e-6 rad, so the central difference carries ~1e-5 N m.
        assert abs(tau_theta.flat[k] - work_q) <= 5e-5
    assert np.abs(tau_theta).max() > 1e-3  # the display is not trivially zero
