"""The page draws the model's own geometry: each geom's mesh fills MuJoCo's own bounding box of it."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from dexskill.viewer.model_geoms import geom_meshes

TINY = """
<mujoco>
  <asset>
    <mesh name="tet" vertex="0 0 0  0.02 0 0  0 0.03 0  0 0 0.04"/>
  </asset>
  <worldbody>
    <geom name="floor" type="plane" size="1 1 0.1"/>
    <body name="b" pos="0.1 0.2 0.3" quat="0.9 0.1 0.3 0.2">
      <freejoint/>
      <geom name="box" type="box" size="0.01 0.02 0.03" pos="0.01 0 0" euler="0.3 0.2 0.1"/>
      <geom name="sphere" type="sphere" size="0.015" pos="0 0.05 0"/>
      <geom name="capsule" type="capsule" size="0.01 0.02" pos="0 0 0.05" euler="0 1.2 0"/>
      <geom name="cylinder" type="cylinder" size="0.012 0.03" pos="-0.04 0 0"/>
      <geom name="ellipsoid" type="ellipsoid" size="0.01 0.02 0.005"/>
      <geom name="tet" type="mesh" mesh="tet" pos="0 -0.05 0"/>
      <geom name="hidden" type="box" size="0.01 0.01 0.01" group="4"/>
    </body>
  </worldbody>
</mujoco>
"""


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_string(TINY)


def test_every_drawable_geom_is_drawn_in_its_body(model: mujoco.MjModel) -> None:
    meshes = {m.name: m for m in geom_meshes(model)}
    assert set(meshes) == {"box", "sphere", "capsule", "cylinder", "ellipsoid", "tet"}  # no plane, no group 4
    assert {m.body for m in meshes.values()} == {model.body("b").id}


def test_each_mesh_spans_mujoco_s_own_bounding_box_of_the_geom(model: mujoco.MjModel) -> None:
    """Two paths: the mesh's extent in the geom frame against the compiler's ``geom_aabb``."""
    for mesh in geom_meshes(model):
        i = model.geom(mesh.name).id
        R = np.empty(9)
        mujoco.mju_quat2Mat(R, model.geom_quat[i])
        in_geom = (mesh.vertices_body - model.geom_pos[i]) @ R.reshape(3, 3)
        centre, half = model.geom_aabb[i][:3], model.geom_aabb[i][3:]
        low, high = in_geom.min(axis=0), in_geom.max(axis=0)
        # Tessellated curves lie inside the true surface by at most a few per cent of the radius.
        np.testing.assert_allclose((low + high) / 2, centre, atol=2e-4, err_msg=mesh.name)
        np.testing.assert_allclose((high - low) / 2, half, rtol=0.04, atol=2e-5, err_msg=mesh.name)


def test_the_box_has_the_volume_of_its_size(model: mujoco.MjModel) -> None:
    box = next(m for m in geom_meshes(model) if m.name == "box")
    v, f = box.vertices_body.astype(float), box.faces
    volume = np.einsum("ij,ij->i", v[f[:, 0]], np.cross(v[f[:, 1]], v[f[:, 2]])).sum() / 6.0
    assert volume == pytest.approx(0.02 * 0.04 * 0.06, rel=1e-5)
