"""Training patterns for the glove calibration (seed 000 §2.4, Table 1).

A pattern pairs one finger's two sensor readings (ψ1, ψ2) with the hand
model's angles (θ1, θ2, θ3). §2.4 builds them from a fingertip position
measured in the finger's plane: θ1 is estimated roughly, IK puts the tip on
the measured point, and the angles are adjusted for a "natural" look —
here :meth:`dexskill.hands.human.FingerChain.natural_ik`: the tip stays
exactly on the measured point and θ3 is kept as near (2/3)·θ2 as the
self-motion allows.

CSV columns (degrees): ``psi1_deg,psi2_deg,theta1_deg,theta2_deg,theta3_deg``;
lines starting with ``#`` are comments.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from importlib import resources
from io import StringIO
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from dexskill.core.errors import CalibrationError, ConfigError
from dexskill.hands.human import DIP_PIP_COUPLING, FingerChain, GloveFinger

FloatArray = NDArray[np.float64]

PATTERN_COLUMNS = ("psi1_deg", "psi2_deg", "theta1_deg", "theta2_deg", "theta3_deg")
MIN_PATTERNS = 10
"""Fewest patterns a calibration accepts: 5-fold cross-validation must leave ≥ 8 to train on."""

_DUPLICATE_TOL_RAD = np.deg2rad(1e-3)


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
        # Two rows with the same readings are either a copy (no information) or a contradiction.
        d = np.abs(psi[:, None, :] - psi[None, :, :]).max(axis=2)
        i, j = np.nonzero(np.triu(d <= _DUPLICATE_TOL_RAD, k=1))
        if i.size:
            raise CalibrationError(
                f"{where}: rows {int(i[0]) + 1} and {int(j[0]) + 1} have the same sensor readings; "
                "remove the duplicate"
            )
        psi.flags.writeable = False
        theta.flags.writeable = False
        object.__setattr__(self, "psi_rad", psi)
        object.__setattr__(self, "theta_rad", theta)

    def __len__(self) -> int:
        return int(self.psi_rad.shape[0])

    def subset(self, rows: NDArray[np.intp]) -> TrainingPatterns:
        """These rows, for cross-validation: already checked, so a fold may hold fewer than MIN_PATTERNS."""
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
        out = StringIO()
        writer = csv.writer(out, lineterminator="\n")
        writer.writerow(PATTERN_COLUMNS)
        for row in np.rad2deg(np.hstack([self.psi_rad, self.theta_rad])):
            writer.writerow([f"{v:.4f}" for v in row])
        return out.getvalue()


def parse_patterns_csv(
    text: str, *, finger: GloveFinger = GloveFinger.INDEX, where: str = "patterns"
) -> TrainingPatterns:
    """Patterns from CSV text; CalibrationError names a missing column or a bad row."""
    rows = [
        r for r in csv.reader(line for line in text.splitlines() if not line.lstrip().startswith("#")) if r
    ]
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


def read_patterns_csv(path: str | Path, *, finger: GloveFinger = GloveFinger.INDEX) -> TrainingPatterns:
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"patterns file {p} does not exist")
    return parse_patterns_csv(p.read_text(), finger=finger, where=str(p))


def table1_patterns() -> TrainingPatterns:
    """Seed 000 Table 1: the index finger's 20 patterns (how the OCR was read: the CSV's header)."""
    text = (resources.files("dexskill.data") / "glove" / "table1_index.csv").read_text()
    return parse_patterns_csv(text, finger=GloveFinger.INDEX, where="table1_index.csv")


def patterns_from_measurements(
    finger: GloveFinger,
    chain: FingerChain,
    psi_rad: FloatArray,
    tip_m: FloatArray,
    theta1_estimate_rad: FloatArray,
    *,
    coupling: float = DIP_PIP_COUPLING,
) -> TrainingPatterns:
    """§2.4's procedure: readings (n, 2), measured fingertips (n, 2) [m], rough θ1 (n,) → patterns.

    Each target is ``chain.natural_ik(tip, θ1_est)``; a tip the finger cannot
    reach raises CalibrationError naming the row.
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
