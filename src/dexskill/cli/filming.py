"""Filming a run for the commands' ``--video``: a frame every 1/30 s of simulated time, tactile maps too."""

from __future__ import annotations

import contextlib
from pathlib import Path

from dexskill.sim import CameraView, SceneRenderer, VideoWriter, World

VIDEO_FPS = 30.0


class Film:
    """Renders the world into an MP4 at ``VIDEO_FPS`` of simulated time; the camera looks at the object.

    Args:
        world: the world to film; the camera aims at its object, or the grasp site without one.
        path: the MP4 file.
        stack: holds the renderer and the writer open; closing it closes the video.
    """

    def __init__(self, world: World, path: Path, stack: contextlib.ExitStack) -> None:
        self.world = world
        x, y, z = (float(v) for v in world.object_pose()[0]) if world.spec is not None else (0.09, 0.02, 0.02)
        # A 3/4 view from above the palm with the world's up (+x, against gravity) up in the image:
        # the floor is horizontal, and fills the frame behind the hand.
        view = CameraView(lookat=(x, y, z), distance_m=0.26, azimuth_deg=-145.0, elevation_deg=-33.0, up="+x")
        self.renderer = stack.enter_context(SceneRenderer(world.model, width=640, height=480, view=view))
        self.writer = stack.enter_context(VideoWriter(path, fps=VIDEO_FPS))
        self.next_t = 0.0

    def capture(self, caption: str | None = None) -> None:
        """Add a frame if one is due.

        Args:
            caption: the frame's caption; the simulated time by default.
        """
        world = self.world
        if world.time_s + 1e-9 < self.next_t:
            return
        self.next_t += 1.0 / VIDEO_FPS
        text = f"t = {world.time_s:.2f} s" if caption is None else caption
        self.writer.append(self.renderer.render(world.data, world.tactile_frames(), caption=text))
