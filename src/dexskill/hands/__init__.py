"""The robot hands with WTS-FT tips, the Allegro and the LEAP (kinematics, MJCF, servo); the human hand."""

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
from dexskill.hands.hand_model import ALLEGRO, LEAP, HandKind, HandModel, human_hand
from dexskill.hands.human import FingerChain, GloveFinger, UserProfile, default_user, load_user
from dexskill.hands.human_mjcf import Tripod, human_mjcf, tripod
from dexskill.hands.ik_status import IKStatus
from dexskill.hands.leap import LeapKinematics, LeapTripod
from dexskill.hands.leap_mjcf import LEAP_GAINS, leap_mjcf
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
    "ALLEGRO",
    "FINGERS",
    "HOME_POSE",
    "LEAP",
    "LEAP_GAINS",
    "LOWER_LIMITS",
    "N_JOINTS",
    "PAD_LENGTH_M",
    "PAD_WIDTH_M",
    "UPPER_LIMITS",
    "Finger",
    "FingerChain",
    "GloveFinger",
    "HandKind",
    "HandKinematics",
    "HandModel",
    "IKResult",
    "IKStatus",
    "JointServo",
    "LeapKinematics",
    "LeapTripod",
    "ServoConfig",
    "ServoGains",
    "Tripod",
    "UserProfile",
    "default_tool_point",
    "default_user",
    "forward_kinematics",
    "from_plane",
    "gravity_torques",
    "hand_mjcf",
    "human_hand",
    "human_mjcf",
    "in_plane_point",
    "in_workspace",
    "leap_mjcf",
    "load_user",
    "plane_pose",
    "solve_in_plane",
    "solve_point",
    "to_plane",
    "tripod",
    "within_limits",
]
