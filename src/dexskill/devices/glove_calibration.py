"""Per-user glove calibration: ψ (2 sensor angles) → θ (3 joint angles) per finger (seed 000 §2.4).

:class:`FingerCalibration` holds one finger's fitted map (:class:`CalibrationModel`:
fig. 7's 2-10-3 network, or the linear θ = G ψ and affine θ = G ψ + b
baselines) and applies it in plain numpy, so a loaded file needs no
scikit-learn; :meth:`FingerCalibration.refit_donning` corrects a new donning
from the flat-hand and fist readings. :class:`GloveCalibration` is one user's
set and its JSON file (docs/glove.md lists every field). The fits live in
:mod:`dexskill.devices.glove_fit`.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from enum import Enum
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.special import expit

from dexskill import __version__
from dexskill.core.config import MAX_MAGNITUDE
from dexskill.core.errors import CalibrationError, ConfigError
from dexskill.core.io import atomic_write_text, check_name, read_text
from dexskill.devices.glove import FLEX_CHANNELS, GloveSample
from dexskill.hands.human import GLOVE_FINGERS, FingerChain, GloveFinger

FloatArray = NDArray[np.float64]

FILE_FORMAT = "dexskill.glove-calibration"
FILE_VERSION = 1
HIDDEN_UNITS = 10


class CalibrationModel(Enum):
    """The map from sensor angles to joint angles: the paper's 2-10-3 network, or a linear/affine baseline."""

    NETWORK = "network-2-10-3"
    LINEAR = "linear"
    AFFINE = "affine"


@dataclass(frozen=True, eq=False)
class ReferencePoses:
    """Readings (ψ1, ψ2) [rad] of the flat hand and the fist, taken when the calibration was trained."""

    flat_psi_rad: FloatArray
    fist_psi_rad: FloatArray

    def __post_init__(self) -> None:
        flat = np.asarray(self.flat_psi_rad, dtype=float)
        fist = np.asarray(self.fist_psi_rad, dtype=float)
        if flat.shape != (2,) or fist.shape != (2,) or not np.all(np.isfinite(np.r_[flat, fist])):
            raise CalibrationError(f"reference poses need 2 finite readings each, got {flat}, {fist}")
        if np.any(np.abs(fist - flat) < np.deg2rad(5.0)):
            raise CalibrationError(
                "flat hand and fist must differ by at least 5° on both sensors "
                f"(got {np.rad2deg(fist - flat)} deg): was the fist really made?"
            )
        object.__setattr__(self, "flat_psi_rad", flat)
        object.__setattr__(self, "fist_psi_rad", fist)


@dataclass(frozen=True, eq=False)
class FingerCalibration:
    """The calibration of one finger. ``apply`` maps ψ (..., 2) [rad] to θ (..., 3) [rad].

    ``params`` holds the model's arrays: ``W1`` (2, 10), ``b1`` (10,), ``W2``
    (10, 3), ``b2`` (3,) for the network (on standardised data, see
    ``x_mean``/``x_scale``/``y_mean``/``y_scale``); ``G`` (2, 3) and ``b``
    (3,) for the linear models. ``donning_gain`` / ``donning_offset_rad`` (2,)
    correct the readings first (identity until :meth:`refit_donning`).
    """

    finger: GloveFinger
    model: CalibrationModel
    params: dict[str, FloatArray]
    x_mean: FloatArray = field(default_factory=lambda: np.zeros(2))
    x_scale: FloatArray = field(default_factory=lambda: np.ones(2))
    y_mean: FloatArray = field(default_factory=lambda: np.zeros(3))
    y_scale: FloatArray = field(default_factory=lambda: np.ones(3))
    alpha: float | None = None
    n_patterns: int = 0
    training_rmse_rad: FloatArray = field(default_factory=lambda: np.full(3, np.nan))
    converged: bool = True
    cv_rmse_rad: dict[float, float] = field(default_factory=dict)
    reference: ReferencePoses | None = None
    donning_gain: FloatArray = field(default_factory=lambda: np.ones(2))
    donning_offset_rad: FloatArray = field(default_factory=lambda: np.zeros(2))
    _xs: FloatArray = field(init=False, repr=False)
    _xo: FloatArray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        shapes = (
            {"W1": (2, HIDDEN_UNITS), "b1": (HIDDEN_UNITS,), "W2": (HIDDEN_UNITS, 3), "b2": (3,)}
            if self.model is CalibrationModel.NETWORK
            else {"G": (2, 3), "b": (3,)}
        )
        params = {}
        for name, shape in shapes.items():
            value = np.asarray(self.params.get(name), dtype=float)
            if value.shape != shape or not np.all(np.abs(value) <= MAX_MAGNITUDE):
                raise CalibrationError(
                    f"{self.finger.value} calibration ({self.model.value}): {name} must be a finite "
                    f"array of shape {shape}, got {value.shape}"
                )
            params[name] = value
        object.__setattr__(self, "params", params)
        for name, n in (("x_mean", 2), ("x_scale", 2), ("y_mean", 3), ("y_scale", 3)):
            value = np.asarray(getattr(self, name), dtype=float)
            if value.shape != (n,) or not np.all(np.abs(value) <= MAX_MAGNITUDE):
                raise CalibrationError(
                    f"{self.finger.value} calibration: {name} must have {n} finite values within "
                    f"±{MAX_MAGNITUDE:g}"
                )
            if name.endswith("scale") and not np.all(value > 0):
                raise CalibrationError(f"{self.finger.value} calibration: {name} must be > 0, got {value}")
            object.__setattr__(self, name, value)
        for name in ("donning_gain", "donning_offset_rad"):
            object.__setattr__(self, name, np.asarray(getattr(self, name), dtype=float).reshape(2))
        object.__setattr__(self, "training_rmse_rad", np.asarray(self.training_rmse_rad, dtype=float))
        # Everything ``apply`` needs, folded once: readings → standardised input in one multiply-add.
        xs = self.donning_gain / self.x_scale
        xo = (self.donning_offset_rad - self.x_mean) / self.x_scale
        object.__setattr__(self, "_xs", xs)
        object.__setattr__(self, "_xo", xo)

    # ------------------------------------------------------------------ applying

    def apply(self, psi_rad: FloatArray) -> FloatArray:
        """Joint angles for glove readings, through the donning correction and the fitted model.

        Args:
            psi_rad: readings (ψ1, ψ2) [rad], shape (..., 2).

        Returns:
            θ (θ1, θ2, θ3) [rad], shape (..., 3).

        Raises:
            ConfigError: the last axis is not 2.
        """
        psi = np.asarray(psi_rad, dtype=float)
        if psi.shape[-1:] != (2,):
            raise ConfigError(
                f"{self.finger.value} readings must have a last axis of 2 (ψ1, ψ2), got {psi.shape}"
            )
        x = psi * self._xs + self._xo
        p = self.params
        if self.model is CalibrationModel.NETWORK:
            h = expit(x @ p["W1"] + p["b1"])  # the logistic unit, without overflow far from 0
            return np.asarray((h @ p["W2"] + p["b2"]) * self.y_scale + self.y_mean)
        return np.asarray(x @ p["G"] + p["b"])

    def tip_m(self, chain: FingerChain, psi_rad: FloatArray) -> FloatArray:
        """Fingertip in the finger plane that the calibrated angles put the finger at.

        Args:
            chain: the user's finger chain.
            psi_rad: readings (ψ1, ψ2) [rad], shape (..., 2).

        Returns:
            The tip (x, y) [m], shape (..., 2).
        """
        return chain.fk(self.apply(psi_rad))

    # ------------------------------------------------------------------ re-donning

    def with_reference(self, reference: ReferencePoses) -> FingerCalibration:
        """This calibration remembering the flat-hand and fist readings of its training session.

        Args:
            reference: the readings of the two poses.

        Returns:
            A copy holding them.
        """
        return replace(self, reference=reference)

    def refit_donning(self, flat_psi_rad: FloatArray, fist_psi_rad: FloatArray) -> FingerCalibration:
        r"""Correct each sensor's offset and gain from a new donning's flat-hand and fist readings.

        The corrected reading maps the new flat and fist readings onto the stored
        ones; the network is not retrained. Needs the reference poses (:meth:`with_reference`).

        .. math::

            \psi' = a \psi + b, \qquad
            a = \frac{\psi_{fist}^{ref} - \psi_{flat}^{ref}}{\psi_{fist} - \psi_{flat}}, \qquad
            b = \psi_{flat}^{ref} - a \psi_{flat}

        Args:
            flat_psi_rad: the new flat-hand readings [rad], shape (2,).
            fist_psi_rad: the new fist readings [rad], shape (2,).

        Returns:
            A copy with the new gain and offset.

        Raises:
            CalibrationError: no reference poses are stored, or a gain lies outside 0.5…2.
        """
        if self.reference is None:
            raise CalibrationError(
                f"the {self.finger.value} calibration stores no flat-hand/fist reference readings; "
                "retrain it with reference poses to allow a re-donning refit"
            )
        new = ReferencePoses(flat_psi_rad, fist_psi_rad)
        ref = self.reference
        gain = (ref.fist_psi_rad - ref.flat_psi_rad) / (new.fist_psi_rad - new.flat_psi_rad)
        if np.any(gain < 0.5) or np.any(gain > 2.0):
            raise CalibrationError(
                f"re-donning refit of {self.finger.value}: sensor gains {gain.round(3).tolist()} are "
                "outside 0.5…2: the poses were not the flat hand and the fist, or the glove is another one"
            )
        offset = ref.flat_psi_rad - gain * new.flat_psi_rad
        return replace(self, donning_gain=gain, donning_offset_rad=offset)

    # ------------------------------------------------------------------ file form

    def to_dict(self) -> dict[str, Any]:
        """The calibration as a JSON-ready table (angles in the units the keys name).

        Returns:
            The table that `from_dict` reads back.
        """
        return {
            "finger": self.finger.value,
            "model": self.model.value,
            "activation": "logistic" if self.model is CalibrationModel.NETWORK else "identity",
            "params": {k: v.tolist() for k, v in self.params.items()},
            "x_mean_rad": self.x_mean.tolist(),
            "x_scale_rad": self.x_scale.tolist(),
            "y_mean_rad": self.y_mean.tolist(),
            "y_scale_rad": self.y_scale.tolist(),
            "alpha": self.alpha,
            "n_patterns": self.n_patterns,
            "training_rmse_deg": np.rad2deg(self.training_rmse_rad).tolist(),
            "converged": self.converged,
            "cv_rmse_deg": {f"{a:g}": float(np.rad2deg(v)) for a, v in self.cv_rmse_rad.items()},
            "reference_psi_rad": None
            if self.reference is None
            else {"flat": self.reference.flat_psi_rad.tolist(), "fist": self.reference.fist_psi_rad.tolist()},
            "donning": {"gain": self.donning_gain.tolist(), "offset_rad": self.donning_offset_rad.tolist()},
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], where: str = "calibration") -> FingerCalibration:
        """A calibration from its table in a calibration file.

        Args:
            d: the table.
            where: the source named in error messages.

        Returns:
            The calibration.

        Raises:
            CalibrationError: not a table, or a key missing or malformed.
        """
        if not isinstance(d, Mapping):
            raise CalibrationError(f"{where}: a finger calibration must be a table, got {type(d).__name__}")
        try:
            finger = GloveFinger(d["finger"])
            model = CalibrationModel(d["model"])
            ref = d.get("reference_psi_rad")
            donning = d.get("donning") or {}
            return cls(
                finger=finger,
                model=model,
                params={k: np.asarray(v, dtype=float) for k, v in d["params"].items()},
                x_mean=np.asarray(d["x_mean_rad"], dtype=float),
                x_scale=np.asarray(d["x_scale_rad"], dtype=float),
                y_mean=np.asarray(d["y_mean_rad"], dtype=float),
                y_scale=np.asarray(d["y_scale_rad"], dtype=float),
                alpha=None if d.get("alpha") is None else float(d["alpha"]),
                n_patterns=int(d.get("n_patterns", 0)),
                training_rmse_rad=np.deg2rad(
                    np.asarray(d.get("training_rmse_deg", [np.nan] * 3), dtype=float)
                ),
                converged=bool(d.get("converged", True)),
                cv_rmse_rad={float(a): float(np.deg2rad(v)) for a, v in (d.get("cv_rmse_deg") or {}).items()},
                reference=None
                if ref is None
                else ReferencePoses(np.asarray(ref["flat"]), np.asarray(ref["fist"])),
                donning_gain=np.asarray(donning.get("gain", [1.0, 1.0]), dtype=float),
                donning_offset_rad=np.asarray(donning.get("offset_rad", [0.0, 0.0]), dtype=float),
            )
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            raise CalibrationError(
                f"{where}: malformed finger calibration ({type(exc).__name__}: {exc})"
            ) from None


# ---------------------------------------------------------------------- a user's set


@dataclass(frozen=True, eq=False)
class GloveCalibration:
    """One user's calibrations, one per glove finger (another person uses another set, §2.4)."""

    user: str
    fingers: dict[GloveFinger, FingerCalibration]

    def __post_init__(self) -> None:
        # The name becomes the default file name and part of the acquisition's HDF5 episode name.
        check_name(self.user, what="user name")
        for finger, cal in self.fingers.items():
            if cal.finger is not finger:
                raise CalibrationError(
                    f"the calibration filed under {finger.value} is for {cal.finger.value}"
                )

    def finger(self, finger: GloveFinger) -> FingerCalibration:
        """One finger's calibration.

        Args:
            finger: index, others or thumb.

        Returns:
            Its calibration.

        Raises:
            CalibrationError: the set holds none for that finger; the message lists those it holds.
        """
        if finger not in self.fingers:
            held = ", ".join(f.value for f in self.fingers) or "none"
            raise CalibrationError(f"user {self.user!r} has no {finger.value} calibration; it holds: {held}")
        return self.fingers[finger]

    def apply(self, sample: GloveSample) -> FloatArray:
        """Joint angles of every glove finger for one sample.

        Args:
            sample: the glove sample.

        Returns:
            θ [rad] in :data:`GLOVE_FINGERS` order, shape (3 fingers, 3).

        Raises:
            CalibrationError: a finger has no calibration.
        """
        out = np.empty((3, 3))
        psi = sample.psi_rad
        for k, finger in enumerate(GLOVE_FINGERS):
            i, j = FLEX_CHANNELS[finger]
            out[k] = self.finger(finger).apply(psi[[i, j]])
        return out

    def to_json(self) -> str:
        """The calibration file's text.

        Returns:
            JSON with the format, version, creator, user and every finger's table.
        """
        return json.dumps(
            {
                "format": FILE_FORMAT,
                "version": FILE_VERSION,
                "created_by": f"dexskill {__version__}",
                "user": self.user,
                "fingers": {f.value: c.to_dict() for f, c in self.fingers.items()},
            },
            indent=1,
        )

    def save(self, path: str | Path) -> None:
        """Write the file atomically: a crash leaves the previous file, never half of one.

        Args:
            path: the calibration file.

        Raises:
            ConfigError: the file cannot be written.
        """
        atomic_write_text(path, self.to_json() + "\n", what="calibration file")

    @classmethod
    def from_json(cls, text: str, where: str = "calibration") -> GloveCalibration:
        """A calibration set from a calibration file's text.

        Args:
            text: the JSON text.
            where: the source named in error messages.

        Returns:
            The user's calibrations.

        Raises:
            CalibrationError: not JSON, not a dexskill glove calibration, another
                version, or a malformed or misfiled finger entry.
            ConfigError: the user name is not allowed.
        """
        try:
            doc = json.loads(text)
        except json.JSONDecodeError as exc:
            raise CalibrationError(f"{where} is not JSON: {exc}") from None
        if not isinstance(doc, dict) or doc.get("format") != FILE_FORMAT:
            raise CalibrationError(f"{where} is not a dexskill glove calibration (format != {FILE_FORMAT!r})")
        if doc.get("version") != FILE_VERSION:
            raise CalibrationError(
                f"{where} is a version {doc.get('version')!r} calibration; this dexskill reads version "
                f"{FILE_VERSION} only: retrain it with `dexskill glove calibrate`"
            )
        fingers: dict[GloveFinger, FingerCalibration] = {}
        allowed = [f.value for f in GLOVE_FINGERS]
        table = doc.get("fingers") or {}
        if not isinstance(table, dict):
            raise CalibrationError(f"{where}: 'fingers' must be a table of finger calibrations")
        for key, entry in table.items():
            if key not in allowed:
                raise CalibrationError(f"{where}: unknown finger {key!r}; allowed: {', '.join(allowed)}")
            cal = FingerCalibration.from_dict(entry, where=f"{where} [{key}]")
            if cal.finger.value != key:
                raise CalibrationError(
                    f"{where}: the entry filed under {key!r} is a calibration of {cal.finger.value!r}"
                )
            fingers[GloveFinger(key)] = cal
        user = doc.get("user", "")
        if not isinstance(user, str):
            raise CalibrationError(f"{where}: user must be a name, got {user!r}")
        try:
            return cls(user=user, fingers=fingers)
        except ConfigError as exc:
            raise ConfigError(f"{where}: {exc}") from None

    @classmethod
    def load(cls, path: str | Path) -> GloveCalibration:
        """Read a calibration file.

        Args:
            path: the calibration file.

        Returns:
            The user's calibrations.

        Raises:
            ConfigError: the file is missing, unreadable or not UTF-8.
            CalibrationError: its content is not a valid calibration.
        """
        return cls.from_json(read_text(path, what="calibration file"), where=str(path))


def load_finger_calibration(path: str | Path, finger: GloveFinger) -> FingerCalibration:
    """One finger's calibration from a user's file.

    Args:
        path: the calibration file.
        finger: index, others or thumb.

    Returns:
        Its calibration.

    Raises:
        CalibrationError: the file holds no calibration of that finger, or is invalid.
    """
    return GloveCalibration.load(path).finger(finger)
