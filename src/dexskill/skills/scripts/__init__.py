"""The starter library's scripts: each module registers its own (`starter_script`)."""

from dexskill.skills.scripts import grasp, pen, pinch, rotate

__all__ = ["grasp", "pen", "pinch", "rotate"]
