"""The sliding pen of seed 000 §3.2 and §4.2: four fingers hold a pen and slide one after another.

:class:`PenScenario` holds the pen, its contacts and the sliding schedule
(φ_i(t), eq. 15); :func:`solve_pen` solves the optimal intensities over a time
grid into a :class:`PenResult`. The pen's axis is x and gravity −y; fingers 1
and 4 touch the top, 2 and 3 the bottom. The geometry and the sliding are
derived in docs/experiments.md ("The pen").
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from dexskill.core.config import as_float
from dexskill.core.errors import ConfigError
from dexskill.grasp import (
    Contact,
    ContactLimits,
    ContactModel,
    GraspTrajectory,
    Method,
    SolveStatus,
    solve_trajectory,
    wrench_matrix_batch,
)
from dexskill.grasp.contact import check_mu

N_FINGERS = 4
# Per finger: which side of the pen (+1 top, −1 bottom) and the sign of x = side_x·φ.
_TOP_BOTTOM = np.array([1.0, -1.0, -1.0, 1.0])
_SIDE_X = np.array([-1.0, -1.0, 1.0, 1.0])
_T1 = np.array([1.0, 0.0, 0.0])
_T2 = np.array([0.0, 0.0, 1.0])


MAX_SIZE_M = 1.0
"""The largest pen radius, length or finger distance [m]."""
MIN_SIZE_M = 1e-3
"""The smallest pen radius or length [m]."""
MAX_FORCE_N = 1000.0
"""The largest weight or f0 [N] (about a 100 kg pen)."""
MAX_SPEED_M_S = 1.0
"""The fastest sliding speed [m/s]."""
MAX_TIME_S = 3600.0
"""The latest switching time and the longest time grid [s]."""
MIN_DT_S = 1e-4
"""The smallest time step [s]."""
MAX_SAMPLES = 100_000
"""The most samples of a time grid (each is one solve)."""


def _within(value: object, name: str, low: float, high: float, unit: str) -> float:
    """``value`` as a float in [low, high]; the message names ``pen <name>``."""
    return as_float(value, f"pen {name}", minimum=low, maximum=high, unit=unit)


@dataclass(frozen=True)
class PenScenario:
    """Parameters of the pen skill; defaults are the paper's (§4.2), in SI units.

    Args:
        mu: Coulomb coefficient [-].
        radius_m: pen radius r [m].
        weight_n: pen weight mg [N].
        f0_n: smallest normal force f0 [N] (eq. 17).
        l_m: initial distances l_i of fingers 1–4 from the centre of mass [m].
        alpha_m_s: sliding speeds α_i [m/s].
        t_switch_s: switching times t_0 … t_4 [s]; finger i slides in [t_{i−1}, t_i).
        duration_s: end of the time grid [s].
        length_m: pen length [m]; every contact must stay on the pen.
    """

    mu: float = 0.25
    radius_m: float = 0.01
    weight_n: float = 1.0
    f0_n: float = 0.1
    l_m: tuple[float, float, float, float] = (0.03, 0.02, 0.02, 0.03)
    alpha_m_s: tuple[float, float, float, float] = (0.01, 0.01, 0.01, 0.01)
    t_switch_s: tuple[float, float, float, float, float] = (0.0, 1.0, 2.0, 3.0, 4.0)
    duration_s: float = 4.5
    length_m: float = 0.10
    _direction: NDArray[np.float64] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "mu", check_mu(self.mu, "pen mu"))
        set_(self, "radius_m", _within(self.radius_m, "radius_m", MIN_SIZE_M, MAX_SIZE_M, "m"))
        set_(self, "length_m", _within(self.length_m, "length_m", MIN_SIZE_M, MAX_SIZE_M, "m"))
        set_(self, "duration_s", _within(self.duration_s, "duration_s", MIN_DT_S, MAX_TIME_S, "s"))
        set_(self, "weight_n", _within(self.weight_n, "weight_n", 0.0, MAX_FORCE_N, "N"))
        set_(self, "f0_n", _within(self.f0_n, "f0_n", 0.0, MAX_FORCE_N, "N"))
        for name, values, size, high, unit in (
            ("l_m", self.l_m, N_FINGERS, MAX_SIZE_M, "m"),
            ("alpha_m_s", self.alpha_m_s, N_FINGERS, MAX_SPEED_M_S, "m/s"),
            ("t_switch_s", self.t_switch_s, N_FINGERS + 1, MAX_TIME_S, "s"),
        ):
            if isinstance(values, str) or not isinstance(values, tuple | list) or len(values) != size:
                raise ConfigError(f"pen {name}: expected {size} numbers, got {values!r:.60}")
            checked = tuple(_within(v, f"{name}[{i}]", 0.0, high, unit) for i, v in enumerate(values))
            set_(self, name, checked)
        if np.any(np.diff(self.t_switch_s) < 0):
            raise ConfigError(f"pen t_switch_s: must not decrease, got {list(self.t_switch_s)}")
        # Sliding towards −x: fingers at x = −φ see φ grow, those at x = +φ see it shrink.
        object.__setattr__(self, "_direction", -_SIDE_X)
        x_end = _SIDE_X * self.phi(np.array([self.t_switch_s[-1]]))[0]
        half = self.length_m / 2.0
        if np.any(np.abs(x_end) > half + 1e-12) or np.any(np.abs(_SIDE_X * np.array(self.l_m)) > half):
            raise ConfigError(
                f"pen: a finger slides off the pen (contacts must stay within ±{half:g} m of the centre)"
            )

    @property
    def wrench(self) -> NDArray[np.float64]:
        """External wrench f = [0, −mg, 0, 0, 0, 0] (eq. 16)."""
        return np.array([0.0, -self.weight_n, 0.0, 0.0, 0.0, 0.0])

    def phi(self, t_s: NDArray[np.float64]) -> NDArray[np.float64]:
        r"""Distances φ_i(t) of the fingers from the centre of mass (eq. 15).

        .. math::

            \varphi_i(t) = l_i + d_i \, \alpha_i \, (\operatorname{clip}(t, t_{i-1}, t_i) - t_{i-1})

        with d_i = +1 for fingers 1 and 2 and −1 for 3 and 4.

        Args:
            t_s: times, shape (T,) [s].

        Returns:
            φ, shape (T, 4) [m].
        """
        t = np.asarray(t_s, dtype=float)[:, None]
        start = np.array(self.t_switch_s[:-1])
        stop = np.array(self.t_switch_s[1:])
        elapsed = np.clip(t, start, stop) - start
        return np.array(self.l_m) + self._direction * np.array(self.alpha_m_s) * elapsed

    def sliding_finger(self, t_s: float) -> int | None:
        """The finger sliding at a time.

        Args:
            t_s: the time [s].

        Returns:
            The finger (1–4) that slides at ``t_s``, or None when none does.
        """
        for i in range(N_FINGERS):
            if self.t_switch_s[i] <= t_s < self.t_switch_s[i + 1]:
                return i + 1
        return None

    def positions(self, t_s: NDArray[np.float64]) -> NDArray[np.float64]:
        """The contact points over time.

        Args:
            t_s: times, shape (T,) [s].

        Returns:
            Contact points in the pen frame, shape (T, 4, 3) [m].
        """
        phi = self.phi(t_s)
        p = np.zeros((*phi.shape, 3))
        p[..., 0] = _SIDE_X * phi
        p[..., 1] = _TOP_BOTTOM * self.radius_m
        return p

    def normals(self) -> NDArray[np.float64]:
        """Inward normals, shape (4, 3): down on the top fingers, up on the bottom ones."""
        n = np.zeros((N_FINGERS, 3))
        n[:, 1] = -_TOP_BOTTOM
        return n

    def slip(self) -> NDArray[np.float64]:
        """Slip of the pen relative to a sliding finger: +x (the finger moves −x)."""
        return np.array([1.0, 0.0, 0.0])

    def contacts_at(self, t_s: float) -> tuple[Contact, ...]:
        """The four contacts at a time, the sliding one with its slip.

        Args:
            t_s: the time [s].

        Returns:
            Fingers 1–4's contacts as `Contact` values.
        """
        p = self.positions(np.array([t_s]))[0]
        sliding = self.sliding_finger(t_s)
        return tuple(
            Contact(
                position=p[i],
                normal=self.normals()[i],
                model=ContactModel.POINT_FRICTION,
                mu=self.mu,
                tangents=(_T1, _T2),
                min_normal=self.f0_n,
                slip=self.slip() if sliding == i + 1 else None,
            )
            for i in range(N_FINGERS)
        )

    def wrench_matrices(self, t_s: NDArray[np.float64]) -> NDArray[np.float64]:
        """The grasp matrices W(t), from the contact geometry.

        Args:
            t_s: times, shape (T,) [s].

        Returns:
            W, shape (T, 6, 12).
        """
        models = [ContactModel.POINT_FRICTION] * N_FINGERS
        return wrench_matrix_batch(self.positions(t_s), self.normals(), _T1, _T2, models)

    def limits_at(self) -> Callable[[float], ContactLimits]:
        """Contact limits as a function of time (one object per sliding phase)."""
        cache: dict[int | None, ContactLimits] = {}

        def limits(t_s: float) -> ContactLimits:
            finger = self.sliding_finger(t_s)
            if finger not in cache:
                cache[finger] = ContactLimits.from_contacts(self.contacts_at(t_s))
            return cache[finger]

        return limits

    def time_grid(self, dt_s: float) -> NDArray[np.float64]:
        """Samples 0, dt, … up to ``duration_s`` inclusive.

        Args:
            dt_s: the time step [s], in [`MIN_DT_S`, `MAX_TIME_S`].

        Returns:
            The sample times, shape (T,) [s].

        Raises:
            ConfigError: ``dt_s`` out of range, or a grid of more than `MAX_SAMPLES` samples.
        """
        dt_s = _within(dt_s, "dt", MIN_DT_S, MAX_TIME_S, "s")
        count = int(np.floor(self.duration_s / dt_s + 1e-9)) + 1
        if count > MAX_SAMPLES:
            raise ConfigError(
                f"pen dt: {dt_s:g} s over {self.duration_s:g} s gives {count} samples; "
                f"at most {MAX_SAMPLES} (raise dt or shorten the duration)"
            )
        return np.round(np.arange(count) * dt_s, 12)


@dataclass(frozen=True, eq=False)
class PenResult:
    """The pen skill over time: the trajectory plus φ(t) and the sliding finger."""

    scenario: PenScenario
    trajectory: GraspTrajectory
    phi_m: NDArray[np.float64]
    sliding: tuple[int | None, ...]

    def to_json(self) -> dict[str, object]:
        """The document printed by ``dexskill pen --json`` (SI units)."""
        tr = self.trajectory
        return {
            "t": tr.t_s.tolist(),
            "c": [_nan_to_none(row) for row in tr.c],
            "phi": self.phi_m.tolist(),
            "sliding": list(self.sliding),
            "total_normal": _nan_to_none(tr.total_normal),
            "residual": _nan_to_none(tr.residual),
            "status": [s.value for s in tr.status],
        }


def _nan_to_none(values: NDArray[np.float64]) -> list[float | None]:
    return [None if not np.isfinite(v) else float(v) for v in values]


def solve_pen(
    scenario: PenScenario,
    *,
    method: Method = Method.LP,
    dt_s: float = 0.01,
    facets: int | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> PenResult:
    """The optimal intensities c1…c12 over the time grid (fig. 12).

    Args:
        scenario: the pen and its sliding schedule.
        method: the solver (LP or SOCP).
        dt_s: the time step of the grid [s].
        facets: LP only: an inscribed pyramid of this many facets instead of the paper's bounds.
        progress: called with (samples done, samples in all) as the solve goes.

    Returns:
        The trajectory with φ(t) and the sliding finger at every sample.

    Raises:
        ConfigError: ``dt_s`` out of range or a grid too long (:meth:`PenScenario.time_grid`).
    """
    t = scenario.time_grid(dt_s)
    trajectory = solve_trajectory(
        t,
        scenario.wrench_matrices(t),
        scenario.wrench,
        scenario.limits_at(),
        method=method,
        facets=facets,
        progress=progress,
    )
    return PenResult(
        scenario=scenario,
        trajectory=trajectory,
        phi_m=scenario.phi(t),
        sliding=tuple(scenario.sliding_finger(float(x)) for x in t),
    )


def infeasible_samples(result: PenResult) -> list[float]:
    """The samples at which no intensities satisfy the limits.

    Args:
        result: a solved pen run.

    Returns:
        Their times [s].
    """
    tr = result.trajectory
    return [float(t) for t, s in zip(tr.t_s, tr.status, strict=True) if s is not SolveStatus.OPTIMAL]
