"""Kinematics of the right Allegro hand with WTS-FT fingertips, its MJCF and servo; the human hand."""

from dexskill.hands.allegro import (
    FINGERS,
    HOME_POSE,
    LOWER_LIMITS,
    N_JOINTS,
    PAD_LENGTH_M,
    PAD_WIDTH_M,
    UPPER_LIMITS,
    Finger,
    HandKinematics,
    forward_kinematics,
    gravity_torques,
    within_limits,
)
from dexskill.hands.allegro_mjcf import ServoGains, hand_mjcf
from dexskill.hands.human import FingerChain, GloveFinger, UserProfile, default_user, load_user
from dexskill.hands.ik_status import IKStatus
from dexskill.hands.servo import JointServo, ServoConfig
from dexskill.hands.working_plane import (
    IKResult,
    default_tool_point,
    from_plane,
    in_plane_point,
    in_workspace,
    plane_pose,
    solve_in_plane,
    solve_point,
    to_plane,
)

__all__ = [
    "FINGERS",
    "HOME_POSE",
    "LOWER_LIMITS",
    "N_JOINTS",
    "PAD_LENGTH_M",
    "PAD_WIDTH_M",
    "UPPER_LIMITS",
    "Finger",
    "FingerChain",
    "GloveFinger",
    "HandKinematics",
    "IKResult",
    "IKStatus",
    "JointServo",
    "ServoConfig",
    "ServoGains",
    "UserProfile",
    "default_tool_point",
    "default_user",
    "forward_kinematics",
    "from_plane",
    "gravity_torques",
    "hand_mjcf",
    "in_plane_point",
    "in_workspace",
    "load_user",
    "plane_pose",
    "solve_in_plane",
    "solve_point",
    "to_plane",
    "within_limits",
]
