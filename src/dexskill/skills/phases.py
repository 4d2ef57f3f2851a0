"""The vocabulary of a skill's contacts: their states, roles and tracks, the phases, tangent frames.

A contact track is one finger's contact over a skill (:class:`SkillContact`); a
:class:`Phase` is a time span over which the set of touching tracks and each one's
:class:`ContactState` stay the same (seed 000 §3.2).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

import numpy as np
from numpy.typing import NDArray

from dexskill.core.errors import ConfigError

FloatArray = NDArray[np.float64]

_AXES = np.eye(3)


def tangent_frames(normals_obj: FloatArray) -> FloatArray:
    """The tangents t1, t2 of each contact: t1 the object's x axis (else y) in the tangent plane.

    A tangent frame tied to the object's axes keeps c's tangential components comparable
    between samples and between skills of one object; t2 = n × t1.

    Args:
        normals_obj: inward unit normals (..., 3); NaN rows give NaN tangents.

    Returns:
        (..., 2, 3).
    """
    n = np.asarray(normals_obj, dtype=float)
    reference = np.where(np.abs(n[..., :1]) > 0.9, _AXES[1], _AXES[0])
    t1 = reference - n * np.sum(reference * n, axis=-1, keepdims=True)
    t1 /= np.linalg.norm(t1, axis=-1, keepdims=True)
    t2 = np.cross(n, t1)
    return np.stack([t1, t2], axis=-2)


class ContactState(Enum):
    """What a contact does during a phase (seed 000 §3.2)."""

    FIXED = "fixed"
    ROLLING = "rolling"
    SLIDING = "sliding"

    @property
    def code(self) -> int:
        """The state's code in the ``contact_state`` array (0 means no contact)."""
        return _STATE_CODES[self]

    @classmethod
    def from_code(cls, code: int) -> ContactState | None:
        """The state of a code of the ``contact_state`` array.

        Args:
            code: 0 (no contact), 1 fixed, 2 rolling, 3 sliding.

        Returns:
            The state, or None for 0.

        Raises:
            ConfigError: an unknown code.
        """
        if code == 0:
            return None
        for state, value in _STATE_CODES.items():
            if value == code:
                return state
        raise ConfigError(f"contact state code must be 0…3, got {code}")


_STATE_CODES = {ContactState.FIXED: 1, ContactState.ROLLING: 2, ContactState.SLIDING: 3}


class Role(Enum):
    """A contact's part in the grasp, which any hand can fill: what transfer maps onto fingers."""

    THUMB = "thumb"
    OPPOSING = "opposing"
    """A finger pressing against the thumb (or, without a thumb, against the grasp's main finger)."""
    SUPPORTING = "supporting"
    """A finger that neither is the thumb nor opposes it: it carries load from the side or below."""


@dataclass(frozen=True)
class SkillContact:
    """One contact track of a skill: which finger made it, its role and friction.

    Attributes:
        finger: the demonstrating hand's finger (``index``, ``middle``, ``ring``, ``thumb``).
        role: its part in the grasp.
        mu: the friction estimate [-].
    """

    finger: str
    role: Role
    mu: float


class RestSource(Enum):
    """What an object rests on besides the fingertips: a contact the demonstrator did not steer."""

    PALM = "palm"
    """The demonstrating hand's palm: part of the hand, carrying load passively."""
    SUPPORT = "support"
    """The world's (the floor, a table): no hand's at all."""


@dataclass(frozen=True)
class RestContact:
    """A non-fingertip contact track: the palm or a support the object lies on.

    Its role is always :attr:`Role.SUPPORTING`; it takes no part in the phases, which are
    the fingertips' (what a hand reproduces), and its state may change within a phase.

    Attributes:
        source: the palm or the world's support.
        mu: the friction estimate [-].
    """

    source: RestSource
    mu: float

    @property
    def role(self) -> Role:
        """Always :attr:`Role.SUPPORTING`: it carries load, it does not grip."""
        return Role.SUPPORTING


@dataclass(frozen=True)
class PhaseContact:
    """One contact within a phase: its track index, state and, when sliding, the slip.

    ``slip_obj`` is the object's velocity relative to the finger at the contact, object
    frame, a unit vector (:class:`dexskill.grasp.Contact`'s ``slip``); None unless sliding.
    """

    index: int
    state: ContactState
    slip_obj: FloatArray | None = None


@dataclass(frozen=True)
class Phase:
    """A time span over which the contact set and each contact's state are constant [s]."""

    t0_s: float
    t1_s: float
    contacts: tuple[PhaseContact, ...]

    def state_of(self, index: int) -> ContactState | None:
        """The state of contact track ``index`` in this phase.

        Args:
            index: the track.

        Returns:
            Its state, or None when it is not in contact during the phase.
        """
        for contact in self.contacts:
            if contact.index == index:
                return contact.state
        return None


def slip_per_sample(t_s: FloatArray, phases: tuple[Phase, ...], k: int) -> FloatArray:
    """Each sample's slip directions, from the phases (n, k, 3): NaN but for sliding contacts.

    Args:
        t_s: sample times [s] (n,).
        phases: the phases, in time order.
        k: the number of contact tracks.

    Returns:
        The phase's slip of each sliding contact at each sample.
    """
    out = np.full((len(t_s), k, 3), np.nan)
    starts = np.array([p.t0_s for p in phases])
    rows = np.clip(np.searchsorted(starts, t_s, side="right") - 1, 0, len(phases) - 1)
    for row, phase in enumerate(phases):
        for pc in phase.contacts:
            if pc.slip_obj is not None:
                out[rows == row, pc.index] = pc.slip_obj
    return out
