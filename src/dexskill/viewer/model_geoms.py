"""The world's own MJCF geometry as meshes for the browser: one :class:`GeomMesh` per visible geom.

Every primitive of the MuJoCo model (box, sphere, capsule, cylinder, ellipsoid,
mesh) becomes a triangle mesh in its body's frame, so the page moves a body by
one pose and draws exactly what the simulator collides with.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
import trimesh

_GEOM = mujoco.mjtGeom


@dataclass(frozen=True)
class GeomMesh:
    """One geom's triangles in its body's frame.

    Attributes:
        name: the geom's name, or ``geom<i>``.
        body: the body id it moves with.
        vertices_body: vertices [m], body frame, (V, 3) float32.
        faces: triangles, (F, 3) uint32.
        rgba: its colour, 0 … 1, (4,).
    """

    name: str
    body: int
    vertices_body: np.ndarray
    faces: np.ndarray
    rgba: np.ndarray


def _primitive(model: mujoco.MjModel, i: int) -> trimesh.Trimesh | None:
    """The geom's shape centred on its own frame; None for planes and types not drawn."""
    kind, size = int(model.geom_type[i]), model.geom_size[i]
    if kind == _GEOM.mjGEOM_BOX:
        return trimesh.creation.box(extents=2.0 * size)
    if kind == _GEOM.mjGEOM_SPHERE:
        return trimesh.creation.icosphere(subdivisions=2, radius=size[0])
    if kind == _GEOM.mjGEOM_ELLIPSOID:
        sphere = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
        sphere.apply_scale(size)
        return sphere
    if kind == _GEOM.mjGEOM_CAPSULE:
        return trimesh.creation.capsule(height=2.0 * size[1], radius=size[0], count=[12, 12])
    if kind == _GEOM.mjGEOM_CYLINDER:
        return trimesh.creation.cylinder(radius=size[0], height=2.0 * size[1], sections=24)
    if kind == _GEOM.mjGEOM_MESH:
        mesh = int(model.geom_dataid[i])
        v0, nv = int(model.mesh_vertadr[mesh]), int(model.mesh_vertnum[mesh])
        f0, nf = int(model.mesh_faceadr[mesh]), int(model.mesh_facenum[mesh])
        return trimesh.Trimesh(model.mesh_vert[v0 : v0 + nv], model.mesh_face[f0 : f0 + nf], process=False)
    return None


def geom_meshes(model: mujoco.MjModel) -> tuple[GeomMesh, ...]:
    """Every drawable geom of the model, in its body's frame.

    Planes (the floor) are left to the page's grid; geoms in groups above 2 (MuJoCo's
    hidden groups) are skipped.

    Args:
        model: the compiled model.

    Returns:
        One mesh per geom, in geom order.
    """
    out: list[GeomMesh] = []
    for i in range(model.ngeom):
        if int(model.geom_group[i]) > 2 or model.geom_rgba[i][3] == 0.0:
            continue
        mesh = _primitive(model, i)
        if mesh is None:
            continue
        T = np.eye(4)
        rotation = np.empty(9)
        mujoco.mju_quat2Mat(rotation, model.geom_quat[i])
        T[:3, :3] = rotation.reshape(3, 3)
        T[:3, 3] = model.geom_pos[i]
        mesh.apply_transform(T)
        out.append(
            GeomMesh(
                name=model.geom(i).name or f"geom{i}",
                body=int(model.geom_bodyid[i]),
                vertices_body=np.asarray(mesh.vertices, dtype=np.float32),
                faces=np.asarray(mesh.faces, dtype=np.uint32),
                rgba=np.array(model.geom_rgba[i], dtype=float),
            )
        )
    return tuple(out)
