"""The solid an object spec describes, as MuJoCo collides with it.

`ObjectGeometry.from_spec` chooses the MuJoCo geoms, computes the mass
properties and casts rays against exactly that solid:

- cylinder, box, sphere, ellipsoid: one native MuJoCo geom; rays are analytic.
- prism: one convex mesh, a regular polygon of ``sides`` vertices at the
  circumradius (one vertex on +x), extruded along z.
- revolution: one convex mesh per profile segment, a frustum whose rings are
  regular `RING_SIDES`-gons with a vertex on +x. MuJoCo takes the convex hull of
  every mesh, so each slice must be convex; a frustum is, and the stack keeps
  a profile that is not convex along z (a waist).
- mesh: the convex hull of the file's mesh. MuJoCo collides with hulls anyway;
  concavities are bridged.

Every convex piece is stored as MuJoCo stores it: float32 vertices about the
piece's volume centroid (MuJoCo moves a mesh to its centroid and keeps float32
vertices). The ray planes are built from those very vertices, so `ray_distance`
agrees with ``mujoco.mj_ray`` to round-off (~1e-15 m) instead of float32's
~1e-8 m. For the faces of a slice to stay exactly planar in float32,
revolution radii and ring directions are rounded to 12 significant bits (at
most 2^-13 relative, about 4 µm on a 35 mm radius); their products are then
exact in float32. MuJoCo also turns a mesh to its principal axes; for the
symmetric prism and slices that is at most an exact axis permutation, but for
a mesh file with oblique principal axes the vertices are rotated before they
are rounded, and the agreement is then ~1e-8 m.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from xml.sax.saxutils import quoteattr

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import ConvexHull, QhullError

from dexskill.core.errors import ConfigError
from dexskill.sim.objects import MIN_SIZE_M, ObjectSpec, Shape, read_mesh

RING_SIDES = 32
"""Vertices of each ring of a revolution slice."""

_RING_BITS = 12  # significant bits of revolution radii and ring directions: 12 + 12 <= float32's 24
_PLANE_DEDUP = 1e-12  # planes closer than this (unit normal and offset [m]) are the same face
_RESERVED_ATTRS = frozenset({"name", "type", "size", "mesh", "pos", "quat"})

Array = NDArray[np.float64]


def _frozen(values: ArrayLike) -> Array:
    array = np.array(values, dtype=float)
    array.flags.writeable = False
    return array


def _fmt(values: ArrayLike) -> str:
    """Numbers for MJCF, each written so that it reads back to the same double."""
    return " ".join(repr(float(v)) for v in np.asarray(values, dtype=float).ravel())


def _float32(values: Array) -> Array:
    return values.astype(np.float32).astype(np.float64)


def _round_bits(values: Array, bits: int) -> Array:
    """Round to ``bits`` significant bits (binary)."""
    mantissa, exponent = np.frexp(values)
    return np.ldexp(np.round(mantissa * 2.0**bits) / 2.0**bits, exponent)


def _hull_mass_properties(points: Array) -> tuple[float, Array, Array]:
    """Volume [m^3], centroid [m] (3,) and inertia about it per unit density [m^5] (3, 3)."""
    hull = ConvexHull(points)
    return _solid_mass_properties(
        points, _outward(points, hull.simplices.astype(np.intp), hull.equations[:, :3])
    )


def _outward(points: Array, faces: NDArray[np.intp], normals: Array) -> NDArray[np.intp]:
    """Reorder each triangle so that its winding gives the outward normal."""
    a, b, c = points[faces[:, 0]], points[faces[:, 1]], points[faces[:, 2]]
    flip = np.einsum("ij,ij->i", np.cross(b - a, c - a), normals) < 0
    faces = faces.copy()
    faces[flip] = faces[flip][:, ::-1]
    return faces


def _solid_mass_properties(points: Array, faces: NDArray[np.intp]) -> tuple[float, Array, Array]:
    """Mass properties of a closed, outward-wound triangle mesh of uniform unit density.

    Sums signed tetrahedra from a reference point; the second moment of a
    tetrahedron (0, a, b, c) is V/20 (a aᵀ + b bᵀ + c cᵀ + s sᵀ), s = a + b + c.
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
        """The convex hull of ``points_m`` [m] (object frame, (k, 3)), stored as MuJoCo stores it."""
        points = np.asarray(points_m, dtype=float)
        points = points[ConvexHull(points).vertices]
        _, centre, _ = _hull_mass_properties(points)
        local = _float32(points - centre)
        # What MuJoCo's compiler does with the mesh: move it to its centroid (here ~1e-10 m
        # away, from the rounding above), store float32 vertices and move the geom instead.
        _, shift, _ = _hull_mass_properties(local)
        vertices = _float32(local - shift) + (centre + shift)
        hull = ConvexHull(vertices)
        faces = _outward(vertices, hull.simplices.astype(np.intp), hull.equations[:, :3])
        a, b, c = (vertices[faces[:, k]] for k in range(3))
        normals = np.cross(b - a, c - a)
        normals /= np.linalg.norm(normals, axis=1, keepdims=True)
        planes = np.column_stack([normals, np.einsum("ij,ij->i", normals, a)])
        _, keep = np.unique(np.round(planes / _PLANE_DEDUP), axis=0, return_index=True)
        planes = planes[np.sort(keep)]
        return cls(
            local_m=_frozen(local),
            pos_m=_frozen(centre),
            vertices_m=_frozen(vertices),
            normals=_frozen(planes[:, :3]),
            offsets_m=_frozen(planes[:, 3]),
        )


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
    volume, centroid, inertia = _solid_mass_properties(vertices, faces)
    return ConvexPiece.from_points(vertices), volume, centroid, inertia


def _primitive_mass(spec: ObjectSpec) -> tuple[str, Array, Array, float, Array]:
    """MuJoCo type, MJCF size, full extents [m], volume [m^3], inertia per unit mass [m^2]."""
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
    _ray_planes: Array = field(repr=False)  # rows [n, -d], (faces * pieces, 4), face-major
    _ray_normals_neg: Array = field(repr=False)  # rows -n, (faces * pieces, 3)
    _piece_boxes: Array = field(repr=False)  # bounding boxes of the pieces, rows lo then hi, (2, pieces, 3)
    _plane_cache: dict[tuple[int, ...], tuple[Array, Array, int]] = field(
        default_factory=dict, init=False, repr=False, compare=False
    )
    _frame_plane_cache: dict[tuple[int, bytes], tuple[Array, int]] = field(
        default_factory=dict, init=False, repr=False, compare=False
    )

    @classmethod
    def from_spec(cls, spec: ObjectSpec) -> ObjectGeometry:
        """Build the geometry; a mesh file is read again (and re-checked)."""
        if spec.shape in (Shape.SPHERE, Shape.CYLINDER, Shape.BOX, Shape.ELLIPSOID):
            kind, size, extents, volume, unit_inertia = _primitive_mass(spec)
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
                volume, centroid, inertia = _union_mass(pieces)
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
        n_faces = max((len(p.offsets_m) for p in pieces), default=0)
        # Pad every piece to the same face count with planes 0 . x <= 1 (no constraint).
        normals = np.zeros((n_faces, len(pieces), 3))
        offsets = np.ones((n_faces, len(pieces)))
        for i, p in enumerate(pieces):
            normals[: len(p.offsets_m), i] = p.normals
            offsets[: len(p.offsets_m), i] = p.offsets_m
        return cls(
            spec=spec,
            extents_m=_frozen(extents),
            max_width_m=float(max(extents[0], extents[1])),
            volume_m3=float(volume),
            centroid_m=_frozen(centroid),
            inertia_com=_frozen(spec.mass_kg * 0.5 * (unit_inertia + unit_inertia.T)),
            mujoco_type=kind,
            size=_frozen(size),
            pieces=pieces,
            _ray_planes=_frozen(np.column_stack([normals.reshape(-1, 3), -offsets.reshape(-1)])),
            _ray_normals_neg=_frozen(-normals.reshape(-1, 3)),
            _piece_boxes=_frozen(
                [[p.vertices_m.min(axis=0) for p in pieces], [p.vertices_m.max(axis=0) for p in pieces]]
            ).reshape(2, len(pieces), 3),
        )

    @property
    def piece_planes(self) -> Array:
        """Face planes of each convex piece, rows [n, −d] of n · x ≤ d, (pieces, faces, 4).

        Pieces with fewer faces are padded with 0 · x ≤ 1, which bounds nothing.
        """
        k = len(self.pieces)
        return (
            np.ascontiguousarray(self._ray_planes.reshape(-1, k, 4).transpose(1, 0, 2))
            if k
            else np.zeros((0, 0, 4))
        )

    @property
    def piece_boxes(self) -> Array:
        """Bounding boxes of the pieces [m], object frame: low corners then high, (2, pieces, 3)."""
        return self._piece_boxes

    # --- MJCF -------------------------------------------------------------------------

    def mjcf_assets(self, prefix: str) -> str:
        """``<mesh>`` elements for the ``<asset>`` section, named ``{prefix}_mesh_{i}``.

        Vertices are inline; no files. ``""`` for a native geom.
        """
        return "\n".join(
            f'<mesh name="{prefix}_mesh_{i}" vertex="{_fmt(p.local_m)}"/>' for i, p in enumerate(self.pieces)
        )

    def mjcf_geoms(self, prefix: str, **attrs: str) -> str:
        """``<geom>`` elements for the object's body, named ``{prefix}_{i}``, object frame.

        ``attrs`` are extra XML attributes added to every geom, e.g.
        ``contype="2" condim="4" friction="1 0.005 0.0001"``. The geometry
        itself sets name, type, size, mesh, pos and quat.

        Raises:
            ConfigError: an attribute that the geometry sets itself.
        """
        clash = sorted(_RESERVED_ATTRS & set(attrs))
        if clash:
            raise ConfigError(f"mjcf_geoms: attribute '{clash[0]}' is set by the geometry")
        extra = "".join(f" {key}={quoteattr(value)}" for key, value in attrs.items())
        if not self.pieces:
            return f'<geom name="{prefix}_0" type="{self.mujoco_type}" size="{_fmt(self.size)}"{extra}/>'
        return "\n".join(
            f'<geom name="{prefix}_{i}" type="mesh" mesh="{prefix}_mesh_{i}" pos="{_fmt(p.pos_m)}"{extra}/>'
            for i, p in enumerate(self.pieces)
        )

    def mjcf_inertial(self, mass_kg: float | None = None, com_offset: ArrayLike | None = None) -> str:
        """The body's ``<inertial>`` element: mass, centre of mass and `inertia_com`.

        Args:
            mass_kg: mass [kg]; default ``spec.mass_kg``. The tensor is scaled with it.
            com_offset: centre of mass [m], object frame; default ``spec.com_offset``.
        """
        mass = self.spec.mass_kg if mass_kg is None else float(mass_kg)
        if not (np.isfinite(mass) and mass > 0):
            raise ConfigError(f"mjcf_inertial: mass must be > 0 [kg], got {mass!r}")
        com = self.spec.com_offset if com_offset is None else np.asarray(com_offset, dtype=float)
        i = self.inertia_com * (mass / self.spec.mass_kg)
        full = [i[0, 0], i[1, 1], i[2, 2], i[0, 1], i[0, 2], i[1, 2]]
        return f'<inertial pos="{_fmt(com)}" mass="{mass!r}" fullinertia="{_fmt(full)}"/>'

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
        o = np.asarray(origins, dtype=float)
        u = np.asarray(directions, dtype=float)
        if o.ndim != 2 or o.shape[1] != 3 or u.shape != o.shape:
            raise ValueError(f"ray_distance: expected two (n, 3) arrays, got {o.shape} and {u.shape}")
        with np.errstate(divide="ignore", invalid="ignore"):
            if self.pieces:
                return self._ray_pieces(o, u, pieces)
            return self._ray_primitive(o, u)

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
        T = np.asarray(T_object_frames, dtype=float)
        if T.ndim != 3 or T.shape[1:] != (4, 4):
            raise ValueError(f"cast_bundle: expected (P, 4, 4) frames, got {T.shape}")
        P, S = len(T), bundle.size
        moved = T @ bundle.homogeneous  # (P, 4, 2S): homogeneous origins, then negated directions
        with np.errstate(divide="ignore", invalid="ignore"):
            if not self.pieces:
                o = moved[:, :3, :S].transpose(0, 2, 1).reshape(-1, 3)
                u = -moved[:, :3, S:].transpose(0, 2, 1).reshape(-1, 3)
                return self._ray_primitive(o, u).reshape(P, S)
            planes: Array
            if max_distance is None or len(self.pieces) == 1:
                planes, _, k = self._planes_of(pieces)  # (faces * k, 4), the same for every frame
            else:
                reach = np.asarray(max_distance, dtype=float)
                if reach.shape != (P,):
                    reach = np.full(P, float(reach))  # one distance for every frame
                planes, k = self._planes_per_frame(self._pieces_reached(moved, reach, pieces))
                if k == 0:
                    return np.full((P, S), np.inf)
            # (P, faces * k, S): n . o - d, and -n . u; two products, so that both are contiguous.
            return _polytope_entry(planes @ moved[:, :, :S], planes @ moved[:, :, S:], k)

    def _pieces_reached(self, moved: Array, reach: Array, pieces: tuple[int, ...] | None) -> Array:
        """Which pieces (of ``pieces``, or all) each frame's ray segments may reach, (P, pieces) bool.

        ``moved`` (P, 4, 2S) as in `cast_bundle`. Segment s of frame p runs from its origin
        ``reach[p]`` along the ray, so it lies in the box of its two ends; a piece whose bounding
        box misses the box of all of a frame's segments is entered by none of them within reach
        (and an origin inside a piece is inside its box).
        """
        S = moved.shape[2] // 2
        origins = moved[:, :3, :S]
        ends = origins - moved[:, :3, S:] * reach[:, None, None]
        lo = np.minimum(origins, ends).min(axis=2)[:, None]  # (P, 1, 3)
        hi = np.maximum(origins, ends).max(axis=2)[:, None]
        box_lo, box_hi = self._piece_boxes
        reached = ((lo <= box_hi) & (hi >= box_lo)).all(axis=2)
        if pieces is not None:
            self._planes_of(pieces)  # checks the indices
            allowed = np.zeros(len(self.pieces), dtype=bool)
            allowed[list(pieces)] = True
            reached &= allowed
        return reached

    def _planes_per_frame(self, reached: Array) -> tuple[Array, int]:
        """Face planes of the pieces each frame reaches, (P, faces * k, 4), and k (cached per pattern).

        Frame p gets the planes of its own reached pieces, face-major as `_ray_planes`, padded
        to the largest count k with an empty piece (0 . x <= -1: every ray misses it).
        """
        key = (reached.shape[0], reached.tobytes())
        cached = self._frame_plane_cache.get(key)
        if cached is None:
            n_pieces = len(self.pieces)
            k = int(reached.sum(axis=1).max())
            faces = self._ray_planes.reshape(-1, n_pieces, 4)
            empty = np.broadcast_to([0.0, 0.0, 0.0, 1.0], (len(faces), 1, 4))
            planes = np.concatenate([faces, empty], axis=1)  # (faces, pieces + 1, 4)
            index = np.full((reached.shape[0], k), n_pieces)
            for p, row in enumerate(reached):
                chosen = np.flatnonzero(row)
                index[p, : len(chosen)] = chosen
            per_frame = np.ascontiguousarray(
                planes[:, index].transpose(1, 0, 2, 3).reshape(len(index), -1, 4)
            )
            if len(self._frame_plane_cache) >= 1024:  # patterns are few; bound the cache all the same
                self._frame_plane_cache.clear()
            cached = (per_frame, k)
            self._frame_plane_cache[key] = cached
        return cached

    def _ray_primitive(self, o: Array, u: Array) -> Array:
        shape = self.spec.shape
        if shape is Shape.SPHERE:
            return _ray_sphere(o, u, float(self.size[0]))
        if shape is Shape.BOX:
            return _ray_box(o, u, self.size)
        if shape is Shape.CYLINDER:
            return _ray_cylinder(o, u, float(self.size[0]), float(self.size[1]))
        return _ray_ellipsoid(o, u, self.size)

    def _planes_of(self, pieces: tuple[int, ...] | None) -> tuple[Array, Array, int]:
        """The stacked face planes of a subset of the pieces (cached per subset)."""
        k = len(self.pieces)
        if pieces is None or len(pieces) >= k:
            return self._ray_planes, self._ray_normals_neg, k
        cached = self._plane_cache.get(pieces)
        if cached is None:
            sel = np.asarray(pieces, dtype=np.intp)
            if sel.size == 0 or sel.min() < 0 or sel.max() >= k:
                raise ValueError(f"ray_distance: pieces must be indices in 0…{k - 1}, got {pieces}")
            planes = np.ascontiguousarray(self._ray_planes.reshape(-1, k, 4)[:, sel].reshape(-1, 4))
            normals = np.ascontiguousarray(self._ray_normals_neg.reshape(-1, k, 3)[:, sel].reshape(-1, 3))
            cached = (planes, normals, len(sel))
            self._plane_cache[pieces] = cached
        return cached

    def _ray_pieces(self, o: Array, u: Array, pieces: tuple[int, ...] | None = None) -> Array:
        n = len(o)
        o_h = np.empty((4, n))  # homogeneous origins, so that one product gives n . o - d
        o_h[:3] = o.T
        o_h[3] = 1.0
        planes, normals_neg, k = self._planes_of(pieces)
        return _polytope_entry(planes @ o_h, normals_neg @ np.ascontiguousarray(u.T), k)


def _polytope_entry(s: Array, den_neg: Array, k: int) -> Array:
    """Entry parameter of n rays into k convex pieces from their face terms; overwrites both inputs.

    ``s`` (..., faces * pieces, n) is n . o - d for each face (face-major rows, as `_ray_planes`)
    and ray, ``den_neg`` (the same shape) is -n . u. Returns (..., n): the smallest entry over
    the pieces a ray reaches, inf where it reaches none.

    Face n . x <= d along x = o + t u: an entering face (n . u < 0) bounds t >= s / den_neg, an
    exiting one (n . u > 0) t <= s / den_neg. With q = s / den_neg and bound = +inf (entering)
    or -inf (exiting), by den_neg's sign bit: entry bound min(q, bound), q or -inf; exit bound
    max(q, bound), +inf or q. A face parallel to the ray (den_neg = +-0) gets q = +-inf, which
    is right for either sign of zero: no bound when the origin is inside the face's half-space,
    a miss when outside. 0 / 0 (the ray lies in the face's plane) is NaN, which fmax / fmin
    skip: no bound. np.where would be slower here than these element-wise ufuncs.
    """
    *lead, _, n = s.shape
    np.divide(s, den_neg, out=s)
    bound = np.copysign(np.inf, den_neg, out=den_neg)
    blocks = (*lead, -1, k * n)  # (..., faces, pieces * n)
    t_in = np.fmax.reduce(np.minimum(s, bound).reshape(blocks), axis=-2)
    t_out = np.fmin.reduce(np.maximum(s, bound, out=s).reshape(blocks), axis=-2)
    t_in = _interval_hit(t_in, t_out)
    if k == 1:
        return t_in
    return t_in.reshape(*lead, k, n).min(axis=-2)


@dataclass(frozen=True, eq=False)
class RayBundle:
    """S rays fixed in a frame, ready to be cast from many poses of that frame (`cast_bundle`).

    Attributes:
        homogeneous: ``[[o_1 … o_S, -u_1 … -u_S], [1 … 1, 0 … 0]]``, origins [m] and negated
            directions as homogeneous columns. (4, 2S)
    """

    homogeneous: Array

    @classmethod
    def from_rays(cls, origins: ArrayLike, directions: ArrayLike) -> RayBundle:
        """From ray origins [m] (S, 3) and directions (S, 3) in the bundle's frame."""
        o = np.asarray(origins, dtype=float)
        u = np.asarray(directions, dtype=float)
        if o.ndim != 2 or o.shape[1] != 3 or u.shape != o.shape:
            raise ValueError(f"RayBundle: expected two (S, 3) arrays, got {o.shape} and {u.shape}")
        h = np.zeros((4, 2 * len(o)))
        h[:3, : len(o)] = o.T
        h[3, : len(o)] = 1.0
        h[:3, len(o) :] = -u.T
        return cls(_frozen(h))

    @property
    def size(self) -> int:
        """S, the number of rays."""
        return self.homogeneous.shape[1] // 2


def _union_mass(pieces: tuple[ConvexPiece, ...]) -> tuple[float, Array, Array]:
    """Mass properties of non-overlapping pieces: volume, centroid, inertia per unit density."""
    props = [_hull_mass_properties(p.vertices_m) for p in pieces]
    volume = float(np.sum([v for v, _, _ in props]))
    centroid = np.sum([v * c for v, c, _ in props], axis=0) / volume
    inertia = np.zeros((3, 3))
    for v, c, i in props:
        d = c - centroid
        inertia += i + v * (d @ d * np.eye(3) - np.outer(d, d))
    return volume, centroid, inertia


def _interval_hit(t_in: Array, t_out: Array) -> Array:
    """t_in where the closed interval [t_in, t_out] is non-empty and reaches t > 0, else inf."""
    return np.where((t_in <= t_out) & (t_out > 0), t_in, np.inf)


def _ray_sphere(o: Array, u: Array, radius: float) -> Array:
    a = np.vecdot(u, u)
    b = np.vecdot(o, u)
    root = np.sqrt(b * b - a * (np.vecdot(o, o) - radius * radius))  # NaN: the line misses
    return np.where((root - b) / a > 0, (-b - root) / a, np.inf)


def _ray_ellipsoid(o: Array, u: Array, semi_axes: Array) -> Array:
    # In coordinates scaled by the semi-axes the ellipsoid is the unit sphere.
    return _ray_sphere(o / semi_axes, u / semi_axes, 1.0)


def _ray_box(o: Array, u: Array, half: Array) -> Array:
    o_t, inv = o.T, 1.0 / u.T  # +-inf for an axis-parallel ray: its slab is all of t or none
    t1 = (-half[:, None] - o_t) * inv
    t2 = (half[:, None] - o_t) * inv
    lo, hi = np.minimum(t1, t2), np.maximum(t1, t2)
    return _interval_hit(
        np.maximum(np.maximum(lo[0], lo[1]), lo[2]), np.minimum(np.minimum(hi[0], hi[1]), hi[2])
    )


def _ray_cylinder(o: Array, u: Array, radius: float, half_height: float) -> Array:
    o_xy, u_xy = o[:, :2], u[:, :2]
    # A ray along the axis has a = 0; the tiny term turns its side interval into
    # (-huge, +huge) inside the radius and NaN (a miss) outside, and changes no other a.
    a = np.vecdot(u_xy, u_xy) + 1e-300
    b = np.vecdot(o_xy, u_xy)
    root = np.sqrt(b * b - a * (np.vecdot(o_xy, o_xy) - radius * radius))
    inv = 1.0 / u[:, 2]
    z1 = (-half_height - o[:, 2]) * inv
    z2 = (half_height - o[:, 2]) * inv
    return _interval_hit(
        np.maximum((-b - root) / a, np.minimum(z1, z2)), np.minimum((root - b) / a, np.maximum(z1, z2))
    )
