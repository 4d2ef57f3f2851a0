"""Per-contact friction and force limits, separated from the geometry in W.

A time-varying grasp changes W every sample but its limits rarely; keeping
them apart lets one solver instance be updated instead of rebuilt.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from dexskill.core.config import MAX_MAGNITUDE
from dexskill.core.errors import ConfigError
from dexskill.grasp.contact import (
    MAX_MU,
    MAX_TORSION_MU_M,
    MIN_MU,
    MIN_TORSION_MU_M,
    Contact,
    ContactModel,
)
from dexskill.grasp.wrench import column_slices


def torsion_only(model: ContactModel, mu: float) -> bool:
    """A soft finger with ``mu = 0``: its cone is the segment ``c_t = 0``, ``|tau| <= torsion_mu c_n``.

    Written as an elliptic second-order cone scaled by mu (`friction_margin`),
    that segment would lose its torsion bound; every form writes it as rows.

    Args:
        model: the contact model.
        mu: its Coulomb coefficient [-].

    Returns:
        True for a soft finger without Coulomb friction.
    """
    return model is ContactModel.SOFT_FINGER and mu == 0.0


@dataclass(frozen=True, eq=False)
class ContactLimits:
    """What constrains the intensities of each of m contacts.

    Attributes:
        models: contact model of each contact.
        mu: Coulomb coefficients [-], each 0 or in [`MIN_MU`, `MAX_MU`], shape (m,).
        torsion_mu: torsional coefficients [m], shape (m,) (soft fingers only).
        min_normal: f0 [N], shape (m,).
        max_normal: upper normal bound [N], ``inf`` where none, shape (m,).
        slip: slip direction in (t1, t2) coordinates, shape (m, 2); zero rows
            for sticking contacts.
        sliding: whether each contact slides, shape (m,).
    """

    models: tuple[ContactModel, ...]
    mu: NDArray[np.float64]
    torsion_mu: NDArray[np.float64]
    min_normal: NDArray[np.float64]
    max_normal: NDArray[np.float64]
    slip: NDArray[np.float64]
    sliding: NDArray[np.bool_]

    def __post_init__(self) -> None:
        models = tuple(self.models)
        if not all(isinstance(m, ContactModel) for m in models):
            allowed = ", ".join(m.value for m in ContactModel)
            raise ConfigError(f"limits.models: expected ContactModel values ({allowed})")
        m = len(models)
        set_ = object.__setattr__
        set_(self, "models", models)
        for name, shape in (
            ("mu", (m,)),
            ("torsion_mu", (m,)),
            ("min_normal", (m,)),
            ("max_normal", (m,)),
            ("slip", (m, 2)),
        ):
            value = np.array(getattr(self, name), dtype=float)
            if value.shape != shape:
                raise ConfigError(f"limits.{name}: expected shape {shape}, got {value.shape}")
            value.flags.writeable = False
            set_(self, name, value)
        sliding = np.array(self.sliding, dtype=bool)
        if sliding.shape != (m,):
            raise ConfigError(f"limits.sliding: expected shape {(m,)}, got {sliding.shape}")
        sliding.flags.writeable = False
        set_(self, "sliding", sliding)
        soft = np.array([model is ContactModel.SOFT_FINGER for model in models], dtype=bool)
        # Negated comparisons so that NaN fails them too.
        checks = (
            (
                "mu",
                ~((self.mu == 0) | ((self.mu >= MIN_MU) & (self.mu <= MAX_MU))),
                f"0 or in [{MIN_MU:g}, {MAX_MU:g}]",
            ),
            (
                "torsion_mu",
                ~(
                    (self.torsion_mu >= np.where(soft, MIN_TORSION_MU_M, 0.0))
                    & (self.torsion_mu <= MAX_TORSION_MU_M)
                ),
                f"in [{MIN_TORSION_MU_M:g}, {MAX_TORSION_MU_M:g}] m for a soft finger, [0, "
                f"{MAX_TORSION_MU_M:g}] m otherwise",
            ),
            (
                "min_normal",
                ~((self.min_normal >= 0) & (self.min_normal <= MAX_MAGNITUDE)),
                f"in [0, {MAX_MAGNITUDE:g}] N",
            ),
            (
                "max_normal",
                ~(
                    (self.max_normal >= self.min_normal)
                    & ((self.max_normal <= MAX_MAGNITUDE) | (self.max_normal == np.inf))
                ),
                f"in [min_normal, {MAX_MAGNITUDE:g}] N, or inf for none",
            ),
            (
                "slip",
                ~np.all(np.abs(self.slip) <= 1.0 + 1e-9, axis=1),
                "a unit vector or zero, (t1, t2) coordinates",
            ),
        )
        for name, bad, allowed in checks:
            if np.any(bad):
                j = int(np.argmax(bad))
                got = getattr(self, name)[j]
                raise ConfigError(f"limits.{name}[{j}]: must be {allowed}, got {np.asarray(got).tolist()}")

    @classmethod
    def from_contacts(cls, contacts: Sequence[Contact]) -> ContactLimits:
        """The limits that a list of contacts sets.

        Args:
            contacts: the contacts.

        Returns:
            Their models, friction coefficients, normal bounds and slip.
        """
        return cls(
            models=tuple(c.model for c in contacts),
            mu=np.array([c.mu for c in contacts], dtype=float),
            torsion_mu=np.array([c.torsion_mu for c in contacts], dtype=float),
            min_normal=np.array([c.min_normal for c in contacts], dtype=float),
            max_normal=np.array(
                [np.inf if c.max_normal is None else c.max_normal for c in contacts], dtype=float
            ),
            slip=np.array([c.slip_tangent_coords() for c in contacts], dtype=float).reshape(-1, 2),
            sliding=np.array([c.sliding for c in contacts], dtype=bool),
        )

    @property
    def n_contacts(self) -> int:
        """Number of contacts m."""
        return len(self.models)

    @cached_property
    def n_wrenches(self) -> int:
        """Number of intensities n, the columns of W."""
        return sum(m.n_wrenches for m in self.models)

    def slices(self) -> list[slice]:
        """Entries of c belonging to each contact."""
        return list(self._slices)

    @cached_property
    def _slices(self) -> tuple[slice, ...]:
        return tuple(column_slices(self.models))

    def normal_index(self) -> NDArray[np.intp]:
        """Index in c of each contact's normal intensity, shape (m,)."""
        return self._normal_index

    @cached_property
    def _normal_index(self) -> NDArray[np.intp]:
        index = np.array([s.start for s in self._slices], dtype=np.intp)
        index.flags.writeable = False
        return index

    def structure_key(self) -> tuple[object, ...]:
        """What fixes the sparsity and cone layout of the optimisation problem."""
        return self._structure_key

    @cached_property
    def _structure_key(self) -> tuple[object, ...]:
        return (
            self.models,
            tuple(bool(s) for s in self.sliding),
            tuple(bool(np.isfinite(x)) for x in self.max_normal),
            # A torsion-only soft finger has linear rows, not a cone, in the SOCP.
            tuple(torsion_only(m, float(mu)) for m, mu in zip(self.models, self.mu, strict=True)),
        )


def friction_margin(c: NDArray[np.float64], limits: ContactLimits) -> NDArray[np.float64]:
    r"""Distance of each contact's force to its exact friction cone [N], shape (m,).

    Point contact and soft finger (the elliptic cone scaled by mu to a tangential force):

    .. math::

        \mu c_n - \|c_t\|, \qquad \mu c_n - \|(c_{t1}, c_{t2}, \tfrac{\mu}{\mu_\tau} c_\tau)\|

    With ``mu = 0`` a soft finger's cone is the segment ``c_t = 0``,
    ``|tau| <= torsion_mu c_n``, all of it boundary; the margin is then
    ``min(-||c_t||, c_n - |tau|/torsion_mu)`` (the torsion's excess in newtons of
    normal force, which the scaled form would multiply by zero).

    Args:
        c: contact intensities, shape (n,).
        limits: the contacts' limits.

    Returns:
        The margin per contact [N]: zero on the boundary (a sliding contact),
        negative outside, NaN for a frictionless contact.
    """
    out = np.full(limits.n_contacts, np.nan)
    for j, (model, sl) in enumerate(zip(limits.models, limits.slices(), strict=True)):
        if model is ContactModel.FRICTIONLESS:
            continue
        cj = c[sl]
        mu = float(limits.mu[j])
        tangential = cj[1:3]
        if model is ContactModel.SOFT_FINGER:
            torsion_mu = float(limits.torsion_mu[j])
            if torsion_only(model, mu):
                out[j] = min(-float(np.linalg.norm(tangential)), cj[0] - abs(cj[3]) / torsion_mu)
                continue
            tangential = np.append(tangential, cj[3] * mu / torsion_mu)
        out[j] = mu * cj[0] - float(np.linalg.norm(tangential))
    return out
