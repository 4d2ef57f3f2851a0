"""The solid an object spec describes, as MuJoCo collides with it.

:meth:`ObjectGeometry.from_spec` chooses the MuJoCo geoms for each shape (one native
geom, or convex pieces stored as MuJoCo stores them, :class:`ConvexPiece`) and
:class:`ObjectGeometry` gives their mass properties, their MJCF and ray casts against
exactly that solid, from :mod:`~dexskill.sim.mass_properties`,
:mod:`~dexskill.sim.object_mjcf` and :mod:`~dexskill.sim.ray_casting`. The objects
guide says what each shape becomes and why.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import QhullError

from dexskill.core.errors import ConfigError
from dexskill.sim import object_mjcf
from dexskill.sim.convex_piece import ConvexPiece, frozen
from dexskill.sim.mass_properties import (
    primitive_mass_properties,
    solid_mass_properties,
    union_mass_properties,
)
from dexskill.sim.objects import MIN_SIZE_M, ObjectSpec, Shape, read_mesh
from dexskill.sim.ray_casting import RayBundle, SolidRays

RING_SIDES = 32
"""Vertices of each ring of a revolution slice."""

_RING_BITS = 12  # significant bits of revolution radii and ring directions: 12 + 12 <= float32's 24

Array = NDArray[np.float64]


def _round_bits(values: Array, bits: int) -> Array:
    """Round to ``bits`` significant bits (binary)."""
    mantissa, exponent = np.frexp(values)
    return np.ldexp(np.round(mantissa * 2.0**bits) / 2.0**bits, exponent)


def _prism_points(radius: float, height: float, sides: int) -> Array:
    angle = 2.0 * np.pi * np.arange(sides) / sides
    ring = radius * np.column_stack([np.cos(angle), np.sin(angle)])
    ring[:, 0] -= 0.5 * (ring[:, 0].max() + ring[:, 0].min())  # odd sides: centre the bounding box
    ring[:, 1] -= 0.5 * (ring[:, 1].max() + ring[:, 1].min())
    half = 0.5 * height
    return np.vstack(
        [np.column_stack([ring, np.full(sides, -half)]), np.column_stack([ring, np.full(sides, half)])]
    )


def _revolution_pieces(profile: Array) -> tuple[ConvexPiece, ...]:
    angle = 2.0 * np.pi * np.arange(RING_SIDES) / RING_SIDES
    # Fixed-point directions keep the ring's symmetry (cos and sin round alike).
    ring = np.round(np.column_stack([np.cos(angle), np.sin(angle)]) * 2.0**_RING_BITS) / 2.0**_RING_BITS
    z = profile[:, 0] - 0.5 * (profile[0, 0] + profile[-1, 0])
    radii = _round_bits(profile[:, 1], _RING_BITS)
    pieces = []
    for k in range(len(profile) - 1):
        rings = [
            np.column_stack([radii[j] * ring, np.full(RING_SIDES, z[j])]) for j in (k, k + 1)
        ]  # r * direction is exact in float32, so each side face is a planar trapezoid
        pieces.append(ConvexPiece.from_points(np.vstack(rings)))
    return tuple(pieces)


def _mesh_piece_and_mass(spec: ObjectSpec) -> tuple[ConvexPiece, float, Array, Array]:
    assert spec.mesh_path is not None  # the spec guarantees it for a mesh
    mesh = read_mesh(spec.mesh_path, where=f"{spec.where}: file")
    vertices = np.asarray(mesh.vertices, dtype=float)
    centre = 0.5 * (vertices.max(axis=0) + vertices.min(axis=0))
    vertices = vertices - centre
    faces = np.asarray(mesh.faces, dtype=np.intp)
    volume, centroid, inertia = solid_mass_properties(vertices, faces)
    return ConvexPiece.from_points(vertices), volume, centroid, inertia


@dataclass(frozen=True, eq=False)
class ObjectGeometry:
    """An object's collision solid in its own frame, its mass properties and ray casts.

    The object frame's origin is the centre of the bounding box; z is the axis
    of a cylinder, prism or revolution.

    Attributes:
        spec: the spec it was built from.
        extents_m: full bounding-box extents [m] along x, y, z. (3,)
        max_width_m: largest extent across the axis, ``max(extents_m[:2])`` [m].
        volume_m3: volume of the solid [m^3]. For a mesh, the file's solid
            (not the hull MuJoCo collides with).
        centroid_m: centroid of that solid at uniform density [m]. (3,)
        inertia_com: inertia [kg m^2] of that solid at uniform density with
            mass ``spec.mass_kg``, about its own centroid, in object axes. It
            is used about the centre of mass at ``spec.com_offset`` unchanged
            (no parallel-axis shift): a non-uniform object's tensor is not
            known, and the uniform one is the best guess. (3, 3)
        mujoco_type: ``"mesh"`` or the native geom type (``"cylinder"``, ...).
        size: MJCF ``size`` of a native geom (radius, half-height; half
            extents; semi-axes); empty for meshes.
        pieces: convex mesh pieces (prism, revolution, mesh); empty for a
            native geom.
    """

    spec: ObjectSpec
    extents_m: Array
    max_width_m: float
    volume_m3: float
    centroid_m: Array
    inertia_com: Array
    mujoco_type: str
    size: Array
    pieces: tuple[ConvexPiece, ...]
    _rays: SolidRays = field(repr=False)

    @classmethod
    def from_spec(cls, spec: ObjectSpec) -> ObjectGeometry:
        """Build the geometry of an object spec; a mesh file is read again (and re-checked).

        Args:
            spec: the object, as loaded.

        Returns:
            The geometry, with its mass properties, MJCF and ray casts.

        Raises:
            ConfigError: a convex piece that is flat (no volume at float32 precision).
        """
        if spec.shape in (Shape.SPHERE, Shape.CYLINDER, Shape.BOX, Shape.ELLIPSOID):
            kind, size, extents, volume, unit_inertia = primitive_mass_properties(spec)
            return cls._make(spec, kind, size, (), extents, volume, np.zeros(3), np.diag(unit_inertia))
        try:
            if spec.shape is Shape.MESH:
                piece, volume, centroid, inertia = _mesh_piece_and_mass(spec)
                pieces: tuple[ConvexPiece, ...] = (piece,)
            else:
                if spec.shape is Shape.PRISM:
                    assert spec.radius is not None and spec.height is not None and spec.sides is not None
                    pieces = (ConvexPiece.from_points(_prism_points(spec.radius, spec.height, spec.sides)),)
                else:
                    assert spec.profile is not None
                    pieces = _revolution_pieces(spec.profile)
                volume, centroid, inertia = union_mass_properties([p.vertices_m for p in pieces])
        except QhullError:
            raise ConfigError(
                f"{spec.where}: {spec.size_key}: a convex piece of its {spec.shape.value} is flat "
                f"(no volume at float32 precision); allowed: sizes from {MIN_SIZE_M:g} m"
            ) from None
        vertices = np.vstack([p.vertices_m for p in pieces])
        extents = vertices.max(axis=0) - vertices.min(axis=0)
        return cls._make(spec, "mesh", np.zeros(0), pieces, extents, volume, centroid, inertia / volume)

    @classmethod
    def _make(
        cls,
        spec: ObjectSpec,
        kind: str,
        size: Array,
        pieces: tuple[ConvexPiece, ...],
        extents: Array,
        volume: float,
        centroid: Array,
        unit_inertia: Array,
    ) -> ObjectGeometry:
        return cls(
            spec=spec,
            extents_m=frozen(extents),
            max_width_m=float(max(extents[0], extents[1])),
            volume_m3=float(volume),
            centroid_m=frozen(centroid),
            inertia_com=frozen(spec.mass_kg * 0.5 * (unit_inertia + unit_inertia.T)),
            mujoco_type=kind,
            size=frozen(size),
            pieces=pieces,
            _rays=SolidRays.build(spec.shape, size, pieces),
        )

    @property
    def piece_planes(self) -> Array:
        """Face planes of each convex piece, rows [n, −d] of n · x ≤ d, (pieces, faces, 4).

        Pieces with fewer faces are padded with 0 · x ≤ 1, which bounds nothing.
        """
        k = len(self.pieces)
        return (
            np.ascontiguousarray(self._rays.planes.reshape(-1, k, 4).transpose(1, 0, 2))
            if k
            else np.zeros((0, 0, 4))
        )

    @property
    def piece_boxes(self) -> Array:
        """Bounding boxes of the pieces [m], object frame: low corners then high, (2, pieces, 3)."""
        return self._rays.piece_boxes

    # --- MJCF -------------------------------------------------------------------------

    def mjcf_assets(self, prefix: str) -> str:
        """``<mesh>`` elements for the ``<asset>`` section, named ``{prefix}_mesh_{i}``.

        Vertices are inline; no files.

        Args:
            prefix: the names' prefix.

        Returns:
            The elements; ``""`` for a native geom.
        """
        return object_mjcf.mesh_assets(self.pieces, prefix)

    def mjcf_geoms(self, prefix: str, **attrs: str) -> str:
        """``<geom>`` elements for the object's body, named ``{prefix}_{i}``, object frame.

        The geometry itself sets name, type, size, mesh, pos and quat.

        Args:
            prefix: the names' prefix.
            **attrs: extra XML attributes added to every geom, e.g.
                ``contype="2" condim="4" friction="1 0.005 0.0001"``.

        Returns:
            The elements, one a line.

        Raises:
            ConfigError: an attribute that the geometry sets itself.
        """
        return object_mjcf.geom_elements(self.pieces, self.mujoco_type, self.size, prefix, attrs)

    def mjcf_inertial(self, mass_kg: float | None = None, com_offset: ArrayLike | None = None) -> str:
        """The body's ``<inertial>`` element: mass, centre of mass and `inertia_com`.

        Args:
            mass_kg: mass [kg]; default ``spec.mass_kg``. The tensor is scaled with it.
            com_offset: centre of mass [m], object frame (3,); default ``spec.com_offset``.

        Returns:
            The element.

        Raises:
            ConfigError: a mass that is not a finite number > 0.
        """
        mass = self.spec.mass_kg if mass_kg is None else float(mass_kg)
        if not (np.isfinite(mass) and mass > 0):
            raise ConfigError(f"mjcf_inertial: mass must be > 0 [kg], got {mass!r}")
        com = self.spec.com_offset if com_offset is None else np.asarray(com_offset, dtype=float)
        return object_mjcf.inertial_element(com, mass, self.inertia_com * (mass / self.spec.mass_kg))

    # --- rays ---------------------------------------------------------------------------

    def ray_distance(
        self, origins: ArrayLike, directions: ArrayLike, *, pieces: tuple[int, ...] | None = None
    ) -> Array:
        """Distance along each ray to where it enters the solid, object frame.

        Args:
            origins: ray origins [m], object frame. (n, 3)
            directions: unit ray directions, object frame. (n, 3) A direction
                that is not unit scales the answer: it is the ray parameter t
                of ``origin + t * direction``.

        Returns:
            (n,) [m]: where the ray reaches the solid (t_exit > 0), the
            parameter t_enter at which the line through the ray enters it;
            ``np.inf`` otherwise. For an origin outside, t_enter > 0 is the
            distance to the first hit, the value ``mujoco.mj_ray`` reports.
            For an origin inside (or on the surface), t_enter <= 0: minus the
            distance back along the ray to the surface, where ``mj_ray`` would
            report the exit instead. A union of convex pieces takes the
            smallest t_enter over the pieces the ray reaches, so an origin
            inside one piece gives that piece's entry. Rays that only graze
            the surface (tangent, or lying in a face) may be reported either way.

        ``pieces`` restricts a mesh or a stack of slices to those convex pieces
        (indices into `pieces`), e.g. the ones a fingertip touches; None casts
        against all of them.

        Timing for 32 rays (best of repeats; Intel Xeon, 2 cores, numpy 2.4):
        sphere 9 µs, ellipsoid and box 11 µs, cylinder 16 µs, prism (flat-jar)
        12 µs, revolution of 7 slices (bottle) 33 µs, of 10 slices
        (curvy-bottle) 42 µs. A polytope costs in proportion to rays x pieces
        x faces per piece, so a mesh's cost grows with its hull's face count.
        """
        return self._rays.ray_distance(origins, directions, pieces=pieces)

    def cast_bundle(
        self,
        bundle: RayBundle,
        T_object_frames: ArrayLike,
        *,
        pieces: tuple[int, ...] | None = None,
        max_distance: ArrayLike | None = None,
    ) -> Array:
        """`ray_distance` of the same S rays cast from P frames at once.

        Args:
            bundle: S rays fixed in a frame (a fingertip pad's samples and normals).
            T_object_frames: poses of the P frames in the object frame. (P, 4, 4)
            pieces: as in `ray_distance`.
            max_distance: (P,) [m] or None. Where given, an answer above
                ``max_distance[p]`` for a ray of frame p may be inf instead of its
                value (answers up to it are exact): a piece of a stack whose bounding
                box no ray of any frame reaches within its distance is skipped.

        Returns:
            (P, S) [m]: entry ``[p, s]`` is ``ray_distance`` of ray s of the bundle moved by
            ``T_object_frames[p]``, to round-off. For a polytope, rays and face planes meet
            in two matrix products, ``planes @ T @ [o; 1]`` and ``planes @ T @ [-u; 0]``, for
            all frames at once.
        """
        return self._rays.cast_bundle(bundle, T_object_frames, pieces=pieces, max_distance=max_distance)
