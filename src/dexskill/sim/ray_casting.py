"""Ray casts against an object's solid: analytic for MuJoCo's primitives, face planes for convex pieces.

`SolidRays` holds what a cast needs (the primitive's size, or every piece's
face planes and bounding box) and `RayBundle` a fixed set of rays to cast from
many poses of one frame. `ObjectGeometry.ray_distance` and
`ObjectGeometry.cast_bundle` say what the answers mean.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dexskill.sim.convex_piece import ConvexPiece, frozen
from dexskill.sim.objects import Shape

Array = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class SolidRays:
    """The ray-casting data of one solid in its object frame.

    Attributes:
        shape: the object's shape; a primitive is cast analytically.
        size: MJCF ``size`` of a native primitive; empty for pieces.
        n_pieces: number of convex pieces; 0 for a native primitive.
        planes: face planes, rows [n, -d] of n . x <= d, face-major over the
            pieces, each piece padded to the same face count with 0 . x <= 1. (faces * pieces, 4)
        normals_neg: the planes' -n rows. (faces * pieces, 3)
        piece_boxes: bounding boxes of the pieces [m], low corners then high. (2, pieces, 3)
    """

    shape: Shape
    size: Array
    n_pieces: int
    planes: Array = field(repr=False)
    normals_neg: Array = field(repr=False)
    piece_boxes: Array = field(repr=False)
    _plane_cache: dict[tuple[int, ...], tuple[Array, Array, int]] = field(
        default_factory=dict, init=False, repr=False, compare=False
    )
    _frame_plane_cache: dict[tuple[int, bytes], tuple[Array, int]] = field(
        default_factory=dict, init=False, repr=False, compare=False
    )

    @classmethod
    def build(cls, shape: Shape, size: Array, pieces: Sequence[ConvexPiece]) -> SolidRays:
        """The casting data of a native primitive (no ``pieces``) or of convex pieces.

        Args:
            shape: the object's shape.
            size: a primitive's MJCF size [m].
            pieces: the convex pieces; none for a primitive.

        Returns:
            The face planes, padded to one face count, and the pieces' bounding boxes.
        """
        n_faces = max((len(p.offsets_m) for p in pieces), default=0)
        # Pad every piece to the same face count with planes 0 . x <= 1 (no constraint).
        normals = np.zeros((n_faces, len(pieces), 3))
        offsets = np.ones((n_faces, len(pieces)))
        for i, p in enumerate(pieces):
            normals[: len(p.offsets_m), i] = p.normals
            offsets[: len(p.offsets_m), i] = p.offsets_m
        return cls(
            shape=shape,
            size=frozen(size),
            n_pieces=len(pieces),
            planes=frozen(np.column_stack([normals.reshape(-1, 3), -offsets.reshape(-1)])),
            normals_neg=frozen(-normals.reshape(-1, 3)),
            piece_boxes=frozen(
                [[p.vertices_m.min(axis=0) for p in pieces], [p.vertices_m.max(axis=0) for p in pieces]]
            ).reshape(2, len(pieces), 3),
        )

    def ray_distance(
        self, origins: ArrayLike, directions: ArrayLike, *, pieces: tuple[int, ...] | None = None
    ) -> Array:
        """:meth:`ObjectGeometry.ray_distance`: the entry parameter of each ray.

        Args:
            origins: ray origins [m], object frame (n, 3).
            directions: ray directions, object frame (n, 3).
            pieces: the pieces to cast against; None for all.

        Returns:
            (n,) [m]: where each ray enters the solid; inf on a miss.
        """
        o = np.asarray(origins, dtype=float)
        u = np.asarray(directions, dtype=float)
        if o.ndim != 2 or o.shape[1] != 3 or u.shape != o.shape:
            raise ValueError(f"ray_distance: expected two (n, 3) arrays, got {o.shape} and {u.shape}")
        with np.errstate(divide="ignore", invalid="ignore"):
            if self.n_pieces:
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
        """:meth:`ObjectGeometry.cast_bundle`: ``ray_distance`` of ``bundle`` cast from P frames.

        Args:
            bundle: S rays fixed in a frame.
            T_object_frames: the P frames' poses in the object frame (P, 4, 4).
            pieces: the pieces to cast against; None for all.
            max_distance: (P,) [m] or None; answers above it may read inf.

        Returns:
            (P, S) [m]: the entry parameter of each ray from each frame.
        """
        T = np.asarray(T_object_frames, dtype=float)
        if T.ndim != 3 or T.shape[1:] != (4, 4):
            raise ValueError(f"cast_bundle: expected (P, 4, 4) frames, got {T.shape}")
        P, S = len(T), bundle.size
        moved = T @ bundle.homogeneous  # (P, 4, 2S): homogeneous origins, then negated directions
        with np.errstate(divide="ignore", invalid="ignore"):
            if not self.n_pieces:
                o = moved[:, :3, :S].transpose(0, 2, 1).reshape(-1, 3)
                u = -moved[:, :3, S:].transpose(0, 2, 1).reshape(-1, 3)
                return self._ray_primitive(o, u).reshape(P, S)
            planes: Array
            if max_distance is None or self.n_pieces == 1:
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
        box_lo, box_hi = self.piece_boxes
        reached = ((lo <= box_hi) & (hi >= box_lo)).all(axis=2)
        if pieces is not None:
            self._planes_of(pieces)  # checks the indices
            allowed = np.zeros(self.n_pieces, dtype=bool)
            allowed[list(pieces)] = True
            reached &= allowed
        return reached

    def _planes_per_frame(self, reached: Array) -> tuple[Array, int]:
        """Face planes of the pieces each frame reaches, (P, faces * k, 4), and k (cached per pattern).

        Frame p gets the planes of its own reached pieces, face-major as `planes`, padded
        to the largest count k with an empty piece (0 . x <= -1: every ray misses it).
        """
        key = (reached.shape[0], reached.tobytes())
        cached = self._frame_plane_cache.get(key)
        if cached is None:
            n_pieces = self.n_pieces
            k = int(reached.sum(axis=1).max())
            faces = self.planes.reshape(-1, n_pieces, 4)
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
        shape = self.shape
        if shape is Shape.SPHERE:
            return _ray_sphere(o, u, float(self.size[0]))
        if shape is Shape.BOX:
            return _ray_box(o, u, self.size)
        if shape is Shape.CYLINDER:
            return _ray_cylinder(o, u, float(self.size[0]), float(self.size[1]))
        return _ray_ellipsoid(o, u, self.size)

    def _planes_of(self, pieces: tuple[int, ...] | None) -> tuple[Array, Array, int]:
        """The stacked face planes of a subset of the pieces (cached per subset)."""
        k = self.n_pieces
        if pieces is None or len(pieces) >= k:
            return self.planes, self.normals_neg, k
        cached = self._plane_cache.get(pieces)
        if cached is None:
            sel = np.asarray(pieces, dtype=np.intp)
            if sel.size == 0 or sel.min() < 0 or sel.max() >= k:
                raise ValueError(f"ray_distance: pieces must be indices in 0…{k - 1}, got {pieces}")
            planes = np.ascontiguousarray(self.planes.reshape(-1, k, 4)[:, sel].reshape(-1, 4))
            normals = np.ascontiguousarray(self.normals_neg.reshape(-1, k, 3)[:, sel].reshape(-1, 3))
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

    ``s`` (..., faces * pieces, n) is n . o - d for each face (face-major rows, as `SolidRays.planes`)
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
        """A bundle of S rays given in the bundle's frame.

        Args:
            origins: ray origins [m] (S, 3).
            directions: ray directions (S, 3).

        Returns:
            The bundle, its rays as homogeneous columns.
        """
        o = np.asarray(origins, dtype=float)
        u = np.asarray(directions, dtype=float)
        if o.ndim != 2 or o.shape[1] != 3 or u.shape != o.shape:
            raise ValueError(f"RayBundle: expected two (S, 3) arrays, got {o.shape} and {u.shape}")
        h = np.zeros((4, 2 * len(o)))
        h[:3, : len(o)] = o.T
        h[3, : len(o)] = 1.0
        h[:3, len(o) :] = -u.T
        return cls(frozen(h))

    @property
    def size(self) -> int:
        """S, the number of rays."""
        return self.homogeneous.shape[1] // 2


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
