"""A rotation run's record: its samples, its phases and the metrics computed from them.

:func:`dexskill.experiments.inhand_rotation.run_rotation` fills a :class:`RotationRun`;
the CLI, the plots and the regression goldens read it.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import Enum
from typing import Any

import numpy as np

from dexskill.control import REGULATED_FINGERS, ForceRegulation, GraspStatus
from dexskill.control.direction import Direction
from dexskill.control.virtual_contact import StepStatus


@dataclass
class Sample:
    """One controller-rate sample of the whole run (every stage)."""

    time_s: float
    stage: str
    q_command: np.ndarray
    q_measured: np.ndarray
    forces_n: np.ndarray  # index, middle, thumb
    true_angle_rad: float
    estimated_angle_rad: float
    epsilon: float = float("nan")
    friction_margin_n: float = float("nan")
    status: str = ""
    object_quat: np.ndarray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0, 0.0]))
    true_forces_n: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))  # simulator, per pad
    force_floor_n: float = float("nan")
    force_targets_n: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    """Each finger's force target this iteration [N] (the thumb's online statics estimate where the
    regulation asks for one); NaN outside the controller's iterations."""
    saturated: np.ndarray = field(default_factory=lambda: np.zeros(3, dtype=bool))
    """Whether a pressed texel of each pad is at full scale (`dexskill.devices.tactile.FULL_SCALE_COUNTS`)."""


class PhaseLimit(Enum):
    """What ended a phase: the limit the controller hit, or the run's own end."""

    ITERATIONS = "iterations"  # the phase's iteration count ran out
    ITERATION_CAP = "iteration-cap"  # an until-limit phase ran out of iterations first
    PAD_EDGE = "pad-edge"  # a contact reached the edge of its pad's sensing area
    WORKSPACE = "workspace"  # a finger's point left its in-plane workspace (joint or reach limit)
    WEAK_GRIP = "weak-grip"  # a finger's force sank too far below its target to turn on
    CONTACT_LOST = "contact-lost"  # a finger's touch stayed below the contact floor
    OBJECT_LOST = "object-lost"  # the simulator's truth: the object left the hand
    COMMAND = "command"  # a live command changed the direction
    QUIT = "quit"  # the live commands ended


@dataclass
class PhaseResult:
    """One protocol phase: its direction, iterations, what ended it, and the object's true and
    estimated angles [rad] at its start and end.

    ``ended_by`` says it in words; ``limit`` and ``limit_fingers`` name the limit and the fingers
    that hit it (none for a count, a command, a quit or a lost object)."""

    direction: Direction
    iterations: int = 0
    ended_by: str = ""
    limit: PhaseLimit | None = None
    limit_fingers: tuple[str, ...] = ()
    start_angle_rad: float = 0.0
    end_angle_rad: float = 0.0
    start_estimate_rad: float = 0.0
    end_estimate_rad: float = 0.0

    @property
    def rotation_deg(self) -> float:
        """The object's true turn over the phase [deg]."""
        return float(np.degrees(self.end_angle_rad - self.start_angle_rad))

    @property
    def estimated_rotation_deg(self) -> float:
        """The tactile estimate's turn over the phase [deg]."""
        return float(np.degrees(self.end_estimate_rad - self.start_estimate_rad))


@dataclass
class RotationRun:
    """Everything a run produced: samples for the plots, phases and metrics."""

    object_name: str
    grasp_status: str
    samples: list[Sample] = field(default_factory=list)
    phases: list[PhaseResult] = field(default_factory=list)
    dropped: bool = False
    lost_at_s: float | None = None
    lost_detected_at_s: float | None = None
    slip_m: np.ndarray = field(default_factory=lambda: np.zeros(3))
    message: str = ""
    force_targets_n: np.ndarray = field(default_factory=lambda: np.array(ForceRegulation().targets_n))
    """F_d of index, middle and thumb [N], from the run's :class:`ForceRegulation`."""
    plan: dict[str, Any] | None = None
    """The planned grasp's figures (``epsilon``, ``statics_floor_n``, ``cached``) when the setup was
    planned; None for a shipped object's hand-searched setup or a setup given by the caller."""
    _metrics: dict[str, Any] | None = field(default=None, init=False, repr=False, compare=False)

    @property
    def grasped(self) -> bool:
        """Whether the closing routine grasped the object."""
        return self.grasp_status == GraspStatus.GRASPED.value

    def rotating(self) -> list[Sample]:
        """The samples of the iterations that turned the object (stages ``cw`` and ``ccw``)."""
        return [s for s in self.samples if s.stage in ("cw", "ccw") and s.status == StepStatus.MOVED.value]

    def to_json(self) -> dict[str, Any]:
        """The document printed by ``dexskill rotate --json``: the headline of :meth:`metrics`.

        The object, whether it was dropped, per phase its direction, iterations,
        true and estimated turn [deg] and what ended it, the force errors [N] and the
        largest estimate error [deg]; ``message`` when the run could not grasp or
        had something to say.
        """
        m = self.metrics()
        keys = ("object", "dropped", "phases", "force_error_rms_n", "force_error_max_n")
        doc = {k: m[k] for k in (*keys, "max_estimate_error_deg")}
        phase_keys = (
            "direction",
            "iterations",
            "rotation_deg",
            "estimated_rotation_deg",
            "ended_by",
            "limit",
            "limit_fingers",
        )
        doc["phases"] = [{k: p[k] for k in phase_keys} for p in m["phases"]]
        for key in PER_FINGER_FORCE_KEYS:
            doc[key] = m[key]
        doc["plan"] = self.plan
        if not self.grasped or self.message:
            doc["message"] = self.message
        return doc

    def metrics(self) -> dict[str, Any]:
        """The headline of :meth:`to_json` and the longer metrics (turn per iteration, slip, grasp health).

        Computed once, at the first call, from the finished run; each call returns its own copy.
        """
        if self._metrics is None:
            self._metrics = self._compute_metrics()
        return copy.deepcopy(self._metrics)

    def _compute_metrics(self) -> dict[str, Any]:
        rot = self.rotating()
        errors = np.array([s.forces_n for s in rot]) - self.force_targets_n if rot else np.zeros((0, 3))
        true_errors = (
            np.array([s.true_forces_n for s in rot]) - self.force_targets_n if rot else np.zeros((0, 3))
        )
        floors = np.array([s.force_floor_n for s in rot])
        own = self._against_own_targets(rot)
        names = [f.label for f in REGULATED_FINGERS]

        def per_finger(values: np.ndarray) -> dict[str, float]:
            return {n: float(v) for n, v in zip(names, values, strict=True)}

        # Once the object is lost the truth runs away from any estimate: judge the estimate until then.
        until = min(t for t in (self.lost_at_s, self.lost_detected_at_s, np.inf) if t is not None)
        est_error = [
            abs(s.estimated_angle_rad - s.true_angle_rad)
            for s in self.samples
            if np.isfinite(s.estimated_angle_rad) and s.time_s < until and s.stage != "release"
        ]
        nan3 = np.full(3, np.nan)
        return {
            "object": self.object_name,
            "grasp": self.grasp_status,
            "dropped": self.dropped,
            "message": self.message,
            "phases": [
                {
                    "direction": p.direction.name.lower(),
                    "iterations": p.iterations,
                    "rotation_deg": p.rotation_deg,
                    "estimated_rotation_deg": p.estimated_rotation_deg,
                    "rotation_per_iteration_deg": p.rotation_deg / p.iterations if p.iterations else 0.0,
                    "ended_by": p.ended_by,
                    "limit": p.limit.value if p.limit is not None else None,
                    "limit_fingers": list(p.limit_fingers),
                }
                for p in self.phases
            ],
            "force_error_mean_n": per_finger(errors.mean(axis=0) if len(rot) else nan3),
            "force_error_rms_n": per_finger(np.sqrt((errors**2).mean(axis=0)) if len(rot) else nan3),
            "force_error_max_n": per_finger(np.abs(errors).max(axis=0) if len(rot) else nan3),
            "force_targets_n": per_finger(self.force_targets_n),
            "true_force_error_rms_n": per_finger(
                np.sqrt((true_errors**2).mean(axis=0)) if len(rot) else nan3
            ),
            "true_force_error_max_n": per_finger(np.abs(true_errors).max(axis=0) if len(rot) else nan3),
            "force_floor_n": _floor_summary(floors),
            "max_estimate_error_deg": float(np.degrees(max(est_error))) if est_error else float("nan"),
            "slip_mm": per_finger(self.slip_m * 1000.0),
            "lost_at_s": self.lost_at_s,
            "lost_detected_at_s": self.lost_detected_at_s,
            "min_epsilon": _nanmin([s.epsilon for s in rot]),
            "min_friction_margin_n": _nanmin([s.friction_margin_n for s in rot]),
            **{key: per_finger(values) for key, values in own.items()},
        }

    def _against_own_targets(self, rot: list[Sample]) -> dict[str, np.ndarray]:
        """Per finger, while rotating: the mean target, the true normal force against its own target,
        the tactile sum against the true force, and the share of iterations with a saturated texel."""
        if not rot:
            return dict.fromkeys(PER_FINGER_FORCE_KEYS, np.full(3, np.nan))
        targets = np.array([s.force_targets_n for s in rot])
        true = np.array([s.true_forces_n for s in rot])
        tactile = np.array([s.forces_n for s in rot])
        error = true - targets
        return {
            "force_target_n": targets.mean(axis=0),
            "force_error_vs_target_rms_n": np.sqrt((error**2).mean(axis=0)),
            "force_error_vs_target_max_n": np.abs(error).max(axis=0),
            "tactile_vs_true_rms_n": np.sqrt(((tactile - true) ** 2).mean(axis=0)),
            "saturated_fraction": np.array([s.saturated for s in rot], dtype=float).mean(axis=0),
        }


PER_FINGER_FORCE_KEYS = (
    "force_target_n",
    "force_error_vs_target_rms_n",
    "force_error_vs_target_max_n",
    "tactile_vs_true_rms_n",
    "saturated_fraction",
)
"""The per-finger force figures of :meth:`RotationRun.metrics` judged against each finger's own
target (index, middle, thumb), all while rotating; also in :meth:`RotationRun.to_json`."""


def _floor_summary(floors: np.ndarray) -> dict[str, float]:
    """What statics allowed while rotating, one floor per rotating sample.

    Each floor is :func:`dexskill.experiments.statics.force_floor` at that sample.

    ``median`` and ``max`` of the solved floors; ``rms_bound``: on these contacts no
    set of balanced forces gives every finger an RMS error below it, since at each
    iteration the squared errors of the three fingers add up to at least the floor
    squared (a sample without a solved floor counts as 0, which keeps it a bound);
    ``unsolved``: samples without one (a pad without touch, or the LP failed).
    """
    solved = floors[np.isfinite(floors)]
    if not solved.size:
        nan = float("nan")
        return {"median": nan, "max": nan, "rms_bound": nan, "unsolved": int(floors.size)}
    return {
        "median": float(np.median(solved)),
        "max": float(solved.max()),
        "rms_bound": float(np.sqrt(np.sum(solved**2) / (3.0 * floors.size))),
        "unsolved": int(floors.size - solved.size),
    }


def _nanmin(values: Sequence[float]) -> float:
    arr = np.array(values, dtype=float)
    return float(np.nanmin(arr)) if arr.size and np.any(np.isfinite(arr)) else float("nan")
