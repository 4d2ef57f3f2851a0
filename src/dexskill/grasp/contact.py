"""Contact models and the `Contact` value.

A contact transmits a few *unit wrenches* to the object; their intensities are
the entries of the vector c of seed 000 eq. 2. The order of the unit wrenches
of one contact is fixed: normal force, tangential force along t1, tangential
force along t2, then (soft finger only) the torsion about the normal.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dexskill.core.config import MAX_MAGNITUDE, as_float
from dexskill.core.errors import ConfigError

_ORTHO_TOL = 1e-6
_MIN_NORM = 1e-12

MAX_MU = 10.0
"""The largest Coulomb coefficient accepted [-]; measured ones stay below about 2."""
MIN_MU = 1e-6
"""The smallest non-zero Coulomb coefficient accepted [-] (MuJoCo's floor is 1e-5).

Below it the friction rows' coefficients fall under the solvers' tolerances
(HiGHS drops matrix entries under 1e-9), and the two methods would read the
cone differently; a contact without friction says ``mu = 0``.
"""
MIN_TORSION_MU_M = 1e-6
"""The smallest torsional coefficient of a soft finger [m]; for none, use a point contact."""
MAX_TORSION_MU_M = 1.0
"""The largest torsional coefficient [m] (an effective patch radius times a friction coefficient)."""


class ContactModel(Enum):
    """How many wrench components a contact transmits (Salisbury's contact types)."""

    FRICTIONLESS = "frictionless"
    """Normal force only (1 wrench)."""
    POINT_FRICTION = "point_friction"
    """Normal and two tangential forces inside a Coulomb cone (3 wrenches)."""
    SOFT_FINGER = "soft_finger"
    """Point friction plus torsion about the normal (4 wrenches)."""

    @property
    def n_wrenches(self) -> int:
        """Number of columns this contact adds to W."""
        return {"frictionless": 1, "point_friction": 3, "soft_finger": 4}[self.value]

    @property
    def has_friction(self) -> bool:
        """Whether the contact transmits tangential force."""
        return self is not ContactModel.FRICTIONLESS


def default_tangent(normal: NDArray[np.float64]) -> NDArray[np.float64]:
    """A unit vector perpendicular to ``normal``, chosen deterministically.

    It is the projection of the world axis least aligned with the normal, so
    it never degenerates.

    Args:
        normal: unit normal, shape (3,).

    Returns:
        The tangent t1, shape (3,).
    """
    axis = np.zeros(3)
    axis[int(np.argmin(np.abs(normal)))] = 1.0
    t1 = axis - normal * float(normal @ axis)
    return t1 / np.linalg.norm(t1)


def check_mu(value: object, where: str) -> float:
    """A Coulomb coefficient: 0, or in [`MIN_MU`, `MAX_MU`].

    Args:
        value: the coefficient as given [-].
        where: the field, named in the message.

    Returns:
        The coefficient as a float.

    Raises:
        ConfigError: naming ``where`` and the allowed values.
    """
    mu = as_float(value, where, minimum=0.0, maximum=MAX_MU)
    if 0.0 < mu < MIN_MU:
        raise ConfigError(f"{where}: must be 0 or in [{MIN_MU:g}, {MAX_MU:g}], got {mu:g}")
    return mu


def _finite_vector(value: ArrayLike, name: str) -> NDArray[np.float64]:
    try:
        vec = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"contact {name}: expected 3 numbers, got {value!r:.60}") from None
    if vec.shape != (3,):
        raise ConfigError(f"contact {name}: expected 3 numbers, got shape {vec.shape}")
    if not np.all(np.isfinite(vec)):
        raise ConfigError(f"contact {name}: must be finite, got {vec.tolist()}")
    return vec


def _unit(value: ArrayLike, name: str) -> NDArray[np.float64]:
    """A direction as a unit vector; any finite magnitude is accepted.

    The vector is divided by its largest entry before the norm is taken, so
    ``[-1e200, 0, 1e200]`` is a direction like any other instead of
    overflowing to an infinite norm (and a zero unit vector).
    """
    vec = _finite_vector(value, name)
    scale = float(np.max(np.abs(vec)))
    scaled = vec / scale if scale > 0 else vec
    norm_scaled = float(np.linalg.norm(scaled))
    if scale * norm_scaled < _MIN_NORM:
        raise ConfigError(f"contact {name}: must be a non-zero vector, got {vec.tolist()}")
    return scaled / norm_scaled


def _frozen(vec: NDArray[np.float64]) -> NDArray[np.float64]:
    vec = np.array(vec, dtype=float)
    vec.flags.writeable = False
    return vec


@dataclass(frozen=True, eq=False)
class Contact:
    """One finger contact on the object, expressed in the object frame.

    Args:
        position: contact point [m], object frame, about the reference point
            (the origin) that the moments of W are taken about. Shape (3,),
            each entry within ±`dexskill.core.config.MAX_MAGNITUDE`.
        normal: inward unit normal, pointing *into* the object (the direction
            a pushing finger's force acts). Any finite non-zero vector;
            normalised on construction (without overflow).
        model: the contact model.
        mu: Coulomb friction coefficient [-], 0 or in [`MIN_MU`, `MAX_MU`];
            ignored when frictionless. With ``mu = 0`` a contact transmits no
            tangential force (a soft finger still its torsion).
        torsion_mu: soft finger only: torsional friction coefficient [m], in
            [`MIN_TORSION_MU_M`, `MAX_TORSION_MU_M`]; the torsion is bounded by
            ``torsion_mu * c_normal`` [N·m] (whatever mu is, zero included).
        tangent: first tangent direction t1 (projected onto the tangent plane);
            default `default_tangent`. t2 is ``normal x t1`` unless ``tangents``
            gives both.
        tangents: both tangent directions (t1, t2), when the sign of t2 matters
            (seed 000's pen uses t1 = +x and t2 = +z on every finger).
        min_normal: smallest normal force f0 [N] (eq. 17), in [0, 1e6].
        max_normal: optional largest normal force [N], in [min_normal, 1e6].
        slip: when the contact slides, the direction of the object's velocity
            relative to the finger at the contact (object frame). Kinetic
            friction then acts on the object opposite to it, on the cone
            boundary (docs/grasp.md, sliding contacts). A finger sliding towards −x
            over the object has slip +x. ``None`` for a sticking contact.
    """

    position: NDArray[np.float64]
    normal: NDArray[np.float64]
    model: ContactModel = ContactModel.POINT_FRICTION
    mu: float = 0.5
    torsion_mu: float = 0.0
    tangent: NDArray[np.float64] | None = None
    tangents: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None
    min_normal: float = 0.0
    max_normal: float | None = None
    slip: NDArray[np.float64] | None = None
    t1: NDArray[np.float64] = field(init=False, repr=False)
    t2: NDArray[np.float64] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        position = _finite_vector(self.position, "position")
        if np.any(np.abs(position) > MAX_MAGNITUDE):
            raise ConfigError(
                f"contact position: |x| must be <= {MAX_MAGNITUDE:g} m per axis, got {position.tolist()}"
            )
        set_(self, "position", _frozen(position))
        normal = _unit(self.normal, "normal")
        set_(self, "normal", _frozen(normal))
        if not isinstance(self.model, ContactModel):
            allowed = ", ".join(m.value for m in ContactModel)
            raise ConfigError(f"contact model: unknown {self.model!r}; allowed: {allowed}")
        set_(self, "mu", check_mu(self.mu, "contact mu"))
        torsion_mu = as_float(
            self.torsion_mu, "contact torsion_mu", minimum=0.0, maximum=MAX_TORSION_MU_M, unit="m"
        )
        if self.model is ContactModel.SOFT_FINGER and torsion_mu < MIN_TORSION_MU_M:
            raise ConfigError(
                f"contact torsion_mu: a soft finger needs a torsional coefficient in "
                f"[{MIN_TORSION_MU_M:g}, {MAX_TORSION_MU_M:g}] m, got {torsion_mu:g}"
            )
        set_(self, "torsion_mu", torsion_mu)
        min_normal = as_float(self.min_normal, "contact min_normal", minimum=0.0, unit="N")
        set_(self, "min_normal", min_normal)
        if self.max_normal is not None:
            max_normal = as_float(self.max_normal, "contact max_normal", minimum=0.0, unit="N")
            if max_normal < min_normal:
                raise ConfigError(
                    f"contact max_normal: must be >= min_normal ({min_normal:g} N), got {max_normal:g}"
                )
            set_(self, "max_normal", max_normal)
        t1, t2 = self._tangent_frame(normal)
        set_(self, "t1", _frozen(t1))
        set_(self, "t2", _frozen(t2))
        if self.slip is not None:
            slip = _unit(self.slip, "slip")
            tangential = slip - normal * float(normal @ slip)
            norm = float(np.linalg.norm(tangential))
            if norm < _MIN_NORM:
                raise ConfigError("contact slip: must have a component in the tangent plane")
            set_(self, "slip", _frozen(tangential / norm))

    def _tangent_frame(self, normal: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        if self.tangents is not None:
            if self.tangent is not None:
                raise ConfigError("contact: give 'tangent' or 'tangents', not both")
            if len(self.tangents) != 2:
                raise ConfigError(
                    f"contact tangents: expected two 3-vectors (t1, t2), got {len(self.tangents)}"
                )
            t1 = _unit(self.tangents[0], "tangents[0]")
            t2 = _unit(self.tangents[1], "tangents[1]")
            dots = (abs(t1 @ normal), abs(t2 @ normal), abs(t1 @ t2))
            if max(dots) > _ORTHO_TOL:
                raise ConfigError("contact tangents: must be orthogonal to each other and to the normal")
            return t1, t2
        if self.tangent is None:
            t1 = default_tangent(normal)
        else:
            raw = _unit(self.tangent, "tangent")
            t1 = raw - normal * float(normal @ raw)
            norm = float(np.linalg.norm(t1))
            if norm < 1e-9:
                raise ConfigError("contact tangent: must not be parallel to the normal")
            t1 = t1 / norm
        return t1, np.cross(normal, t1)

    @property
    def n_wrenches(self) -> int:
        """Number of columns this contact adds to W."""
        return self.model.n_wrenches

    @property
    def sliding(self) -> bool:
        """Whether the contact slides (a slip direction and friction)."""
        return self.slip is not None and self.model.has_friction

    def slip_tangent_coords(self) -> NDArray[np.float64]:
        """The slip direction in (t1, t2) coordinates, shape (2,); zeros if sticking."""
        if self.slip is None:
            return np.zeros(2)
        return np.array([float(self.slip @ self.t1), float(self.slip @ self.t2)])

    def directions(self) -> NDArray[np.float64]:
        """Unit directions (normal, t1, t2) as rows, shape (3, 3), object frame."""
        return np.stack([self.normal, self.t1, self.t2])
