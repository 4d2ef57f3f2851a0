"""The operator's hand as the sensor glove of seed 000 §2.3 sees it, with per-user phalanx lengths.

Three calibrated chains (:class:`GloveFinger`: index, others — middle, ring
and little moving as one — and thumb), each a planar 3-link finger θ1, θ2, θ3
(seed 000 fig. 6). Finger plane frame: origin at the first joint, x along the
extended finger, y palmar, flexion positive. Angles [rad], lengths [m].
Default phalanx lengths are fractions of the hand length; docs/glove.md gives
the reading of the 10 degrees of freedom and the sources of the fractions.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import minimize_scalar

from dexskill.core.config import as_float, as_vector, load_toml, parse_toml, reject_unknown
from dexskill.core.errors import ConfigError
from dexskill.core.io import check_name, decode_text
from dexskill.data import locate
from dexskill.hands.ik_status import IKStatus

FloatArray = NDArray[np.float64]


class GloveFinger(Enum):
    """The glove's three calibrated finger chains, in the order the glove channels list them."""

    INDEX = "index"
    OTHERS = "others"
    THUMB = "thumb"

    @property
    def label(self) -> str:
        """The finger's name in lower case (``index``, ``others``, ``thumb``)."""
        return self.value


GLOVE_FINGERS = tuple(GloveFinger)

HAND_LENGTH_M = 0.19
"""Default hand length [m] (an adult's, wrist crease to middle fingertip)."""

HAND_LENGTH_RANGE_M = (0.12, 0.26)
"""Hand lengths [m] a profile may give: a child's to a large adult's."""

PHALANX_FRACTIONS: dict[GloveFinger, tuple[float, float, float]] = {
    GloveFinger.INDEX: (0.245, 0.143, 0.097),
    GloveFinger.OTHERS: (0.266, 0.170, 0.108),
    GloveFinger.THUMB: (0.251, 0.196, 0.158),
}
"""Proximal, middle, distal segment lengths as fractions of the hand length (docs/glove.md)."""

LOWER_LIMITS_RAD = np.deg2rad(np.array([-30.0, -10.0, -10.0]))
UPPER_LIMITS_RAD = np.deg2rad(np.array([100.0, 120.0, 100.0]))
"""Joint ranges of a finger chain [rad] (θ1, θ2, θ3): reference §1.2's ranges of motion, with margin."""

DIP_PIP_COUPLING = 2.0 / 3.0
"""θ3 ≈ (2/3) θ2, the classic rule (Rijpkema & Girard 1991) used as a soft "natural look" preference."""


@dataclass(frozen=True)
class FingerIK:
    """Result of an IK solve: tests as true when reachable; ``theta_rad`` (3,) is NaN otherwise."""

    status: IKStatus
    theta_rad: FloatArray

    def __bool__(self) -> bool:
        return self.status is IKStatus.REACHABLE


@dataclass(frozen=True)
class FingerChain:
    """A planar 3-link finger with segment lengths ``lengths_m`` (3,) [m]."""

    lengths_m: FloatArray

    def __post_init__(self) -> None:
        lengths = np.asarray(self.lengths_m, dtype=float)
        if lengths.shape != (3,) or not np.all(np.isfinite(lengths)) or np.any(lengths <= 0):
            raise ConfigError(f"phalanx lengths must be 3 positive numbers [m], got {self.lengths_m}")
        if np.any(lengths < 1e-3) or np.any(lengths > 0.2):
            raise ConfigError(
                f"phalanx lengths must lie in 0.001…0.2 m (they are in metres), got {lengths.tolist()}"
            )
        lengths.flags.writeable = False
        object.__setattr__(self, "lengths_m", lengths)

    @property
    def reach_m(self) -> float:
        """Length of the extended finger [m], the sum of the phalanges."""
        return float(self.lengths_m.sum())

    def fk(self, theta_rad: FloatArray) -> FloatArray:
        r"""Fingertip position in the finger plane.

        .. math::

            \varphi_k = \sum_{i \le k} \theta_i, \qquad
            (x, y) = \sum_k L_k (\cos\varphi_k, \sin\varphi_k)

        Args:
            theta_rad: joint angles (θ1, θ2, θ3) [rad], shape (..., 3).

        Returns:
            The tip (x, y) [m], shape (..., 2).

        Raises:
            ConfigError: the last axis is not 3.
        """
        th = np.asarray(theta_rad, dtype=float)
        if th.shape[-1:] != (3,):
            raise ConfigError(f"finger angles must have a last axis of 3 (θ1, θ2, θ3), got {th.shape}")
        phi = np.cumsum(th, axis=-1)
        L = self.lengths_m
        return np.stack([(L * np.cos(phi)).sum(-1), (L * np.sin(phi)).sum(-1)], axis=-1)

    def joints(self, theta_rad: FloatArray) -> FloatArray:
        """Positions of the joints and the tip, for drawing the finger.

        Args:
            theta_rad: joint angles (θ1, θ2, θ3) [rad], shape (..., 3).

        Returns:
            The first joint (the origin), the two others and the tip [m], shape (..., 4, 2).
        """
        th = np.asarray(theta_rad, dtype=float)
        phi = np.cumsum(th, axis=-1)
        steps = self.lengths_m[..., :, None] * np.stack([np.cos(phi), np.sin(phi)], axis=-1)
        zero = np.zeros((*th.shape[:-1], 1, 2))
        return np.concatenate([zero, np.cumsum(steps, axis=-2)], axis=-2)

    def ik(self, tip_m: FloatArray, theta1_rad: float) -> FingerIK:
        """θ2, θ3 that put the tip where asked, with θ1 given; the flexed (θ3 ≥ 0) branch.

        This is seed 000 §2.4's step "an inverse kinematic model is used to
        solve for the two remaining angles".

        Args:
            tip_m: the fingertip (x, y) in the finger plane [m], shape (2,).
            theta1_rad: the first joint's angle [rad].

        Returns:
            The angles, with a status: out of reach (NaN angles), outside the
            joint limits, or reachable.
        """
        theta = _ik2(np.asarray(tip_m, dtype=float), float(theta1_rad), self.lengths_m)
        if theta is None:
            return FingerIK(IKStatus.OUT_OF_REACH, np.full(3, np.nan))
        if not _inside(theta):
            return FingerIK(IKStatus.OUTSIDE_LIMITS, theta)
        return FingerIK(IKStatus.REACHABLE, theta)

    def natural_ik(
        self,
        tip_m: FloatArray,
        theta1_estimate_rad: float,
        *,
        coupling: float = DIP_PIP_COUPLING,
        estimate_weight: float = 0.05,
        search_rad: float = np.deg2rad(45.0),
    ) -> FingerIK:
        r"""The §2.4 "natural look": on the tip-fixed self-motion, the posture nearest θ3 = c·θ2.

        Over θ1 within ±``search_rad`` of the rough estimate, with θ2, θ3 from
        `ik`, inside the joint limits, it minimises

        .. math::

            w \, (\theta_1 - \hat\theta_1)^2 + (\theta_3 - c\,\theta_2)^2

        The tip stays exactly on the measured point; the estimate only breaks ties
        (w ≪ 1, since §2.4 calls it "very approximate"). A tip beyond reach is
        pulled in to 99.99 % of the reach first (measurement noise at full extension).

        Args:
            tip_m: the fingertip (x, y) in the finger plane [m], shape (2,).
            theta1_estimate_rad: the rough estimate of θ1 [rad].
            coupling: c, the preferred ratio θ3 / θ2.
            estimate_weight: w, the weight of the distance to the estimate.
            search_rad: half-width of the θ1 search [rad].

        Returns:
            The angles, reachable, or out of reach with NaN angles.

        Raises:
            ConfigError: the tip is not a finite (x, y) pair.
        """
        tip = np.asarray(tip_m, dtype=float)
        if tip.shape != (2,) or not np.all(np.isfinite(tip)):
            raise ConfigError(f"fingertip must be a finite (x, y) pair [m], got {tip_m}")
        r = float(np.linalg.norm(tip))
        if r > 0.9999 * self.reach_m:
            tip = tip * (0.9999 * self.reach_m / r)

        def cost(theta1: float) -> float:
            theta = _ik2(tip, theta1, self.lengths_m)
            if theta is None or not _inside(theta):
                return 1e6
            return float(
                estimate_weight * (theta1 - theta1_estimate_rad) ** 2 + (theta[2] - coupling * theta[1]) ** 2
            )

        grid = np.linspace(theta1_estimate_rad - search_rad, theta1_estimate_rad + search_rad, 91)
        costs = np.array([cost(g) for g in grid])
        i = int(np.argmin(costs))
        if costs[i] >= 1e6:
            return FingerIK(IKStatus.OUT_OF_REACH, np.full(3, np.nan))
        lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)]
        res = minimize_scalar(cost, bounds=(lo, hi), method="bounded", options={"xatol": 1e-9})
        theta1 = float(res.x) if cost(float(res.x)) <= costs[i] else float(grid[i])
        theta = _ik2(tip, theta1, self.lengths_m)
        assert theta is not None  # cost() was finite at theta1, so the IK exists
        return FingerIK(IKStatus.REACHABLE, theta)


def _ik2(tip: FloatArray, theta1: float, L: FloatArray) -> FloatArray | None:
    """Two-link IK from the PIP joint; None when the tip is out of the distal pair's reach."""
    base = L[0] * np.array([np.cos(theta1), np.sin(theta1)])
    d = tip - base
    c3 = (float(d @ d) - L[1] ** 2 - L[2] ** 2) / (2 * L[1] * L[2])
    if not -1.0 - 1e-9 <= c3 <= 1.0 + 1e-9:
        return None
    theta3 = float(np.arccos(min(1.0, max(-1.0, c3))))  # a straight finger sits on the boundary
    theta2 = float(np.arctan2(d[1], d[0]) - np.arctan2(L[2] * np.sin(theta3), L[1] + L[2] * np.cos(theta3)))
    theta2 -= theta1
    theta2 = (theta2 + np.pi) % (2 * np.pi) - np.pi  # a fist wraps past 180° of total flexion
    return np.array([theta1, theta2, theta3])


def _inside(theta: FloatArray) -> bool:
    return bool(np.all(theta >= LOWER_LIMITS_RAD - 1e-9) and np.all(theta <= UPPER_LIMITS_RAD + 1e-9))


# ---------------------------------------------------------------- the user profile


@dataclass(frozen=True)
class UserProfile:
    """One operator: a name, a hand length and the three finger chains (defaults scale with the hand).

    TOML (all lengths in metres; ``[fingers.*]`` tables are optional)::

        name = "alice"
        hand_length_m = 0.18
        [fingers.index]
        phalanges_m = [0.044, 0.026, 0.018]
    """

    name: str
    hand_length_m: float = HAND_LENGTH_M
    fingers: dict[GloveFinger, FingerChain] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.name, str):
            raise ConfigError(f"user name must be a string, got {self.name!r}")
        # The name names the user's calibration file and the acquisition's episodes.
        check_name(self.name, what="user name")
        lo, hi = HAND_LENGTH_RANGE_M
        as_float(self.hand_length_m, "hand_length_m", minimum=lo, maximum=hi, unit="m")
        chains = dict(self.fingers)
        for finger in GLOVE_FINGERS:
            if finger not in chains:
                chains[finger] = FingerChain(np.array(PHALANX_FRACTIONS[finger]) * self.hand_length_m)
        object.__setattr__(self, "fingers", chains)

    def chain(self, finger: GloveFinger) -> FingerChain:
        """The finger chain of one glove finger.

        Args:
            finger: index, others or thumb.

        Returns:
            Its phalanx lengths.
        """
        return self.fingers[finger]

    @classmethod
    def from_dict(cls, table: dict[str, Any], where: str = "user") -> UserProfile:
        """A profile from parsed TOML (see the class for the format).

        Args:
            table: the parsed file.
            where: the source named in error messages (the file name).

        Returns:
            The profile, default chains filled in for fingers not given.

        Raises:
            ConfigError: a missing or unknown key, a bad name, or a length out of range.
        """
        reject_unknown(table, ("name", "hand_length_m", "fingers"), where)
        if "name" not in table:
            raise ConfigError(f"{where}: missing key 'name'")
        lo, hi = HAND_LENGTH_RANGE_M
        hand = as_float(
            table.get("hand_length_m", HAND_LENGTH_M),
            f"{where}: hand_length_m",
            minimum=lo,
            maximum=hi,
            unit="m",
        )
        fingers: dict[GloveFinger, FingerChain] = {}
        raw = table.get("fingers", {})
        if not isinstance(raw, dict):
            raise ConfigError(f"{where}.fingers must be a table of index, others, thumb")
        allowed = [f.value for f in GLOVE_FINGERS]
        for key, sub in raw.items():
            if key not in allowed:
                raise ConfigError(f"{where}.fingers.{key}: unknown finger; allowed: {', '.join(allowed)}")
            if not isinstance(sub, dict):
                raise ConfigError(f"{where}.fingers.{key} must be a table with phalanges_m")
            reject_unknown(sub, ("phalanges_m",), f"{where}.fingers.{key}")
            lengths = as_vector(sub.get("phalanges_m"), f"{where}: fingers.{key}.phalanges_m", 3)
            try:
                fingers[GloveFinger(key)] = FingerChain(lengths)
            except ConfigError as exc:
                raise ConfigError(f"{where}: fingers.{key}.phalanges_m: {exc}") from None
        name = table["name"]
        if not isinstance(name, str):
            raise ConfigError(f"{where}: name must be a string, got {name!r}")
        try:
            check_name(name, what="user name")
        except ConfigError as exc:
            raise ConfigError(f"{where}: name: {exc}") from None
        return cls(name=name, hand_length_m=hand, fingers=fingers)

    def to_toml(self) -> str:
        """The profile as TOML text, every finger's phalanges written out.

        Returns:
            Text that `from_dict` reads back to the same profile.
        """
        lines = [f'name = "{self.name}"', f"hand_length_m = {self.hand_length_m:.6g}"]
        for finger in GLOVE_FINGERS:
            values = ", ".join(f"{v:.6g}" for v in self.fingers[finger].lengths_m)
            lines += ["", f"[fingers.{finger.value}]", f"phalanges_m = [{values}]"]
        return "\n".join(lines) + "\n"


def load_user(path_or_name: str | Path) -> UserProfile:
    """Read a user profile TOML (see :class:`UserProfile`), or a shipped one by name (``default-user``).

    Args:
        path_or_name: a TOML file, or a shipped profile's name.

    Returns:
        The profile.

    Raises:
        ConfigError: no such file nor shipped profile, or the file is invalid.
    """
    path = locate(path_or_name, folder="glove", suffix=".toml", what="user profile")
    return UserProfile.from_dict(load_toml(path), where=str(path))


def default_user() -> UserProfile:
    """The shipped profile ``data/glove/default-user.toml`` (an average adult hand)."""
    data = (resources.files("dexskill.data") / "glove" / "default-user.toml").read_bytes()
    text = decode_text(data, source="default-user.toml")
    return UserProfile.from_dict(parse_toml(text, source="default-user.toml"), where="default-user.toml")
