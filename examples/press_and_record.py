"""Close thumb, index and middle on a shipped object, record it to HDF5 and film it.

    MUJOCO_GL=egl python examples/press_and_record.py

Writes press.h5 and press.mp4 in the current folder.
"""

import numpy as np

from dexskill.control import TRIPOD_PRESHAPE, ForceGrasp, ForceRegulation, GraspConfig
from dexskill.sim import (
    GRASP_SITE_PALM,
    CameraView,
    Recorder,
    SceneRenderer,
    VideoWriter,
    World,
    load_episode,
    load_object,
)

world = World(load_object("flat-jar"), q_initial=TRIPOD_PRESHAPE, rng=np.random.default_rng(0))
world.command_joints(TRIPOD_PRESHAPE)
grasp = ForceGrasp(world, GraspConfig(regulation=ForceRegulation(5.0), timeout_s=2.0))
view = CameraView(lookat=tuple(GRASP_SITE_PALM), distance_m=0.32, azimuth_deg=120.0, elevation_deg=-25.0)

with (
    Recorder("press.h5", mode="w") as recorder,
    SceneRenderer(world.model, view=view) as renderer,
    VideoWriter("press.mp4", fps=30.0) as video,
):
    recorder.begin_episode("press")
    world.attach_recorder(recorder)
    next_frame = 0.0

    def film(_forces: object) -> None:
        global next_frame
        if world.time_s >= next_frame:
            video.append(
                renderer.render(world.data, world.tactile_frames(), caption=f"t = {world.time_s:.2f} s")
            )
            next_frame += 1 / 30

    outcome = grasp.close(on_iteration=film)
    world.attach_recorder(None)
    recorder.end_episode(attrs={"grasp": outcome.status.value})

print(outcome.status.value, {f.label: round(v, 2) for f, v in outcome.forces_n.items()})
episode = load_episode("press.h5")
print(f"{episode.n_steps} steps recorded; last tactile forces [N]: {episode.contact_force_n[-1].round(2)}")
