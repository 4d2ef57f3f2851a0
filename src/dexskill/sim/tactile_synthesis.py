"""WTS-FT frames from simulated contacts: an elastic pad layer over the rigid fingertip.

MuJoCo resolves a fingertip–object pair with one or a few contact points
(allegro-hand.md §5.4), so summing contact forces into texels would light one
texel. A real pad is a soft layer: it is pressed over a patch whose size
depends on the load and on the object's curvature. This module models the
layer as a Winkler foundation — pressure k·(δ − g) wherever the object comes
within the indentation δ of the undeformed pad surface — where

- g, the gap from each sample point of the pad to the object's surface along
  the pad's local normal (the fingertip is rounded across, see
  :func:`dexskill.hands.allegro.pad_surface`), comes from ray casting against the object's exact collision
  geometry (:meth:`ObjectGeometry.ray_distance`);
- δ is chosen so that the patch carries exactly the normal force MuJoCo's
  contacts apply to the pad's sensing area.

So the sum of the texels equals the simulated normal force (before
quantisation and saturation), the patch follows the object's shape (a sphere
lights a disc, a cylinder a strip, a flat face the whole pad), and the
barycentre sits where the object touches. Each texel is sampled on an
``n × n`` grid (1 by default: the synthesis runs at the control rate; 2 gives smoother
patches at four times the cost).

Stiffness: k = 2·10⁸ N/m³ is an elastomer of about 0.4 MPa over 2 mm. At 5 N
it gives a patch of about 11 mm on a 30-mm sphere and a 7-mm strip on a
30-mm-radius cylinder.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dexskill.core.errors import ConfigError
from dexskill.devices.tactile import COLUMNS, ROWS, TEXEL_PITCH_M, texel_centres_pad
from dexskill.hands.allegro import pad_surface
from dexskill.sim.object_geometry import ObjectGeometry


@dataclass(frozen=True)
class PadModel:
    """Parameters of the pad layer and the sensor's noise.

    ``stiffness_n_per_m3`` is the Winkler modulus k; ``samples_per_texel`` the
    n of the n × n sampling grid in each texel; ``noise_std_n`` the Gaussian
    noise per texel [N] (before quantisation); ``backoff_m`` how far behind
    the pad rays start, so an object that penetrates the pad is still found.
    """

    stiffness_n_per_m3: float = 5.0e7
    samples_per_texel: int = 1
    noise_std_n: float = 0.002
    backoff_m: float = 0.004

    def __post_init__(self) -> None:
        if not self.stiffness_n_per_m3 > 0:
            raise ConfigError(f"pad stiffness must be > 0 N/m^3, got {self.stiffness_n_per_m3}")
        if not (isinstance(self.samples_per_texel, int) and 1 <= self.samples_per_texel <= 8):
            raise ConfigError(f"samples_per_texel must be an integer in 1…8, got {self.samples_per_texel}")
        if not self.noise_std_n >= 0:
            raise ConfigError(f"noise_std_n must be ≥ 0 N, got {self.noise_std_n}")
        if not self.backoff_m > 0:
            raise ConfigError(f"backoff_m must be > 0 m, got {self.backoff_m}")


def _sample_grid(n: int) -> np.ndarray:
    """Sample points in the pad frame (ROWS·COLUMNS·n², 3), texel after texel (row-major)."""
    centres = texel_centres_pad().reshape(-1, 3)
    offsets = (np.arange(n) + 0.5) / n - 0.5
    du, dv = np.meshgrid(offsets, offsets, indexing="ij")
    sub = np.stack([du.ravel(), dv.ravel(), np.zeros(n * n)], axis=1) * TEXEL_PITCH_M
    return (centres[:, None, :] + sub[None, :, :]).reshape(-1, 3)


def winkler_loads(gaps_m: np.ndarray, force_n: np.ndarray, k_area_n_per_m: float) -> np.ndarray:
    """Sample loads [N] of a Winkler layer carrying ``force_n`` over gaps ``gaps_m``.

    ``gaps_m`` (P, S) is the gap of each of S samples on P pads (inf where
    the object is not below the sample); ``force_n`` (P,) the force each pad
    carries. Load_s = kA·max(0, δ − g_s), with δ per pad such that the loads
    sum to the force. Pads with no force, or with no finite gap, get zeros.
    """
    gaps = np.asarray(gaps_m, dtype=float)
    force = np.asarray(force_n, dtype=float)
    P, S = gaps.shape
    loads = np.zeros((P, S))
    active = (force > 0) & np.isfinite(gaps).any(axis=1)
    if not active.any():
        return loads
    g = gaps[active]
    order = np.sort(g, axis=1)
    finite = np.isfinite(order)
    cums = np.cumsum(np.where(finite, order, 0.0), axis=1)
    m = np.arange(1, S + 1)
    delta_m = (force[active, None] / k_area_n_per_m + cums) / m  # δ if exactly m samples are loaded
    # Valid where δ stays at or below the next gap (the last one has no next: an infinite gap).
    valid = np.empty_like(finite)
    np.less_equal(delta_m[:, :-1], order[:, 1:], out=valid[:, :-1])
    np.less_equal(delta_m[:, -1], np.inf, out=valid[:, -1])
    valid &= finite
    first = np.argmax(valid, axis=1)
    delta = delta_m[np.arange(order.shape[0]), first]
    loads[active] = k_area_n_per_m * np.maximum(delta[:, None] - g, 0.0)
    return loads


class TactileSynthesizer:
    """Texel forces of several pads pressed against one object.

    Built once per object; :meth:`texel_forces` runs every control step.
    """

    def __init__(self, geometry: ObjectGeometry, model: PadModel = PadModel()) -> None:
        self.geometry = geometry
        self.model = model
        self._points_pad, self._normals_pad = pad_surface(_sample_grid(model.samples_per_texel))
        # Normals then points, one row each per sample: both go through the pad rotation in one einsum.
        self._normals_points_pad = np.concatenate([self._normals_pad, self._points_pad])
        n2 = model.samples_per_texel**2
        self._k_area = model.stiffness_n_per_m3 * (TEXEL_PITCH_M**2 / n2)
        self._n_samples = self._points_pad.shape[0]

    def texel_forces(
        self,
        T_world_pads: np.ndarray,
        T_world_object: np.ndarray,
        normal_force_n: np.ndarray,
        *,
        pieces: tuple[int, ...] | None = None,
    ) -> np.ndarray:
        """Texel forces [N], shape (P, ROWS, COLUMNS), before quantisation and noise.

        ``T_world_pads`` (P, 4, 4) are the pad frames, ``T_world_object``
        (4, 4) the object frame, ``normal_force_n`` (P,) the normal force on
        each pad's sensing area. Only pads with a positive force cost a ray
        cast; ``pieces`` limits the cast to the object's convex pieces that
        can be under the pads (see :meth:`ObjectGeometry.ray_distance`).
        """
        pads = np.asarray(T_world_pads, dtype=float)
        force = np.asarray(normal_force_n, dtype=float)
        P = pads.shape[0]
        out = np.zeros((P, ROWS * COLUMNS))
        active = np.flatnonzero(force > 0)
        if active.size == 0:
            return out.reshape(P, ROWS, COLUMNS)
        R_wp = pads[active, :3, :3]
        t_wp = pads[active, :3, 3]
        R_ow = T_world_object[:3, :3].T
        # Samples on the rounded pad and their normals, expressed in the object frame.
        R_op = np.einsum("ab,pbc->pac", R_ow, R_wp)
        t_op = (t_wp - T_world_object[:3, 3]) @ R_ow.T
        S = self._n_samples
        rotated = np.einsum("pab,sb->psa", R_op, self._normals_points_pad)
        dirs = rotated[:, :S]
        origins = rotated[:, S:] + t_op[:, None, :]
        origins -= self.model.backoff_m * dirs
        dist = self.geometry.ray_distance(origins.reshape(-1, 3), dirs.reshape(-1, 3), pieces=pieces)
        gaps = dist.reshape(active.size, S) - self.model.backoff_m
        loads = winkler_loads(gaps, force[active], self._k_area)
        # Samples are stored texel by texel (see _sample_grid), n² per texel.
        out[active] = loads.reshape(active.size, ROWS * COLUMNS, -1).sum(axis=2)
        return out.reshape(P, ROWS, COLUMNS)
