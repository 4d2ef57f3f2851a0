"""Online recognition of the operator's intent: a posterior over skills and "unknown", and each skill's phase.

Each skill's :class:`~dexskill.skills.motion_model.MotionModel` is a left-to-right hidden
Markov chain over its knots of normalised time: per sample the phase stays, advances one
knot or two, at the rate the skill's duration gives, and the features are Gaussian about
the knot's mean (the one the operator's hand length predicts) with its spread. Each skill
is filtered at three speeds and three amplitudes, and its evidence is their mixture; the
log evidences, tempered for the samples' correlation, give the posterior. "Unknown" is a
filler model that fits every sample as the leading skill would at an RMS error of
``floor_z`` spreads per feature: it gains while the best skill fits worse than that.
Every skill is filtered on its own, so adding one retrains nothing. With the scene's object
set, only the skills that fit it (`fits_scene`) are candidates. docs/assistant.md gives
the method's figures.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dexskill.core.errors import ConfigError
from dexskill.sim.objects import ObjectSpec
from dexskill.skills.motion_model import N_FEATURES, SIGMA_FLOOR_RAD, MotionModel
from dexskill.skills.recognise_kernel import forward_step
from dexskill.skills.scene import fits_scene

FloatArray = NDArray[np.float64]

UNKNOWN = "unknown"
"""The posterior's name for a motion no known skill explains."""

_LOG_2PI = float(np.log(2.0 * np.pi))


@dataclass(frozen=True)
class RecogniserConfig:
    """The recogniser's settings (docs/assistant.md says how they were chosen).

    Attributes:
        correlation_s: the time over which samples count as one piece of evidence [s]: a
            sample's log likelihood is weighted by sample period / correlation_s.
        z_clip: a sample's squared normalised error is capped at features × z_clip² (one wild
            sample does not veto a skill).
        floor_z: the RMS error per feature [σ] at which the filler fits as well as the leading
            skill: a motion the leading skill fits worse than this counts towards "unknown".
        prior_unknown: the prior of "unknown" [-]; the skills share the rest.
        skip_fraction: of the expected advance per sample, the part made as a two-knot skip [-].
        spread_scale: the knots' spreads are scaled by this [-].
        speeds: the performance speeds each skill is filtered at, against its demonstrations' [-].
        amplitudes: the amplitudes it is filtered at [-]: how far the posture goes from the start
            against the demonstrations; a skill's evidence is the mixture over amplitude and speed.
        start_offset_rad: the spread [rad] of an operator's own offset from a skill's postures
            (a calibration's bias, a habit): the first sample's departure from each skill's start
            is taken as that offset, shrunk by offset² / (offset² + the start's spread²), and
            carried through the skill; 0 compares postures as they are.
    """

    correlation_s: float = 0.1
    z_clip: float = 4.0
    floor_z: float = 1.2
    prior_unknown: float = 0.1
    skip_fraction: float = 0.15
    spread_scale: float = 1.0
    speeds: tuple[float, ...] = (0.75, 1.0, 1.35)
    amplitudes: tuple[float, ...] = (0.93, 1.0, 1.07)
    start_offset_rad: float = 0.06

    def __post_init__(self) -> None:
        checks = {
            "correlation_s": self.correlation_s > 0,
            "z_clip": self.z_clip > 0,
            "floor_z": self.floor_z > 0,
            "prior_unknown": 0 < self.prior_unknown < 1,
            "skip_fraction": 0 <= self.skip_fraction < 0.5,
            "spread_scale": self.spread_scale > 0,
            "start_offset_rad": 0 <= self.start_offset_rad < 1,
        }
        bad = [name for name, ok in checks.items() if not ok or not np.isfinite(getattr(self, name))]
        for name in ("speeds", "amplitudes"):
            values = getattr(self, name)
            if not values or not all(0 < v < 10 for v in values):
                bad.insert(0, name)
        if bad:
            raise ConfigError(f"recogniser setting {bad[0]} = {getattr(self, bad[0])!r} is out of range")


@dataclass(frozen=True)
class Estimate:
    """The recogniser's belief after one sample.

    Attributes:
        t_s: the sample's time [s].
        names: the known skills, in the posterior's order.
        posterior: P(skill | motion so far) per name, then P(unknown), (len(names) + 1,).
        phase: each skill's expected phase s ∈ [0, 1], (len(names),).
    """

    t_s: float
    names: tuple[str, ...]
    posterior: FloatArray
    phase: FloatArray

    @property
    def unknown(self) -> float:
        """P(unknown)."""
        return float(self.posterior[-1])

    @property
    def top(self) -> str | None:
        """The most probable known skill (None with no skills)."""
        if not self.names or not self.posterior[:-1].max() > 0:
            return None  # no skill fits the scene's object
        return self.names[int(np.argmax(self.posterior[:-1]))]

    @property
    def top_probability(self) -> float:
        """Its posterior (0 with no skills)."""
        return float(self.posterior[:-1].max()) if self.names else 0.0

    def phase_of(self, name: str) -> float:
        """A skill's phase estimate.

        Args:
            name: the skill.

        Returns:
            s ∈ [0, 1].
        """
        return float(self.phase[self.names.index(name)])

    def ranked(self, n: int = 3) -> list[tuple[str, float, float]]:
        """The ``n`` most probable skills.

        Args:
            n: how many.

        Returns:
            (name, posterior, phase) tuples, most probable first.
        """
        order = np.argsort(-self.posterior[:-1])[:n]
        return [(self.names[i], float(self.posterior[i]), float(self.phase[i])) for i in order]

    def to_json(self) -> dict[str, Any]:
        """The estimate as plain values."""
        return {
            "t_s": self.t_s,
            "posterior": {n: float(p) for n, p in zip(self.names, self.posterior, strict=False)}
            | {UNKNOWN: self.unknown},
            "phase": {n: float(s) for n, s in zip(self.names, self.phase, strict=True)},
        }


@dataclass
class _Bank:
    """The stacked models, for one vectorised update.

    ``start`` (skills, 1, features): each motion's first knot; ``inv_sigma`` and ``shape``
    (skills, knots, features): the inverse spreads and the knots' departure from the start
    in spreads; ``shape_norm`` (skills, knots): its squared norm; ``log_norm`` (skills, knots):
    the Gaussians' normalisers; ``duration_s`` (skills,).
    """

    names: list[str] = field(default_factory=list)
    start: FloatArray = field(default_factory=lambda: np.zeros((0, 1, N_FEATURES)))
    inv_sigma: FloatArray = field(default_factory=lambda: np.zeros((0, 2, N_FEATURES)))
    shape: FloatArray = field(default_factory=lambda: np.zeros((0, 2, N_FEATURES)))
    shape_norm: FloatArray = field(default_factory=lambda: np.zeros((0, 2)))
    amplitudes: FloatArray = field(default_factory=lambda: np.ones(1))
    log_norm: FloatArray = field(default_factory=lambda: np.zeros((0, 2)))
    duration_s: FloatArray = field(default_factory=lambda: np.zeros(0))
    mean_log_norm: FloatArray = field(default_factory=lambda: np.zeros(0))


class Recogniser:
    """Watches a feature stream and keeps the posterior over skills and "unknown" (module docstring).

    Args:
        models: name → the skill's motion model; all on the same number of knots.
        config: the settings.
        hand_length_m: the operator's hand length [m]: each skill's motion is then the one its
            demonstrators' hands predict for it (:meth:`MotionModel.for_hand`); None: their mean.
        objects: name → the object the skill was demonstrated on (`skill_objects`); a skill
            missing here, or None, fits every scene.

    Raises:
        ConfigError: models on different numbers of knots.
    """

    def __init__(
        self,
        models: Mapping[str, MotionModel],
        config: RecogniserConfig | None = None,
        *,
        hand_length_m: float | None = None,
        objects: Mapping[str, ObjectSpec | None] | None = None,
    ) -> None:
        self.config = config or RecogniserConfig()
        self.hand_length_m = hand_length_m
        self._objects: dict[str, ObjectSpec | None] = dict(objects or {})
        self._scene: ObjectSpec | None = None
        self._candidate: NDArray[np.bool_] = np.zeros(0, dtype=bool)
        self._x0: FloatArray | None = None  # the performance's first sample, once seen
        self._bank = _Bank()
        self._models: dict[str, MotionModel] = {}
        self._alpha: FloatArray = np.zeros((0, 0, 0))
        self._log_evidence: FloatArray = np.zeros((0, 0))
        self._log_unknown = 0.0
        for name, model in models.items():
            self._models[name] = model
        self._rebuild()
        self.reset()

    @property
    def names(self) -> tuple[str, ...]:
        """The known skills, in the posterior's order."""
        return tuple(self._bank.names)

    @property
    def scene(self) -> ObjectSpec | None:
        """The object in the operator's hand (None: none known, and every skill is a candidate)."""
        return self._scene

    def set_scene(self, scene: ObjectSpec | None) -> None:
        """Recognise among the skills that fit this object from now on (`fits_scene`).

        Args:
            scene: the object in the scene; None makes every skill a candidate.
        """
        self._scene = scene
        self._candidate = np.array(
            [fits_scene(self._objects.get(n), scene) for n in self._bank.names], dtype=bool
        )

    @property
    def candidates(self) -> tuple[str, ...]:
        """The skills that fit the scene's object, in the posterior's order."""
        return tuple(n for n, c in zip(self._bank.names, self._candidate, strict=True) if c)

    def model(self, name: str) -> MotionModel:
        """A known skill's motion model.

        Args:
            name: the skill.

        Returns:
            Its model.

        Raises:
            ConfigError: not a known skill.
        """
        if name not in self._models:
            raise ConfigError(
                f"the recogniser knows no skill {name!r}; known: {', '.join(self.names) or 'none'}"
            )
        return self._models[name]

    def add(self, name: str, model: MotionModel, obj: ObjectSpec | None = None) -> None:
        """Know one more skill (or replace one), keeping what was seen of the current motion.

        The new skill's filter starts at its first knot with the evidence of the best-explained
        skill so far, so that it wins only if it explains the samples to come better.

        Args:
            name: the skill.
            model: its motion model.
            obj: the object it was demonstrated on; None: the scene's (a skill learned now).
        """
        old_names = list(self._bank.names)
        old_alpha, old_evidence = self._alpha, self._log_evidence
        self._models[name] = model
        self._objects[name] = obj if obj is not None else self._scene
        self._rebuild()
        k, n_speeds, n = self._alpha_shape()
        start = float(old_evidence.max()) if old_names else self._log_unknown
        alpha = np.tile(_start(n), (k, n_speeds, 1))
        evidence = np.full((k, n_speeds), start)
        for i, other in enumerate(self._bank.names):
            if other in old_names and other != name:
                alpha[i] = old_alpha[old_names.index(other)]
                evidence[i] = old_evidence[old_names.index(other)]
        self._alpha, self._log_evidence = alpha, evidence

    def remove(self, name: str) -> None:
        """Forget a skill.

        Args:
            name: the skill.

        Raises:
            ConfigError: not a known skill.
        """
        self.model(name)
        keep = [i for i, n in enumerate(self._bank.names) if n != name]
        del self._models[name]
        self._objects.pop(name, None)
        self._rebuild()
        self._alpha = self._alpha[keep]
        self._log_evidence = self._log_evidence[keep]

    def _rebuild(self) -> None:
        names = list(self._models)
        knots = {m.mean.shape[0] for m in self._models.values()}
        if len(knots) > 1:
            raise ConfigError(f"the skills' motion models have different numbers of knots: {sorted(knots)}")
        n_knots = knots.pop() if knots else 2
        scale = self.config.spread_scale
        if names:
            fits = [self._fit(self._models[n]) for n in names]
            mean = np.stack([f[0] for f in fits])
            sigma = np.sqrt(np.stack([f[1] for f in fits]) + SIGMA_FLOOR_RAD**2) * scale
        else:
            sigma = np.ones((0, n_knots, N_FEATURES))
            mean = np.zeros((0, n_knots, N_FEATURES))
        inv_sigma = 1.0 / sigma
        start = mean[:, :1, :]
        shape = (mean - start) * inv_sigma
        self._bank = _Bank(
            names,
            start,
            inv_sigma,
            shape,
            np.einsum("knd,knd->kn", shape, shape),
            np.asarray(self.config.amplitudes, dtype=float),
            -np.log(sigma).sum(axis=2) - 0.5 * N_FEATURES * _LOG_2PI,
            np.array([self._models[n].duration_s for n in names]),
        )
        self._rate_cache: tuple[float, FloatArray, FloatArray] | None = None
        self._bank.mean_log_norm = self._bank.log_norm.mean(axis=1)
        self.set_scene(self._scene)
        self._offset_start(self._x0)

    def _offset_start(self, x0: FloatArray | None) -> None:
        """Each skill's start as this operator's: moved towards the first sample ``x0`` (None: as stored)."""
        self._x0 = x0
        tau = self.config.start_offset_rad
        if x0 is None or tau == 0.0 or not self._bank.names:
            self._start = self._bank.start
            return
        spread = 1.0 / self._bank.inv_sigma[:, :1, :]
        shrink = tau**2 / (tau**2 + spread**2)
        self._start = self._bank.start + shrink * (x0[None, None, :] - self._bank.start)

    def _fit(self, model: MotionModel) -> tuple[FloatArray, FloatArray]:
        if self.hand_length_m is None:
            return model.mean, model.var
        return model.for_hand(self.hand_length_m)

    def _rates(self, dt: float) -> tuple[FloatArray, FloatArray]:
        """Per chain the chance of a one-knot and a two-knot advance in ``dt``, (skills, hypotheses)."""
        if self._rate_cache is not None and self._rate_cache[0] == dt:
            return self._rate_cache[1], self._rate_cache[2]
        cfg, bank = self.config, self._bank
        n = bank.log_norm.shape[1]
        speeds = np.tile(np.asarray(cfg.speeds), len(cfg.amplitudes))
        rate = np.minimum(0.9, dt * (n - 1) * speeds[None, :] / bank.duration_s[:, None])
        two = cfg.skip_fraction * rate
        one = rate - 2.0 * two
        self._rate_cache = (dt, one, two)
        return one, two

    def _alpha_shape(self) -> tuple[int, int, int]:
        """Skills, hypotheses (amplitude × speed) per skill, knots."""
        cfg = self.config
        return len(self._bank.names), len(cfg.amplitudes) * len(cfg.speeds), self._bank.log_norm.shape[1]

    def reset(self) -> None:
        """Start watching a new motion: every phase at 0, the priors restored."""
        k, n_speeds, n = self._alpha_shape()
        self._alpha = np.tile(_start(n), (k, n_speeds, 1))
        self._log_evidence = np.zeros((k, n_speeds))
        self._log_unknown = 0.0
        self._last_t_s: float | None = None
        self._offset_start(None)

    def update(self, t_s: float, x: FloatArray) -> Estimate:
        """Take one sample.

        Args:
            t_s: its time [s]; the period to the last sample sets the phase's advance.
            x: its features, (:data:`~dexskill.skills.motion_model.N_FEATURES`,), finite.

        Returns:
            The belief after it.

        Raises:
            ConfigError: features of the wrong shape or not finite, or time going back.
        """
        x = np.asarray(x, dtype=float)
        if x.shape != (N_FEATURES,) or not np.all(np.isfinite(x)):
            raise ConfigError(f"a recogniser sample needs {N_FEATURES} finite features, got {x}")
        if self._last_t_s is None:
            self._offset_start(x)
        dt = 0.01 if self._last_t_s is None else t_s - self._last_t_s
        if dt <= 0:
            raise ConfigError(f"recogniser samples must move forward in time ({t_s} after {self._last_t_s})")
        self._last_t_s = t_s
        bank, cfg = self._bank, self.config
        weight = min(1.0, dt / cfg.correlation_s)
        skill_evidence: FloatArray | None = None
        if bank.names:
            one, two = self._rates(dt)
            increment = np.empty(self._log_evidence.shape)
            forward_step(
                x,
                self._start,
                bank.inv_sigma,
                bank.shape,
                bank.shape_norm,
                bank.log_norm,
                bank.amplitudes,
                len(cfg.speeds),
                one,
                two,
                N_FEATURES * cfg.z_clip**2,
                self._alpha,
                increment,
            )
            self._log_evidence += weight * increment
            skill_evidence = self._skill_evidence()
        if skill_evidence is not None and self._candidate.any():
            # The filler fits as the leading skill would at an RMS error of floor_z per feature.
            leader = int(np.argmax(skill_evidence))
            filler = float(bank.mean_log_norm[leader]) - 0.5 * N_FEATURES * cfg.floor_z**2
        else:
            filler = 0.0  # nothing to compare with: "unknown" is all there is
        self._log_unknown += weight * filler
        return self._estimate(t_s, skill_evidence)

    def _skill_evidence(self) -> FloatArray:
        """Each skill's log evidence: the mean of its hypotheses' likelihoods, (skills,); −∞ off the scene."""
        ev = self._log_evidence
        best = ev.max(axis=1)
        evidence = best + np.log(np.exp(ev - best[:, None]).mean(axis=1))
        return np.where(self._candidate, evidence, -np.inf)

    def _estimate(self, t_s: float, skill_evidence: FloatArray | None) -> Estimate:
        """The belief, from each skill's log evidence (None with no skills)."""
        k, _n_speeds, n = self._alpha_shape()
        if k == 0 or skill_evidence is None:
            return Estimate(t_s, (), np.array([1.0]), np.zeros(0))
        ev = self._log_evidence
        share = (1.0 - self.config.prior_unknown) / max(1, int(self._candidate.sum()))
        prior = np.log(np.append(np.full(k, share), self.config.prior_unknown))
        logp = prior + np.append(skill_evidence, self._log_unknown)
        p = np.exp(logp - logp.max())
        which = ev.argmax(axis=1)
        phase = self._alpha[np.arange(k), which] @ np.linspace(0.0, 1.0, n)
        return Estimate(t_s, tuple(self._bank.names), p / p.sum(), phase)


def _start(n: int) -> FloatArray:
    alpha = np.zeros(n)
    alpha[0] = 1.0
    return alpha
