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

from dexskill.grasp.contact import Contact, ContactModel
from dexskill.grasp.wrench import column_slices


@dataclass(frozen=True, eq=False)
class ContactLimits:
    """What constrains the intensities of each of m contacts.

    Attributes:
        models: contact model of each contact.
        mu: Coulomb coefficients [-], shape (m,).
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

    @classmethod
    def from_contacts(cls, contacts: Sequence[Contact]) -> ContactLimits:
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
        return len(self.models)

    @cached_property
    def n_wrenches(self) -> int:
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
        )


def friction_margin(c: NDArray[np.float64], limits: ContactLimits) -> NDArray[np.float64]:
    """Distance of each contact's force to its exact friction cone [N], shape (m,).

    Point contact: ``mu c_n - ||c_t||``. Soft finger: the elliptic cone,
    ``mu c_n - ||(c_t1, c_t2, mu/torsion_mu c_tau)||``. Zero on the boundary
    (a sliding contact), negative outside it, NaN for a frictionless contact.
    """
    out = np.full(limits.n_contacts, np.nan)
    for j, (model, sl) in enumerate(zip(limits.models, limits.slices(), strict=True)):
        if model is ContactModel.FRICTIONLESS:
            continue
        cj = c[sl]
        tangential = cj[1:3]
        if model is ContactModel.SOFT_FINGER:
            tangential = np.append(tangential, cj[3] * limits.mu[j] / limits.torsion_mu[j])
        out[j] = limits.mu[j] * cj[0] - float(np.linalg.norm(tangential))
    return out
