"""WTS-FT frames from simulated contacts: an elastic pad layer over the rigid fingertip.

:class:`TactileSynthesizer` spreads each pad's normal force over its texels as a
Winkler layer does: the gaps from the pad to the object come from ray casts against
the object's collision solid (:meth:`ObjectGeometry.cast_bundle`), and the layer's
indentation is chosen so that the texels carry the force MuJoCo applies to the
sensing area (:func:`winkler_loads`). :class:`PadModel` holds the layer's stiffness,
sampling and noise. The world guide gives the model and its measurements.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import numpy as np

from dexskill.core.errors import ConfigError
from dexskill.devices.tactile import COLUMNS, ROWS, TEXEL_PITCH_M, texel_centres_pad
from dexskill.hands.allegro import pad_surface
from dexskill.sim import kernels
from dexskill.sim.object_geometry import ObjectGeometry
from dexskill.sim.objects import Shape
from dexskill.sim.ray_casting import RayBundle


@dataclass(frozen=True)
class PadModel:
    """Parameters of the pad layer and the sensor's noise.

    ``stiffness_n_per_m3`` is the Winkler modulus k; ``samples_per_texel`` the
    n of the n × n sampling grid in each texel; ``noise_std_n`` the Gaussian
    noise per texel [N] (before quantisation); ``backoff_m`` how far behind
    the pad rays start, so an object that penetrates the pad is still found.

    A texel reads the pressure integrated over its 3.8-mm square; the n × n samples
    are that integral's midpoint rule. Two by two is converged: a 30-mm cylinder
    pressed at 5–9.5 N 0–6 mm across the pad gives texel forces within 0.05 N of
    8 × 8 samples, while the one centre sample (the default, which the shipped
    results were made with) is up to 0.26 N off and lights fewer texels: centred at
    7.5 N its peak texel is 1.44 N instead of 1.29 N, so it loses 0.8 N instead of
    0.25 N to saturation (tests/sim/test_tactile_synthesis.py, docs/rotation.md).
    """

    stiffness_n_per_m3: float = 5.0e7
    samples_per_texel: int = 1
    noise_std_n: float = 0.002
    backoff_m: float = 0.004
    guard_texels: int = 0
    """Rings of texel-sized cells of elastomer around the sensing matrix that carry load but are not
    read: a patch that lies partly beyond the matrix then loses that part instead of crowding it
    onto the outermost texels. 0 (the default) keeps the shipped setups' results; with 1 the hand-
    searched bottle's thumb, its patch 8 mm across, reads nothing (docs/rotation.md)."""

    def __post_init__(self) -> None:
        if not self.stiffness_n_per_m3 > 0:
            raise ConfigError(f"pad stiffness must be > 0 N/m^3, got {self.stiffness_n_per_m3}")
        if not (isinstance(self.samples_per_texel, int) and 1 <= self.samples_per_texel <= 8):
            raise ConfigError(f"samples_per_texel must be an integer in 1…8, got {self.samples_per_texel}")
        if not self.noise_std_n >= 0:
            raise ConfigError(f"noise_std_n must be ≥ 0 N, got {self.noise_std_n}")
        if not self.backoff_m > 0:
            raise ConfigError(f"backoff_m must be > 0 m, got {self.backoff_m}")
        if not (isinstance(self.guard_texels, int) and 0 <= self.guard_texels <= 3):
            raise ConfigError(f"guard_texels must be an integer in 0…3, got {self.guard_texels}")


def _sample_grid(n: int) -> np.ndarray:
    """Sample points in the pad frame (ROWS·COLUMNS·n², 3), texel after texel (row-major)."""
    centres = texel_centres_pad().reshape(-1, 3)
    offsets = (np.arange(n) + 0.5) / n - 0.5
    du, dv = np.meshgrid(offsets, offsets, indexing="ij")
    sub = np.stack([du.ravel(), dv.ravel(), np.zeros(n * n)], axis=1) * TEXEL_PITCH_M
    return (centres[:, None, :] + sub[None, :, :]).reshape(-1, 3)


def _guard_grid(n: int, rings: int) -> np.ndarray:
    """Sample points in the pad frame (cells · n², 3) of ``rings`` rings of texel cells around the matrix."""
    offsets = (np.arange(n) + 0.5) / n - 0.5
    du, dv = np.meshgrid(offsets, offsets, indexing="ij")
    cells = [
        ((col - (COLUMNS - 1) / 2) * TEXEL_PITCH_M, (row - (ROWS - 1) / 2) * TEXEL_PITCH_M)
        for row in range(-rings, ROWS + rings)
        for col in range(-rings, COLUMNS + rings)
        if not (0 <= row < ROWS and 0 <= col < COLUMNS)
    ]
    sub = list(zip(du.ravel(), dv.ravel(), strict=True))
    points = [(x + a * TEXEL_PITCH_M, y + b * TEXEL_PITCH_M, 0.0) for x, y in cells for a, b in sub]
    return np.array(points, dtype=float).reshape(-1, 3)


@cache
def _inv_counts(samples: int) -> np.ndarray:
    """1 / m for m = 1 … ``samples``: the Winkler solution's divisors (shared: never written to;
    writable, since numba types a read-only array apart and would compile the kernels again)."""
    return 1.0 / np.arange(1, samples + 1)


def winkler_loads(gaps_m: np.ndarray, force_n: np.ndarray, k_area_n_per_m: float) -> np.ndarray:
    r"""Sample loads of a Winkler layer carrying ``force_n`` over gaps ``gaps_m``.

    Each sample carries the layer's pressure over its area, with δ per pad such that the
    loads sum to the force:

    .. math::

        \ell_s = kA \max(0, \delta - g_s), \qquad \sum_s \ell_s = F

    Args:
        gaps_m: the gap of each of S samples on P pads [m] (P, S); inf where the object is
            not below the sample.
        force_n: the force each pad carries [N] (P,).
        k_area_n_per_m: the Winkler modulus times a sample's area, kA [N/m].

    Returns:
        The loads [N] (P, S); zeros for a pad with no force or no finite gap.
    """
    gaps = np.asarray(gaps_m, dtype=float)
    force = np.asarray(force_n, dtype=float)
    loads = np.zeros(gaps.shape)
    active = force > 0
    if active.any():
        loads[active] = _winkler(gaps[active], force[active], k_area_n_per_m)
    return loads


def _winkler(gaps_m: np.ndarray, force_n: np.ndarray, k_area_n_per_m: float) -> np.ndarray:
    """`winkler_loads` for pads that all carry a force > 0: (P, S) gaps [m], (P,) forces [N].

    The loads sum to F when F / kA = Σ_s max(0, δ − g_s). Since max(0, x) ≥ x, for the m
    smallest gaps F / kA ≥ m δ − (g_(1) + … + g_(m)), so δ ≤ δ_m = (F / kA + g_(1) + … + g_(m)) / m
    for every m, with equality for the m of the samples actually loaded: δ = min_m δ_m. One
    sort, one cumulative sum and one minimum, with no search for the loaded count. An infinite
    gap makes its δ_m and all after it infinite, so they never win; a pad with no finite gap at
    all gets δ = inf, clipped to a finite huge value so that its loads are 0, not NaN.
    """
    S = gaps_m.shape[1]
    order = gaps_m.copy()
    order.sort(axis=1)
    level = order.cumsum(axis=1)
    level += (force_n / k_area_n_per_m)[:, None]
    level *= _inv_counts(S)
    delta = np.minimum(level.min(axis=1), _HUGE_M)
    loads = np.subtract(delta[:, None], gaps_m)
    np.maximum(loads, 0.0, out=loads)
    loads *= k_area_n_per_m
    return loads


_HUGE_M = 1e300
_GAP_EXPECTED_M = 0.001  # the smallest gap of a loaded pad, at most (it is about 0: the pad touches)


class TactileSynthesizer:
    """Texel forces of several pads pressed against one object.

    Built once per object; :meth:`texel_forces` runs every control step.

    Args:
        geometry: the object's geometry.
        model: the pad layer and the sensor's noise.
    """

    def __init__(self, geometry: ObjectGeometry, model: PadModel = PadModel()) -> None:
        self.geometry = geometry
        self.model = model
        n = model.samples_per_texel
        # The texels' samples first, texel by texel; the unread guard cells' samples after them.
        grid = np.concatenate([_sample_grid(n), _guard_grid(n, model.guard_texels)])
        points_pad, normals_pad = pad_surface(grid)
        # Rays start backoff_m behind the pad surface; the Winkler solution is the same for
        # gaps all shifted by backoff_m (δ shifts with them), so the ray parameters are used as
        # the gaps and the shift is never subtracted.
        self._rays = RayBundle.from_rays(points_pad - model.backoff_m * normals_pad, normals_pad)
        n2 = model.samples_per_texel**2
        self._k_area = model.stiffness_n_per_m3 * (TEXEL_PITCH_M**2 / n2)
        self._per_texel = n2
        self._compiled = _compiled_solid(geometry, points_pad - model.backoff_m * normals_pad, normals_pad)

    def texel_forces(
        self,
        T_world_pads: np.ndarray,
        T_world_object: np.ndarray,
        normal_force_n: np.ndarray,
        *,
        pieces: tuple[int, ...] | None = None,
    ) -> np.ndarray:
        """Texel forces before quantisation and noise.

        Only pads with a positive force cost a ray cast. All loaded pads go through one
        pass: one product moves every pad's sample rays into the object frame and meets them
        with the object's face planes (:meth:`ObjectGeometry.cast_bundle`), and one sort
        solves the Winkler layer of every pad.

        Args:
            T_world_pads: the pad frames (P, 4, 4).
            T_world_object: the object frame (4, 4).
            normal_force_n: the normal force on each pad's sensing area [N] (P,).
            pieces: the object's convex pieces that can be under the pads (see
                :meth:`ObjectGeometry.ray_distance`); None for all.

        Returns:
            The texel forces [N] (P, ROWS, COLUMNS).
        """
        pads = np.asarray(T_world_pads, dtype=float)
        force = np.asarray(normal_force_n, dtype=float)
        P = pads.shape[0]
        out = np.zeros((P, ROWS * COLUMNS))
        active = (force > 0).nonzero()[0]
        if active.size == 0:
            return out.reshape(P, ROWS, COLUMNS)
        T_object_pads = _rigid_inverse(np.asarray(T_world_object, dtype=float)) @ pads[active]
        force = force[active]
        # Only gaps below δ carry load, and δ ≤ min gap + F / kA (see _winkler). Expecting the
        # smallest gap below _GAP_EXPECTED_M, rays are needed only up to that plus F / kA behind
        # the backoff; where a pad's smallest gap turns out larger, the pads are cast again in full.
        reach = self.model.backoff_m + _GAP_EXPECTED_M
        ray_t = self.geometry.cast_bundle(
            self._rays, T_object_pads, pieces=pieces, max_distance=reach + force / self._k_area
        )
        if not ray_t.min(axis=1).max() <= reach:  # (a NaN recasts too)
            ray_t = self.geometry.cast_bundle(self._rays, T_object_pads, pieces=pieces)
        loads = _winkler(ray_t, force, self._k_area)[:, : ROWS * COLUMNS * self._per_texel]
        if self._per_texel == 1:
            out[active] = loads
        else:  # samples are stored texel by texel (see _sample_grid), n² per texel
            out[active] = loads.reshape(active.size, ROWS * COLUMNS, -1).sum(axis=2)
        return out.reshape(P, ROWS, COLUMNS)

    def texel_forces_into(
        self,
        site_xpos: np.ndarray,
        site_xmat: np.ndarray,
        pad_sites: np.ndarray,
        xpos: np.ndarray,
        xmat: np.ndarray,
        body: int,
        normal_force_n: np.ndarray,
        out: np.ndarray,
    ) -> None:
        """:meth:`texel_forces` compiled (:func:`dexskill.sim.kernels.texel_forces`), on MuJoCo's arrays.

        Args:
            site_xpos: MuJoCo's ``data.site_xpos`` (nsite, 3) [m].
            site_xmat: MuJoCo's ``data.site_xmat`` (nsite, 9).
            pad_sites: the pads' site ids (P,).
            xpos: MuJoCo's ``data.xpos`` (nbody, 3) [m].
            xmat: MuJoCo's ``data.xmat`` (nbody, 9).
            body: the object's body id.
            normal_force_n: as in :meth:`texel_forces` (P,) [N].
            out: out, the texel forces [N] (P, ROWS · COLUMNS).
        """
        c = self._compiled
        kernels.texel_forces(
            site_xpos, site_xmat, pad_sites, xpos, xmat, body, normal_force_n,
            c.rays[0], c.rays[1], c.kind, c.size, c.planes, c.n_faces, c.boxes[0], c.boxes[1],
            self._k_area, self.reach_m, self.inv_counts, self._per_texel, out,
        )  # fmt: skip

    @property
    def compiled_solid(self) -> kernels.SolidInputs:
        """The object's solid and the pad's rays for :func:`dexskill.sim.kernels.texel_forces`."""
        return self._compiled

    @property
    def k_area_n_per_m(self) -> float:
        """The Winkler modulus times a sample's area, kA [N/m]."""
        return self._k_area

    @property
    def reach_m(self) -> float:
        """How far rays are cast when the pad is expected in touch: the backoff and 1 mm [m]."""
        return self.model.backoff_m + _GAP_EXPECTED_M

    @property
    def samples_per_texel(self) -> int:
        """n², the samples summed into each texel."""
        return self._per_texel

    @property
    def inv_counts(self) -> np.ndarray:
        """1 / m for m = 1 … S, the Winkler solution's divisors (S rays per pad)."""
        return _inv_counts(self._compiled.rays.shape[1])


_KIND_OF_SHAPE = {
    Shape.SPHERE: kernels.KIND_SPHERE,
    Shape.BOX: kernels.KIND_BOX,
    Shape.CYLINDER: kernels.KIND_CYLINDER,
    Shape.ELLIPSOID: kernels.KIND_ELLIPSOID,
}


def _compiled_solid(
    geometry: ObjectGeometry, origins: np.ndarray, directions: np.ndarray
) -> kernels.SolidInputs:
    """The object's solid and the pad's rays (pad frame, (S, 3) each) as the compiled synthesis takes them.

    Polytope ``planes`` rows are [n, −d] of each piece's faces n · x ≤ d, padded with 0 · x ≤ 1.
    """
    pieces = geometry.pieces
    if pieces:
        planes = geometry.piece_planes
        # A writable copy of the geometry's frozen boxes: numba types a read-only array apart and
        # would compile every kernel a second time for mesh objects.
        boxes = np.array(geometry.piece_boxes, dtype=float)
    else:  # a primitive: the polytope arrays are never read, but numba wants them typed
        planes = np.zeros((1, 1, 4))
        boxes = np.zeros((2, 1, 3))
    return kernels.SolidInputs(
        rays=np.ascontiguousarray(np.stack([origins, directions]), dtype=float),
        kind=kernels.KIND_POLYTOPE if pieces else _KIND_OF_SHAPE[geometry.spec.shape],
        size=np.zeros(3) if pieces else np.array(geometry.size, dtype=float),
        planes=planes,
        n_faces=np.array([len(p.offsets_m) for p in pieces] or [0], dtype=np.int64),
        boxes=np.ascontiguousarray(boxes, dtype=float),
    )


def _rigid_inverse(T: np.ndarray) -> np.ndarray:
    """Inverse (4, 4) of a rigid transform (4, 4): [Rᵀ, −Rᵀ t]."""
    inv = np.zeros((4, 4))
    R_t = T[:3, :3].T
    inv[:3, :3] = R_t
    inv[:3, 3] = R_t @ -T[:3, 3]
    inv[3, 3] = 1.0
    return inv
