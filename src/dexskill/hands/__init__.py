"""Kinematics, working planes, servo and MJCF of the right Allegro hand with WTS-FT fingertips."""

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
from dexskill.hands.servo import JointServo, ServoConfig
from dexskill.hands.working_plane import (
    IKResult,
    IKStatus,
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
    "HandKinematics",
    "IKResult",
    "IKStatus",
    "JointServo",
    "ServoConfig",
    "ServoGains",
    "default_tool_point",
    "forward_kinematics",
    "from_plane",
    "gravity_torques",
    "hand_mjcf",
    "in_plane_point",
    "in_workspace",
    "plane_pose",
    "solve_in_plane",
    "solve_point",
    "to_plane",
    "within_limits",
]
