"""Where a touch on the tip sphere falls on the WTS-FT's texels: the plan's test of a sensed contact."""

from __future__ import annotations

import numpy as np

from dexskill.devices.tactile import PAD_LENGTH_M, PAD_WIDTH_M, TEXEL_PITCH_M
from dexskill.hands import LEAP
from dexskill.hands.allegro import PAD_RADIUS_M, Finger
from dexskill.hands.leap import LOWER_LIMITS, UPPER_LIMITS, forward_kinematics
from dexskill.skills.hand_ik import HandIK
from dexskill.skills.placement import outside_sensing_rad


def test_a_touch_is_inside_exactly_where_its_arc_from_the_crest_lies_on_the_texels() -> None:
    # The texel grid and half a pitch round it, as arcs on the 12-mm sphere: a touch along
    # n from the centre lies at arc r·atan2(x, z) across and r·asin(y) along the pad.
    rng = np.random.default_rng(3)
    n = rng.normal(size=(4000, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    frames = np.broadcast_to(np.eye(3), (n.shape[0], 3, 3))
    across_m = PAD_RADIUS_M * np.abs(np.arctan2(n[:, 0], n[:, 2]))
    along_m = PAD_RADIUS_M * np.abs(np.arcsin(n[:, 1]))
    inside = (across_m <= (PAD_WIDTH_M + TEXEL_PITCH_M) / 2) & (along_m <= (PAD_LENGTH_M + TEXEL_PITCH_M) / 2)
    miss = outside_sensing_rad(frames, n)
    clear = np.abs(miss) > 1e-9
    assert inside.any() and (~inside).any()
    np.testing.assert_array_equal((miss < 0)[clear], inside[clear])
    # A pad turned by R sees the same touch turned with it.
    turn = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # 90° about the pad's normal
    turned = outside_sensing_rad(np.broadcast_to(turn, frames.shape), n @ turn.T)
    np.testing.assert_allclose(turned, miss, atol=1e-12)


def test_the_pad_frames_of_the_leaps_mjcf_match_its_forward_kinematics() -> None:
    # Two paths to the pad's axes: MuJoCo on the generated MJCF, and the URDF chain in numpy.
    ik = HandIK(LEAP)
    rng = np.random.default_rng(5)
    for _ in range(20):
        q = LOWER_LIMITS + rng.random(16) * (UPPER_LIMITS - LOWER_LIMITS)
        frames = ik.pad_frames(q)
        kin = forward_kinematics(q)
        for finger in Finger:
            np.testing.assert_allclose(frames[finger.value], kin.T_palm_pad(finger)[:3, :3], atol=1e-9)
