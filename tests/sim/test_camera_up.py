"""The video's camera: the world's up (+x) up in the image, and a ground with no void behind the hand."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from dexskill.core.errors import ConfigError
from dexskill.sim import CameraView, SceneRenderer

W, H = 160, 128
FLOOR_ONLY = """
<mujoco>
  <visual><global offwidth="320" offheight="256"/></visual>
  <worldbody>
    <geom type="plane" size="0.5 0.5 0.01" pos="-0.25 0 0" zaxis="1 0 0" rgba="0.5 0.5 0.5 1"/>
    <light pos="1 0 0" dir="-1 0 0"/>
  </worldbody>
</mujoco>
"""


def test_a_z_up_view_is_mujoco_s_own_free_camera() -> None:
    """Two paths: the view's eye frame against the camera MuJoCo's mjv_updateScene builds."""
    view = CameraView(lookat=(0.1, -0.05, 0.2), distance_m=0.4, azimuth_deg=120.0, elevation_deg=-25.0)
    model = mujoco.MjModel.from_xml_string(FLOOR_ONLY)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    scene = mujoco.MjvScene(model, maxgeom=10)
    mujoco.mjv_updateScene(
        model, data, mujoco.MjvOption(), None, view.to_mjv_camera(), mujoco.mjtCatBit.mjCAT_ALL, scene
    )
    eye, forward, up = view.eye_frame()
    left, right = scene.camera  # the two eyes, half the model's eye spacing either side
    np.testing.assert_allclose(left.forward, forward, atol=1e-6)
    np.testing.assert_allclose(left.up, up, atol=1e-6)
    np.testing.assert_allclose((np.array(left.pos) + right.pos) / 2, eye, atol=1e-6)


@pytest.mark.parametrize("azimuth_deg", [-145.0, 0.0, 70.0])
def test_an_x_up_view_keeps_the_floor_horizontal(azimuth_deg: float) -> None:
    """The camera's right axis lies in the floor (⊥ x), and its up axis has a positive x."""
    view = CameraView(azimuth_deg=azimuth_deg, elevation_deg=-33.0, up="+x")
    _eye, forward, up = view.eye_frame()
    right = np.cross(forward, up)
    assert abs(right[0]) < 1e-12 and up[0] > 0 and forward[0] < 0
    np.testing.assert_allclose(
        [forward @ up, np.linalg.norm(forward), np.linalg.norm(up)], [0, 1, 1], atol=1e-12
    )


def test_looking_down_on_the_floor_shows_no_void() -> None:
    """MuJoCo draws a 1 m floor only 1 m wide, so this view sees past it; the renderer's ground fills that."""
    model = mujoco.MjModel.from_xml_string(FLOOR_ONLY)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    view = CameraView(
        lookat=(0.09, 0.02, 0.02), distance_m=0.26, azimuth_deg=-145.0, elevation_deg=-33.0, up="+x"
    )
    with SceneRenderer(model, width=W, height=H, view=view) as renderer:
        image = renderer.render(data, [None] * 4)[:H, :W]
    void = np.all(image == 0, axis=2)
    assert not void.any(), f"{void.mean():.1%} of the view is void"
    # The top row (far away) and the bottom row (near) are both floor: grey, lit.
    assert image[0].mean() > 20 and image[-1].mean() > 20


def test_an_unknown_up_axis_is_refused_with_those_allowed() -> None:
    with pytest.raises(ConfigError, match=r"up must be one of \+z, \+x, \+y"):
        CameraView(up="-x")
