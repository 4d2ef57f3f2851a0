"""One convex mesh geom of an object, stored exactly as MuJoCo stores it.

MuJoCo moves a mesh to its volume centroid and keeps float32 vertices;
`ConvexPiece` does the same, and builds its face planes from those very
vertices, so a ray cast against the planes agrees with ``mujoco.mj_ray`` to
round-off (~1e-15 m) instead of float32's ~1e-8 m. MuJoCo also turns a mesh to
its principal axes; for a symmetric piece that is at most an exact axis
permutation, but for oblique principal axes the agreement is ~1e-8 m.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import ConvexHull

from dexskill.sim.mass_properties import hull_mass_properties, outward_faces

_PLANE_DEDUP = 1e-12  # planes closer than this (unit normal and offset [m]) are the same face

Array = NDArray[np.float64]


def frozen(values: ArrayLike) -> Array:
    """A read-only float copy of ``values``.

    Args:
        values: any array-like of numbers.

    Returns:
        The copy, float64, not writeable.
    """
    array = np.array(values, dtype=float)
    array.flags.writeable = False
    return array


def float32(values: Array) -> Array:
    """``values`` rounded to float32, as doubles.

    Args:
        values: float64 array of any shape.

    Returns:
        The rounded values, float64, same shape.
    """
    return values.astype(np.float32).astype(np.float64)


@dataclass(frozen=True, eq=False)
class ConvexPiece:
    """One convex mesh geom of an object.

    Attributes:
        local_m: vertices [m] as written to MJCF, about `pos_m`; float32-exact. (k, 3)
        pos_m: the geom's position [m] in the object frame, as written to MJCF. (3,)
        vertices_m: the vertices [m] in the object frame as MuJoCo compiles
            them: MuJoCo moves ``local_m`` to its volume centroid c (about
            1e-10 m away), stores ``float32(local_m - c)`` and moves the geom
            to ``pos_m + c``; this repeats that. (k, 3)
        normals: outward unit normals of the faces, object frame. (f, 3)
        offsets_m: plane offsets [m]: the piece is ``normals @ x <= offsets_m``. (f,)
    """

    local_m: Array
    pos_m: Array
    vertices_m: Array
    normals: Array
    offsets_m: Array

    @classmethod
    def from_points(cls, points_m: ArrayLike) -> ConvexPiece:
        """The convex hull of ``points_m``, stored as MuJoCo stores it.

        Args:
            points_m: the points [m], object frame (k, 3); the hull's vertices are kept.

        Returns:
            The piece, with its face planes built from the float32 vertices MuJoCo compiles.
        """
        points = np.asarray(points_m, dtype=float)
        points = points[ConvexHull(points).vertices]
        _, centre, _ = hull_mass_properties(points)
        local = float32(points - centre)
        # What MuJoCo's compiler does with the mesh: move it to its centroid (here ~1e-10 m
        # away, from the rounding above), store float32 vertices and move the geom instead.
        _, shift, _ = hull_mass_properties(local)
        vertices = float32(local - shift) + (centre + shift)
        hull = ConvexHull(vertices)
        faces = outward_faces(vertices, hull.simplices.astype(np.intp), hull.equations[:, :3])
        a, b, c = (vertices[faces[:, k]] for k in range(3))
        normals = np.cross(b - a, c - a)
        normals /= np.linalg.norm(normals, axis=1, keepdims=True)
        planes = np.column_stack([normals, np.einsum("ij,ij->i", normals, a)])
        _, keep = np.unique(np.round(planes / _PLANE_DEDUP), axis=0, return_index=True)
        planes = planes[np.sort(keep)]
        return cls(
            local_m=frozen(local),
            pos_m=frozen(centre),
            vertices_m=frozen(vertices),
            normals=frozen(planes[:, :3]),
            offsets_m=frozen(planes[:, 3]),
        )
