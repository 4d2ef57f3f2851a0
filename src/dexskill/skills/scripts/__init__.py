"""The starter library's scripts: each module registers its own (`starter_script`)."""

from dexskill.skills.scripts import grasp, pinch

__all__ = ["grasp", "pinch"]
