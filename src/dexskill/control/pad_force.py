r"""A pad's normal force read through texel saturation: the clipped texels' share from the unclipped ones.

A WTS-FT texel clips at 1.23 N (4095 counts), so the plain sum of a pad whose
patch peaks above that reads a lower bound (docs/rotation.md, "Why the thumb
saturates"). The texels around a clipped patch still read the pressure
field's flanks. :func:`estimate_pad_force` fits the shape of that field to
them and adds, for each clipped texel, what the fit puts there instead of
full scale. It reads the tactile frame alone; with nothing clipped it returns
the plain sum unchanged.

The shape is a truncated elliptic paraboloid,

.. math::

    f(u, v) = \max\big(0,\; c_0 + c_1 u + c_2 v + c_3 u^2 + c_4 v^2\big),
    \qquad c_3, c_4 \le -\kappa_\text{flat},

u across and v along the pad in texel pitches, each texel at its centre's place on
the fingertip's sphere seen along the pad's normal (the crest's tangent plane). It is
what a Winkler layer (K. L. Johnson, *Contact Mechanics*, 1985, §5.8: pressure k(δ − g)) makes of
the near-quadratic gap g between a rounded fingertip and a smooth convex
object, the layer the simulated pad is (``dexskill.sim.tactile_synthesis``).
A real elastomer need not be: a half-space gives Hertz's √(1 − r²/a²), a thin
bonded incompressible layer (1 − r²/a²)²; neither was checked against a real
WTS-FT. On the 4-texel-wide matrix the peak is not always told apart from the
curvature (a ring of texels around a 2 × 2 clipped core has u² + v² alike), so
the curvature is held no lower than a flat object's (:data:`CURVATURE_FLAT_N`):
on a convex object the estimate then lies between the plain sum and the force.
Where the crest lies beyond the matrix no texel bounds the fit from above, and it
is a guess. docs/rotation.md ("Reading through the clip") gives what it reads on
the shipped runs and the random family, and where the controller reads it
(:data:`dexskill.control.touch.ESTIMATED_FINGERS`).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum
from functools import lru_cache

import numpy as np

from dexskill.control import pad_force_kernel
from dexskill.core.errors import ConfigError
from dexskill.devices.tactile import (
    COLUMNS,
    DEFAULT_THRESHOLD_N,
    FULL_SCALE_FORCE_N,
    NEWTONS_PER_COUNT,
    ROWS,
    TEXEL_PITCH_M,
    TactileFrame,
    texel_centres_pad,
)
from dexskill.hands.allegro import PAD_RADIUS_M, pad_surface

CURVATURE_FLAT_N = 0.55
"""The field's least curvature −c₃, −c₄ [N per pitch²]: what a flat object makes on the fingertip, a
property of the pad (its layer's stiffness and the 12-mm sphere it covers) that a real sensor's
calibration would measure by pressing a flat face on it. A convex object only adds curvature, so the
fit holds the curvature at or above this, and leans to it where the texels leave it open.
tests/control/test_pad_force.py measures it on the simulated pad (a box face at 6 N: 0.547)."""

PRIOR_WEIGHT = 0.1
"""The prior's weight against one texel's residual [1]: it decides only where the texels do not."""

MAX_TEXEL_FORCE_N = 3.0 * FULL_SCALE_FORCE_N
"""A clipped texel is credited at most this [N] (3 × full scale, 255 kPa on a texel): beyond it the
fit extrapolates from too far to be believed."""

_ACTIVE_SET_ROUNDS = 6
"""Rounds of the active set at most: each adds the bounds the last fit broke."""

_U, _V = (pad_surface(texel_centres_pad().reshape(-1, 3))[1][:, :2] * (PAD_RADIUS_M / TEXEL_PITCH_M)).T
"""Each texel centre's place on the fingertip seen along the pad's normal, row-major like the counts
(ROWS · COLUMNS,) each, in pitches: the sphere's point projected on the plane tangent at the crest.
The matrix wraps ±73° along the sphere, so towards the tip its texels lie closer in it than in
matrix coordinates; a flat object's field is near a paraboloid in these coordinates, not in those."""
_BASIS = np.ascontiguousarray(np.stack([np.ones(ROWS * COLUMNS), _U, _V, _U * _U, _V * _V], axis=1))
"""The paraboloid's basis at each texel centre (ROWS · COLUMNS, 5)."""
_BASIS.setflags(write=False)
_RIDGE = 1e-6
_CLIP_COUNTS = round(FULL_SCALE_FORCE_N / NEWTONS_PER_COUNT)


class PadForceStatus(Enum):
    """How :func:`estimate_pad_force` arrived at its force."""

    UNCLIPPED = "unclipped"  # no texel at full scale: the plain sum
    FITTED = "fitted"  # clipped texels credited with the fitted field
    BOUND = "bound"  # clipped, no unclipped texel to fit: the plain sum, a lower bound


@dataclass(frozen=True)
class PadForce:
    """A pad's normal force [N] and how it was read.

    ``sum_n`` is the plain sum of the texels above the threshold (seed 001's
    contact force); ``force_n`` the estimate, equal to it unless texels clipped;
    ``clipped`` counts the texels at full scale.
    """

    force_n: float
    sum_n: float
    clipped: int
    status: PadForceStatus


def estimate_texel_force(
    forces_n: np.ndarray,
    *,
    threshold_n: float = DEFAULT_THRESHOLD_N,
    full_scale_n: float = FULL_SCALE_FORCE_N,
) -> PadForce:
    """The pad's normal force from texel forces some of which may sit at full scale.

    The fit is a least-squares fit of the paraboloid to the unclipped texels above
    the threshold, bounded by what the others say: a clipped texel lies at or above
    full scale, a dark one at or below the threshold, and the field is at least as
    curved as a flat object makes it (:data:`CURVATURE_FLAT_N`). The bounds are met
    by an active set (a broken bound joins the fit as an equation), and a weak prior
    towards that least curvature decides what the texels leave open.

    Args:
        forces_n: texel forces [N] (ROWS, COLUMNS), each in 0 … ``full_scale_n``.
        threshold_n: texels at or below it [N] are dark, as in
            :meth:`dexskill.devices.TactileFrame.contact`.
        full_scale_n: a texel's clip [N]; texels at it are clipped.

    Returns:
        The force; ``sum_n`` the plain sum, which it equals when nothing clipped.

    Raises:
        ConfigError: forces of the wrong shape, not finite, negative or above full scale.
    """
    f = np.asarray(forces_n, dtype=float)
    if f.shape != (ROWS, COLUMNS):
        raise ConfigError(f"texel forces must have shape ({ROWS}, {COLUMNS}), got {f.shape}")
    if not np.all(np.isfinite(f)):
        raise ConfigError("texel forces contain NaN or infinite values")
    if f.min() < 0.0 or f.max() > full_scale_n * (1 + 1e-9):
        raise ConfigError(
            f"texel forces must lie in 0…{full_scale_n:g} N (full scale), got {f.min():g}…{f.max():g} N"
        )
    return _estimate(f.ravel(), f.ravel() >= full_scale_n * (1 - 1e-9), threshold_n, full_scale_n)


def estimate_pad_force(frame: TactileFrame) -> PadForce:
    """:func:`estimate_texel_force` of a WTS-FT frame (its clipped texels those at 4095 counts).

    A frame is immutable, so its estimate is computed once however often it is read.

    Args:
        frame: the pad's frame (a corrupt one never gets this far: ``TactileFrame`` refuses it).

    Returns:
        The force.
    """
    return _estimate_frame(frame)


@lru_cache(maxsize=16)
def _estimate_frame(frame: TactileFrame) -> PadForce:
    # Frames hash by identity: a cache of the last few pads' frames, which several readers share.
    clipped = frame.counts.ravel() >= _CLIP_COUNTS
    return _estimate(frame.forces_n.ravel(), clipped, DEFAULT_THRESHOLD_N, FULL_SCALE_FORCE_N)


def _estimate(f: np.ndarray, clipped: np.ndarray, threshold_n: float, full_scale_n: float) -> PadForce:
    """The estimate from flat texel forces f [N] (ROWS · COLUMNS,) and their clipped mask."""
    lit = f > threshold_n
    plain = float((f * lit).sum())  # as TactileFrame.contact sums, to the last bit
    n_clipped = int(clipped.sum())
    if n_clipped == 0:
        return PadForce(plain, plain, 0, PadForceStatus.UNCLIPPED)
    free = lit & ~clipped
    if not free.any():
        return PadForce(plain, plain, n_clipped, PadForceStatus.BOUND)
    coef = np.empty(5)
    pad_force_kernel.fit(
        f, free, clipped, ~lit, _BASIS, threshold_n, full_scale_n,
        CURVATURE_FLAT_N, PRIOR_WEIGHT, _RIDGE, _ACTIVE_SET_ROUNDS, coef,
    )  # fmt: skip
    credited = np.clip(_BASIS[clipped] @ coef, full_scale_n, MAX_TEXEL_FORCE_N)
    force = plain - n_clipped * full_scale_n + float(credited.sum())
    return PadForce(force, plain, n_clipped, PadForceStatus.FITTED)


def _fit(
    f: np.ndarray,
    free: np.ndarray,
    clipped: np.ndarray,
    dark: np.ndarray,
    threshold_n: float,
    full_scale_n: float,
) -> np.ndarray:
    """The paraboloid's coefficients (5,): least squares on the ``free`` texels, within the bounds.

    The numpy reference of :func:`dexskill.control.pad_force_kernel.fit`, which the estimate runs
    (tests/control/test_pad_force.py holds the two together). Normal equations of a
    5-unknown problem, assembled from the texels in the fit (the free ones and the
    bounds met so far) and the prior's two rows.
    """
    w2 = PRIOR_WEIGHT * PRIOR_WEIGHT
    # A whisper on c0…c2 keeps M invertible when the free texels lie in a line.
    prior_M = np.diag([_RIDGE, _RIDGE, _RIDGE, w2, w2])
    prior_r = np.array([0.0, 0.0, 0.0, -w2 * CURVATURE_FLAT_N, -w2 * CURVATURE_FLAT_N])
    at_full = np.zeros_like(clipped)
    at_dark = np.zeros_like(dark)
    flat = np.zeros(2, dtype=bool)  # c3, c4 held at −CURVATURE_FLAT_N (no flatter than a flat object)
    coef = np.zeros(5)
    for _ in range(_ACTIVE_SET_ROUNDS):
        rows = free | at_full | at_dark
        A = _BASIS[rows]
        b = np.where(at_full, full_scale_n, np.where(at_dark, threshold_n, f))[rows]
        M = A.T @ A + prior_M
        r = A.T @ b + prior_r
        for k in np.nonzero(flat)[0]:  # c_(3+k) pinned: its column moves to the right-hand side
            r -= M[:, 3 + k] * -CURVATURE_FLAT_N
            M[3 + k, :] = 0.0
            M[:, 3 + k] = 0.0
            M[3 + k, 3 + k] = 1.0
            r[3 + k] = -CURVATURE_FLAT_N
        coef = np.linalg.solve(M, r)
        pred = _BASIS @ coef
        low = clipped & ~at_full & (pred < full_scale_n)
        high = dark & ~at_dark & (pred > threshold_n)
        convex = ~flat & (coef[3:] > -CURVATURE_FLAT_N)
        if not (low.any() or high.any() or convex.any()):
            break
        at_full |= low
        at_dark |= high
        flat |= convex
    return coef
