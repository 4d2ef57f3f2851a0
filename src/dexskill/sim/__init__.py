"""The MuJoCo virtual world: the hand, one object, tactile synthesis, recording, rendering.

MuJoCo picks its OpenGL platform when it is first imported. On a machine with
no display the default (GLFW) cannot render, so this package selects EGL
unless the user chose a platform (``MUJOCO_GL``) or a display exists.
"""

import os

if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
    os.environ["MUJOCO_GL"] = "egl"
