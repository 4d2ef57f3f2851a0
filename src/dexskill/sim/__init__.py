"""The MuJoCo virtual world: the hand, one object, tactile synthesis, recording, rendering.

MuJoCo picks its OpenGL platform when it is first imported. On a machine with
no display the default (GLFW) cannot render, so this package selects EGL
unless the user chose a platform (``MUJOCO_GL``) or a display exists.
"""

import os

if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
    os.environ["MUJOCO_GL"] = "egl"

from dexskill.sim.ground_truth import ObjectContact, PadContact
from dexskill.sim.object_geometry import ObjectGeometry
from dexskill.sim.objects import ObjectSpec, Shape, load_object, object_from_dict, shipped_objects
from dexskill.sim.recorder import Recorder
from dexskill.sim.recording_reader import (
    Episode,
    EpisodeInfo,
    RecordingInfo,
    inspect_recording,
    list_episodes,
    load_episode,
)
from dexskill.sim.renderer import CameraView, SceneRenderer
from dexskill.sim.scene import SceneOptions
from dexskill.sim.step_record import StepRecord
from dexskill.sim.tactile_synthesis import PadModel, TactileSynthesizer
from dexskill.sim.video import VideoWriter
from dexskill.sim.world import GRASP_SITE_PALM, World, WorldConfig

__all__ = [
    "GRASP_SITE_PALM",
    "CameraView",
    "Episode",
    "EpisodeInfo",
    "ObjectContact",
    "ObjectGeometry",
    "ObjectSpec",
    "PadContact",
    "PadModel",
    "Recorder",
    "RecordingInfo",
    "SceneOptions",
    "SceneRenderer",
    "Shape",
    "StepRecord",
    "TactileSynthesizer",
    "VideoWriter",
    "World",
    "WorldConfig",
    "inspect_recording",
    "list_episodes",
    "load_episode",
    "load_object",
    "object_from_dict",
    "shipped_objects",
]
