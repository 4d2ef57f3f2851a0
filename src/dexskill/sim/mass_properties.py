"""Mass properties of the solids an object is made of: volume, centroid, inertia.

Closed triangle meshes and convex hulls by signed tetrahedra, unions of
non-overlapping convex pieces by the parallel-axis theorem, and MuJoCo's
native primitives in closed form. All at uniform unit density unless a mass
is given.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import ConvexHull

from dexskill.sim.objects import ObjectSpec, Shape

Array = NDArray[np.float64]


def hull_mass_properties(points: Array) -> tuple[float, Array, Array]:
    """Mass properties of the convex hull of ``points``, at unit density.

    Args:
        points: the points [m] (k, 3).

    Returns:
        Volume [m^3], centroid [m] (3,) and inertia about it per unit density [m^5] (3, 3).
    """
    hull = ConvexHull(points)
    return solid_mass_properties(
        points, outward_faces(points, hull.simplices.astype(np.intp), hull.equations[:, :3])
    )


def outward_faces(points: Array, faces: NDArray[np.intp], normals: Array) -> NDArray[np.intp]:
    """Reorder each triangle so that its winding gives the outward normal.

    Args:
        points: the vertices (k, 3).
        faces: triangles as vertex indices (f, 3).
        normals: each triangle's outward normal (f, 3).

    Returns:
        The triangles (f, 3), each wound counter-clockwise seen from outside.
    """
    a, b, c = points[faces[:, 0]], points[faces[:, 1]], points[faces[:, 2]]
    flip = np.einsum("ij,ij->i", np.cross(b - a, c - a), normals) < 0
    faces = faces.copy()
    faces[flip] = faces[flip][:, ::-1]
    return faces


def solid_mass_properties(points: Array, faces: NDArray[np.intp]) -> tuple[float, Array, Array]:
    r"""Mass properties of a closed, outward-wound triangle mesh of uniform unit density.

    Sums signed tetrahedra from a reference point; the second moment of a
    tetrahedron (0, a, b, c), with :math:`s = a + b + c`, is

    .. math::

        \frac{V}{20} \left(a a^\top + b b^\top + c c^\top + s s^\top\right)

    Args:
        points: the vertices [m] (k, 3).
        faces: outward-wound triangles as vertex indices (f, 3).

    Returns:
        Volume [m^3], centroid [m] (3,) and inertia about it per unit density [m^5] (3, 3).
    """
    ref = points.mean(axis=0)
    a, b, c = (points[faces[:, k]] - ref for k in range(3))
    vol = np.einsum("ij,ij->i", a, np.cross(b, c)) / 6.0
    volume = float(vol.sum())
    s = a + b + c
    centroid_rel = (vol[:, None] * s).sum(axis=0) / (4.0 * volume)
    second = np.einsum("i,ij,ik->jk", vol / 20.0, a, a)
    second += np.einsum("i,ij,ik->jk", vol / 20.0, b, b)
    second += np.einsum("i,ij,ik->jk", vol / 20.0, c, c)
    second += np.einsum("i,ij,ik->jk", vol / 20.0, s, s)
    second -= volume * np.outer(centroid_rel, centroid_rel)
    inertia = np.trace(second) * np.eye(3) - second
    return volume, ref + centroid_rel, inertia


def union_mass_properties(hulls_m: Sequence[Array]) -> tuple[float, Array, Array]:
    """Mass properties of non-overlapping convex hulls, at unit density.

    Args:
        hulls_m: each hull's vertices [m] (k, 3).

    Returns:
        Volume [m^3], centroid [m] (3,) and inertia about it per unit density [m^5] (3, 3).
    """
    props = [hull_mass_properties(vertices) for vertices in hulls_m]
    volume = float(np.sum([v for v, _, _ in props]))
    centroid = np.sum([v * c for v, c, _ in props], axis=0) / volume
    inertia = np.zeros((3, 3))
    for v, c, i in props:
        d = c - centroid
        inertia += i + v * (d @ d * np.eye(3) - np.outer(d, d))
    return volume, centroid, inertia


def primitive_mass_properties(spec: ObjectSpec) -> tuple[str, Array, Array, float, Array]:
    """A native primitive's MuJoCo geom and mass properties, about its centre.

    Args:
        spec: an object of a primitive shape (sphere, cylinder, box or ellipsoid).

    Returns:
        Its MuJoCo type, MJCF size, full extents [m] (3,), volume [m^3] and principal
        inertia per unit mass [m^2] (3,).
    """
    if spec.shape is Shape.SPHERE:
        assert spec.radius is not None
        r = spec.radius
        return "sphere", np.array([r]), np.full(3, 2 * r), 4 / 3 * np.pi * r**3, np.full(3, 0.4 * r**2)
    if spec.shape is Shape.CYLINDER:
        assert spec.radius is not None and spec.height is not None
        r, h = spec.radius, spec.height
        side = (3 * r**2 + h**2) / 12
        return (
            "cylinder",
            np.array([r, h / 2]),
            np.array([2 * r, 2 * r, h]),
            np.pi * r**2 * h,
            np.array([side, side, r**2 / 2]),
        )
    assert spec.size is not None
    x, y, z = spec.size
    if spec.shape is Shape.BOX:
        diag = np.array([y**2 + z**2, x**2 + z**2, x**2 + y**2]) / 12
        return "box", spec.size / 2, spec.size.copy(), x * y * z, diag
    a, b, c = spec.size / 2  # ellipsoid semi-axes
    diag = np.array([b**2 + c**2, a**2 + c**2, a**2 + b**2]) / 5
    return "ellipsoid", spec.size / 2, spec.size.copy(), 4 / 3 * np.pi * a * b * c, diag
