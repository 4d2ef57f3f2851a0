"""Training patterns for the glove calibration (seed 000 §2.4, Table 1).

A pattern pairs one finger's two sensor readings (ψ1, ψ2) with the hand
model's angles (θ1, θ2, θ3), built from a fingertip measured in the finger's
plane by :meth:`dexskill.hands.human.FingerChain.natural_ik`. CSV columns
(degrees): ``psi1_deg,psi2_deg,theta1_deg,theta2_deg,theta3_deg``, ``#``
comments, UTF-8; a shipped file is found by its bare name. Every set is
checked where it enters (:class:`TrainingPatterns`): angles and readings in
range, and a set that can teach a 2-input map (docs/glove.md).
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from importlib import resources
from io import StringIO
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from dexskill.core.errors import CalibrationError, ConfigError
from dexskill.core.io import csv_rows, decode_text, read_text
from dexskill.data import locate, shipped
from dexskill.devices.glove import SENSOR_RANGE_DEG
from dexskill.hands.human import (
    DIP_PIP_COUPLING,
    LOWER_LIMITS_RAD,
    UPPER_LIMITS_RAD,
    FingerChain,
    GloveFinger,
)

FloatArray = NDArray[np.float64]

PATTERN_COLUMNS = ("psi1_deg", "psi2_deg", "theta1_deg", "theta2_deg", "theta3_deg")
MIN_PATTERNS = 10
"""Fewest patterns a calibration accepts: 5-fold cross-validation must leave ≥ 8 to train on."""
MAX_PATTERNS = 10_000
"""The most training patterns accepted per finger (seed 000 uses 20; a long recording, thousands)."""

_DUPLICATE_TOL_RAD = np.deg2rad(1e-3)

MIN_SPREAD_DEG = 1.0
"""Least spread [deg] a column (max − min) and the readings across their best-fit line (RMS) must have.

Below it the set is degenerate: a constant θ teaches nothing, and readings
on one line leave the 2-input map determined along one direction only.
Table 1 spans ≥ 68° per θ and 18.8° across its line; emulated users ≥ 39°
and ≥ 11°.
"""


def _ranges_deg() -> tuple[tuple[float, float], ...]:
    """Allowed (low, high) [deg] per column, in :data:`PATTERN_COLUMNS` order."""
    joints = zip(np.rad2deg(LOWER_LIMITS_RAD), np.rad2deg(UPPER_LIMITS_RAD), strict=True)
    return (SENSOR_RANGE_DEG, SENSOR_RANGE_DEG, *((float(lo), float(hi)) for lo, hi in joints))


@dataclass(frozen=True, eq=False)
class TrainingPatterns:
    """``psi_rad`` (n, 2) sensor readings and ``theta_rad`` (n, 3) joint angles of one finger."""

    finger: GloveFinger
    psi_rad: FloatArray
    theta_rad: FloatArray
    source: str = "patterns"

    def __post_init__(self) -> None:
        psi = np.array(self.psi_rad, dtype=float)
        theta = np.array(self.theta_rad, dtype=float)
        where = self.source
        if psi.ndim != 2 or psi.shape[1] != 2 or theta.shape != (psi.shape[0], 3):
            raise CalibrationError(
                f"{where}: patterns need psi (n, 2) and theta (n, 3), got {psi.shape} and {theta.shape}"
            )
        bad = np.flatnonzero(~(np.all(np.isfinite(psi), axis=1) & np.all(np.isfinite(theta), axis=1)))
        if bad.size:
            raise CalibrationError(f"{where}: row {int(bad[0]) + 1} holds NaN or infinite values")
        n = psi.shape[0]
        if n < MIN_PATTERNS:
            raise CalibrationError(
                f"{where}: {n} patterns; the 2-10-3 network needs at least {MIN_PATTERNS} "
                "(seed 000 uses 20 per finger)"
            )
        if n > MAX_PATTERNS:
            raise CalibrationError(
                f"{where}: {n} patterns; at most {MAX_PATTERNS} are accepted (a calibration uses tens)"
            )
        # Two rows with the same readings are either a copy (no information) or a contradiction.
        # A k-d tree in the max norm finds them in n log n (the all-pairs table took n² memory).
        pairs = cKDTree(psi).query_pairs(_DUPLICATE_TOL_RAD, p=np.inf, output_type="ndarray")
        if pairs.size:
            i, j = sorted(pairs.tolist())[0]
            raise CalibrationError(
                f"{where}: rows {i + 1} and {j + 1} have the same sensor readings; remove the duplicate"
            )
        _check_ranges(np.rad2deg(np.hstack([psi, theta])), where)
        _check_spread(np.rad2deg(psi), np.rad2deg(theta), where)
        psi.flags.writeable = False
        theta.flags.writeable = False
        object.__setattr__(self, "psi_rad", psi)
        object.__setattr__(self, "theta_rad", theta)

    def __len__(self) -> int:
        return int(self.psi_rad.shape[0])

    def subset(self, rows: NDArray[np.intp]) -> TrainingPatterns:
        """These rows, for cross-validation: already checked, so a fold may hold fewer than MIN_PATTERNS.

        Args:
            rows: indices of the patterns kept.

        Returns:
            The patterns of those rows.
        """
        part = object.__new__(TrainingPatterns)
        for name, value in (
            ("finger", self.finger),
            ("psi_rad", self.psi_rad[rows]),
            ("theta_rad", self.theta_rad[rows]),
            ("source", self.source),
        ):
            object.__setattr__(part, name, value)
        return part

    def to_csv(self) -> str:
        """The patterns as CSV text, angles in degrees.

        Returns:
            The header `PATTERN_COLUMNS` and one row per pattern.
        """
        out = StringIO()
        writer = csv.writer(out, lineterminator="\n")
        writer.writerow(PATTERN_COLUMNS)
        for row in np.rad2deg(np.hstack([self.psi_rad, self.theta_rad])):
            writer.writerow([f"{v:.4f}" for v in row])
        return out.getvalue()


def _check_ranges(values_deg: FloatArray, where: str) -> None:
    """Every value (n, 5) [deg] inside its column's range; the first one outside is named."""
    for col, (name, (lo, hi)) in enumerate(zip(PATTERN_COLUMNS, _ranges_deg(), strict=True)):
        column = values_deg[:, col]
        outside = np.flatnonzero((column < lo - 1e-9) | (column > hi + 1e-9))
        if outside.size:
            k = int(outside[0])
            what = "the sensor's range" if col < 2 else f"the joint range of {name[:6]}"
            raise ConfigError(
                f"{where}: row {k + 1}, {name} = {column[k]:g} is outside {what}, {lo:g}…{hi:g} deg"
            )


def _check_spread(psi_deg: FloatArray, theta_deg: FloatArray, where: str) -> None:
    """No constant column and readings that span a plane (see :data:`MIN_SPREAD_DEG`)."""
    for col, (name, spread) in enumerate(
        zip(PATTERN_COLUMNS, np.ptp(np.hstack([psi_deg, theta_deg]), axis=0), strict=True)
    ):
        if spread < MIN_SPREAD_DEG:
            moved = "the sensor" if col < 2 else "the joint"
            raise ConfigError(
                f"{where}: column {name} is constant (it spans {spread:.2f} deg, at least "
                f"{MIN_SPREAD_DEG:g} deg needed); the postures must move {moved}"
            )
    centred = psi_deg - psi_deg.mean(axis=0)
    across = float(np.linalg.svd(centred, compute_uv=False)[-1]) / np.sqrt(len(psi_deg))
    if across < MIN_SPREAD_DEG:
        raise ConfigError(
            f"{where}: columns psi1_deg, psi2_deg lie on one line (RMS distance {across:.2f} deg from it, "
            f"at least {MIN_SPREAD_DEG:g} deg needed); add postures that bend the two sensors differently"
        )


def parse_patterns_csv(
    text: str, *, finger: GloveFinger = GloveFinger.INDEX, where: str = "patterns"
) -> TrainingPatterns:
    """Patterns from CSV text.

    Args:
        text: the CSV, angles in degrees (``#`` lines are comments).
        finger: the finger the patterns belong to.
        where: the source named in error messages.

    Returns:
        The patterns, angles in radians.

    Raises:
        CalibrationError: no header, a missing column, a row that is not 5
            numbers, or patterns that fail the checks of `TrainingPatterns`.
        ConfigError: a value out of range, or columns without spread.
    """
    text = text.removeprefix("\ufeff")
    rows = csv_rows(text, source=where)
    if not rows:
        raise CalibrationError(f"{where}: no header; expected {','.join(PATTERN_COLUMNS)}")
    header = [h.strip() for h in rows[0]]
    missing = [c for c in PATTERN_COLUMNS if c not in header]
    if missing:
        raise CalibrationError(
            f"{where}: missing columns {', '.join(missing)}; a patterns CSV has {','.join(PATTERN_COLUMNS)}"
        )
    cols = [header.index(c) for c in PATTERN_COLUMNS]
    values = np.empty((len(rows) - 1, 5))
    for k, row in enumerate(rows[1:]):
        try:
            values[k] = [float(row[c]) for c in cols]
        except (ValueError, IndexError):
            raise CalibrationError(f"{where}: data row {k + 1} is not 5 numbers: {row}") from None
    rad = np.deg2rad(values)
    return TrainingPatterns(finger, rad[:, :2], rad[:, 2:], source=where)


def shipped_patterns() -> list[str]:
    """Names of the pattern files shipped with dexskill (``table1_index.csv``), sorted."""
    return sorted(f"{name}.csv" for name in shipped("glove", ".csv"))


def read_patterns_csv(
    path_or_name: str | Path, *, finger: GloveFinger = GloveFinger.INDEX
) -> TrainingPatterns:
    """Patterns from a CSV file, or from a shipped one by its bare name (``"table1_index.csv"``).

    Args:
        path_or_name: a CSV file, or a shipped file's name.
        finger: the finger the patterns belong to.

    Returns:
        The patterns.

    Raises:
        ConfigError: no such file nor shipped name (the message lists the
            shipped ones), unreadable, not UTF-8, or holding bad patterns.
    """
    path = locate(path_or_name, folder="glove", suffix=".csv", what="patterns file")
    return parse_patterns_csv(read_text(path, what="patterns CSV"), finger=finger, where=str(path))


def _shipped(name: str, finger: GloveFinger) -> TrainingPatterns:
    data = (resources.files("dexskill.data") / "glove" / name).read_bytes()
    return parse_patterns_csv(decode_text(data, source=name), finger=finger, where=name)


def table1_patterns() -> TrainingPatterns:
    """Seed 000 Table 1: the index finger's 20 patterns (how the OCR was read: the CSV's header)."""
    return _shipped("table1_index.csv", GloveFinger.INDEX)


def patterns_from_measurements(
    finger: GloveFinger,
    chain: FingerChain,
    psi_rad: FloatArray,
    tip_m: FloatArray,
    theta1_estimate_rad: FloatArray,
    *,
    coupling: float = DIP_PIP_COUPLING,
) -> TrainingPatterns:
    """§2.4's procedure: each target is ``chain.natural_ik(tip, θ1_est)``.

    Args:
        finger: the finger measured.
        chain: the user's finger chain.
        psi_rad: sensor readings [rad], shape (n, 2).
        tip_m: measured fingertips in the finger plane [m], shape (n, 2).
        theta1_estimate_rad: rough θ1 per posture [rad], shape (n,).
        coupling: the natural-look ratio θ3 / θ2.

    Returns:
        The patterns.

    Raises:
        CalibrationError: the shapes disagree, or a tip the finger cannot reach (the row is named).
    """
    psi = np.asarray(psi_rad, dtype=float)
    tips = np.asarray(tip_m, dtype=float)
    est = np.asarray(theta1_estimate_rad, dtype=float)
    if tips.shape != (psi.shape[0], 2) or est.shape != (psi.shape[0],):
        raise CalibrationError(
            f"need one tip (x, y) and one θ1 estimate per reading: {psi.shape}, {tips.shape}, {est.shape}"
        )
    theta = np.empty((psi.shape[0], 3))
    for k in range(psi.shape[0]):
        solution = chain.natural_ik(tips[k], float(est[k]), coupling=coupling)
        if not solution:
            raise CalibrationError(
                f"row {k + 1}: fingertip {tips[k] * 1000} mm is out of the finger's reach "
                f"({chain.reach_m * 1000:.1f} mm) for any θ1 near the estimate"
            )
        theta[k] = solution.theta_rad
    return TrainingPatterns(finger, psi, theta, source="measurements")
