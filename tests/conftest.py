"""Test-wide setup: headless rendering must be chosen before MuJoCo is imported."""

import os

if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
    os.environ["MUJOCO_GL"] = "egl"
