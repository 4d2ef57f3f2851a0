"""The skill value of seed 000 §3: what a demonstration leaves once the hand is taken away.

A :class:`Skill` is object-centric: the object's path relative to its start, the contacts
on it (their finger's role, point and inward normal in the object frame, state per phase,
friction), the external wrench, and W(t), G(t), c(t) from :mod:`dexskill.grasp`. Arrays
are sampled on ``t_s``; :meth:`Skill.at` evaluates any instant between samples.
docs/skills.md describes the model and its arrays.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import make_interp_spline
from scipy.spatial.transform import Rotation, RotationSpline

from dexskill.core.config import as_float
from dexskill.core.errors import ConfigError, StoreError
from dexskill.grasp import ContactModel, grip_transforms
from dexskill.skills.phases import (
    ContactState,
    Phase,
    PhaseContact,
    RestContact,
    RestSource,
    Role,
    SkillContact,
    slip_per_sample,
    tangent_frames,
)

if TYPE_CHECKING:
    from dexskill.skills.forces import RestTracks

FloatArray = NDArray[np.float64]

_REST_ARRAYS: tuple[tuple[str, tuple[int, ...], type], ...] = (
    ("rest_points_obj", (3,), np.float64),
    ("rest_normals_obj", (3,), np.float64),
    ("rest_state_codes", (), np.uint8),
    ("rest_slip_obj", (3,), np.float64),
    ("rest_c", (3,), np.float64),
)
"""A skill's rest-contact arrays: name, trailing shape after (n, r), dtype."""

_REST_PARTS = ("rest_points_obj", "rest_normals_obj", "rest_state_codes", "rest_slip_obj", "rest_c")
"""The rest arrays a skill's parts keep: all of them, a rest's slip varying within a phase."""

SKILL_FORMAT = 1
"""The version of the parts a skill writes (:meth:`Skill.to_parts`)."""


@dataclass(frozen=True)
class SkillInstant:
    """A skill evaluated at one time (:meth:`Skill.at`); contacts are the phase's, in its order.

    Attributes:
        t_s: the time [s].
        object_pos_m: the object's position relative to its start, start frame [m] (3,).
        object_quat: its orientation relative to the start (w, x, y, z) (4,).
        phase: the phase at ``t_s``.
        points_obj: the phase's contact points, object frame [m] (k, 3).
        normals_obj: their inward unit normals (k, 3).
        c: their intensities, normal then two tangents per contact [N] (k, 3); NaN where
            the sample was infeasible.
        wrench_obj: the external wrench on the object, object frame [N, N·m] (6,).
    """

    t_s: float
    object_pos_m: FloatArray
    object_quat: FloatArray
    phase: Phase
    points_obj: FloatArray
    normals_obj: FloatArray
    c: FloatArray
    wrench_obj: FloatArray


@dataclass(frozen=True, eq=False)
class Skill:
    """A manipulation skill, independent of the hand that showed it.

    Per-sample arrays have ``n`` rows on ``t_s`` and ``k`` contact tracks:

    Attributes:
        t_s: sample times from 0 [s] (n,).
        object_pos_m: object position relative to its start, in the start frame [m] (n, 3).
        object_quat: object orientation relative to its start, w x y z (n, 4).
        contacts: the k contact tracks.
        active: whether each track touches (n, k).
        points_obj: contact points, object frame [m] (n, k, 3); NaN where not touching.
        normals_obj: inward unit normals, object frame (n, k, 3); NaN where not touching.
        state_codes: :attr:`ContactState.code` per sample and track (n, k), 0 without contact.
        slip_obj: unit slip directions where sliding, NaN elsewhere (n, k, 3).
        wrench_obj: external wrench on the object, object frame, about its origin (n, 6);
            ``W c = −f``.
        c: intensities per track, normal then tangents t1, t2 [N] (n, k, 3); NaN where not
            touching or infeasible.
        tangents_obj: the tangents t1, t2 of each contact (n, k, 2, 3).
        phases: the phases in time order, covering [0, duration].
        f0_n: the smallest normal force of a touching contact [N].
        mass_kg: the object's mass, None where unknown.
        provenance: where the skill came from (recording, episode, user, hand, calibration).
        name: the skill's name.
        rests: the r rest contacts (the palm, a support), role supporting; they make no phases.
        rest_points_obj: their points, object frame [m] (n, r, 3); NaN where not touching.
        rest_normals_obj: their inward unit normals (n, r, 3).
        rest_state_codes: their :attr:`ContactState.code` per sample (n, r).
        rest_slip_obj: their unit slips where sliding, NaN elsewhere (n, r, 3).
        rest_c: their intensities, as ``c`` [N] (n, r, 3), solved with the fingertips'.
    """

    t_s: FloatArray
    object_pos_m: FloatArray
    object_quat: FloatArray
    contacts: tuple[SkillContact, ...]
    active: NDArray[np.bool_]
    points_obj: FloatArray
    normals_obj: FloatArray
    state_codes: NDArray[np.uint8]
    slip_obj: FloatArray
    wrench_obj: FloatArray
    c: FloatArray
    tangents_obj: FloatArray
    phases: tuple[Phase, ...]
    f0_n: float
    mass_kg: float | None
    provenance: dict[str, Any] = field(default_factory=dict)
    name: str = ""
    rests: tuple[RestContact, ...] = ()
    rest_points_obj: FloatArray | None = None
    rest_normals_obj: FloatArray | None = None
    rest_state_codes: NDArray[np.uint8] | None = None
    rest_slip_obj: FloatArray | None = None
    rest_c: FloatArray | None = None
    _position_spline: Any = field(init=False, repr=False)
    _rotation_spline: Any = field(init=False, repr=False)

    def __post_init__(self) -> None:
        n = self.t_s.shape[0]
        k = len(self.contacts)
        r = len(self.rests)
        # A skill without rest contacts (one made before they were recorded) holds empty arrays.
        for name, shape, dtype in _REST_ARRAYS:
            if getattr(self, name) is None:
                fill = 0 if dtype is np.uint8 else np.nan
                object.__setattr__(self, name, np.full((n, r, *shape), fill, dtype=dtype))
        expected = {
            "object_pos_m": (n, 3),
            "object_quat": (n, 4),
            "active": (n, k),
            "points_obj": (n, k, 3),
            "normals_obj": (n, k, 3),
            "state_codes": (n, k),
            "slip_obj": (n, k, 3),
            "wrench_obj": (n, 6),
            "c": (n, k, 3),
            "tangents_obj": (n, k, 2, 3),
            **{name: (n, r, *shape) for name, shape, _ in _REST_ARRAYS},
        }
        for name, shape in expected.items():
            got = np.shape(getattr(self, name))
            if got != shape:
                raise ConfigError(f"skill {name}: expected shape {shape}, got {got}")
        top = max(state.code for state in ContactState)
        for name in ("state_codes", "rest_state_codes"):
            codes = np.asarray(getattr(self, name))
            worst = int(codes.max()) if codes.size else 0
            if worst > top:
                raise ConfigError(f"skill {name}: contact state codes must be 0…{top}, got {worst}")
        if n < 2 or np.any(np.diff(self.t_s) <= 0):
            raise ConfigError("skill t_s: needs at least two strictly increasing samples")
        if not self.phases:
            raise ConfigError("skill phases: at least one phase")
        degree = min(3, n - 1)
        object.__setattr__(
            self, "_position_spline", make_interp_spline(self.t_s, self.object_pos_m, k=degree)
        )
        object.__setattr__(
            self,
            "_rotation_spline",
            RotationSpline(self.t_s, Rotation.from_quat(self.object_quat, scalar_first=True)),
        )

    # ------------------------------------------------------------------ reading

    @property
    def duration_s(self) -> float:
        """The skill's length [s]."""
        return float(self.t_s[-1] - self.t_s[0])

    @property
    def contact_model(self) -> ContactModel:
        """The contact model of every contact: point contact with friction (seed 000 §3)."""
        return ContactModel.POINT_FRICTION

    @property
    def total_normal_n(self) -> FloatArray:
        """The sum of the touching contacts' normal intensities per sample [N] (n,); NaN if infeasible."""
        normal = np.where(self.active, self.c[:, :, 0], 0.0)
        bad = np.any(self.active & ~np.isfinite(self.c[:, :, 0]), axis=1)
        total = normal.sum(axis=1)
        total[bad] = np.nan
        return total

    @property
    def rest_active(self) -> NDArray[np.bool_]:
        """Whether each rest contact touches (n, r)."""
        assert self.rest_state_codes is not None
        return self.rest_state_codes > 0

    def rest_tracks(self) -> RestTracks:
        """The rest contacts as :func:`dexskill.skills.forces.solve_skill_forces` takes them."""
        from dexskill.skills.forces import RestTracks

        assert self.rest_points_obj is not None and self.rest_normals_obj is not None
        assert self.rest_state_codes is not None and self.rest_slip_obj is not None
        return RestTracks(
            self.rests, self.rest_points_obj, self.rest_normals_obj, self.rest_state_codes, self.rest_slip_obj
        )

    def wrench_matrix(self, i: int) -> FloatArray:
        """W at sample ``i`` over the touching contacts: the tracks in order, then the rests (6, 3·m).

        Args:
            i: the sample.

        Returns:
            The columns normal, t1, t2 of each touching contact (seed 000 eq. 2); the
            intensities ``c[i]`` then ``rest_c[i]`` of the touching ones multiply it.
        """
        assert self.rest_points_obj is not None and self.rest_normals_obj is not None
        rest_tangents = tangent_frames(self.rest_normals_obj[i])
        touching = [
            (self.points_obj[i, j], self.normals_obj[i, j], self.tangents_obj[i, j])
            for j in np.flatnonzero(self.active[i])
        ] + [
            (self.rest_points_obj[i, j], self.rest_normals_obj[i, j], rest_tangents[j])
            for j in np.flatnonzero(self.rest_active[i])
        ]
        columns = [np.concatenate([d, np.cross(p, d)]) for p, n, t in touching for d in (n, t[0], t[1])]
        return np.array(columns).T if columns else np.zeros((6, 0))

    def without_rests(self) -> Skill:
        """The skill as its fingertips alone show it: no rest contacts, c(t) solved again.

        What a consumer that knows only fingertip contacts reads (the transfer, for now).

        Returns:
            The same skill without rests; itself when it has none.
        """
        if not self.rests:
            return self
        from dexskill.skills.forces import skill_from_geometry

        return skill_from_geometry(
            t_s=self.t_s,
            object_pos_m=self.object_pos_m,
            object_quat=self.object_quat,
            contacts=self.contacts,
            points_obj=self.points_obj,
            normals_obj=self.normals_obj,
            state_codes=self.state_codes,
            slip_obj=self.slip_obj,
            wrench_obj=self.wrench_obj,
            phases=self.phases,
            f0_n=self.f0_n,
            mass_kg=self.mass_kg,
            provenance=dict(self.provenance),
            name=self.name,
        )

    def grip_transform(self, i: int) -> FloatArray:
        """G at sample ``i`` (3m, 3m), NaN where W has rank below 6 (seed 000 eq. 6).

        Args:
            i: the sample.

        Returns:
            G = [W⁺; Nᵀ] over the touching contacts.
        """
        W = self.wrench_matrix(i)
        if W.shape[1] < 6:
            return np.full((W.shape[1], W.shape[1]), np.nan)
        G, _ = grip_transforms(W[None])
        return G[0]

    def phase_at(self, t_s: float) -> Phase:
        """The phase holding ``t_s`` (the last one at the very end).

        Args:
            t_s: the time [s], within the skill.

        Returns:
            The phase.
        """
        for phase in self.phases:
            if phase.t0_s <= t_s < phase.t1_s:
                return phase
        return self.phases[-1] if t_s >= self.phases[-1].t0_s else self.phases[0]

    def at(self, t_s: float) -> SkillInstant:
        """The skill at any instant: the object's pose from its splines, the rest interpolated.

        Args:
            t_s: the time [s], in [0, duration].

        Returns:
            The instant, with the contacts of its phase.

        Raises:
            ConfigError: ``t_s`` outside the skill.
        """
        t = float(t_s)
        if not (self.t_s[0] - 1e-9 <= t <= self.t_s[-1] + 1e-9):
            raise ConfigError(f"skill time: must lie in [0, {self.duration_s:g}] s, got {t_s!r}")
        t = min(max(t, float(self.t_s[0])), float(self.t_s[-1]))
        phase = self.phase_at(t)
        i = int(np.clip(np.searchsorted(self.t_s, t, side="right") - 1, 0, len(self.t_s) - 2))
        w = (t - self.t_s[i]) / (self.t_s[i + 1] - self.t_s[i])
        idx = [contact.index for contact in phase.contacts]

        def blend(values: FloatArray) -> FloatArray:
            a, b = values[i][idx], values[i + 1][idx]
            # A contact that starts or ends between the samples keeps its touching sample's value.
            a = np.where(np.isfinite(a), a, b)
            b = np.where(np.isfinite(b), b, a)
            return np.asarray((1 - w) * a + w * b, dtype=float)

        normals = blend(self.normals_obj)
        normals /= np.maximum(np.linalg.norm(normals, axis=-1, keepdims=True), 1e-12)
        quat = self._rotation_spline(t).as_quat(scalar_first=True)
        return SkillInstant(
            t_s=t,
            object_pos_m=np.asarray(self._position_spline(t), dtype=float),
            object_quat=quat * np.sign(quat[0] or 1.0),
            phase=phase,
            points_obj=blend(self.points_obj),
            normals_obj=normals,
            c=blend(self.c),
            wrench_obj=(1 - w) * self.wrench_obj[i] + w * self.wrench_obj[i + 1],
        )

    def object_velocity(self, t_s: FloatArray) -> FloatArray:
        """The object's linear then angular velocity from its splines, start frame (T, 6).

        Args:
            t_s: times [s] (T,).

        Returns:
            [m/s, rad/s] per time.
        """
        t = np.asarray(t_s, dtype=float)
        v = self._position_spline(t, 1)
        w = self._rotation_spline(t, 1)
        return np.concatenate([np.atleast_2d(v), np.atleast_2d(w)], axis=1)

    def resample(self, dt_s: float) -> Skill:
        """The whole skill on a new grid 0, dt, …: geometry interpolated, c(t) solved again.

        Interpolated intensities would not balance the interpolated wrench; solving each
        new sample keeps W c = −f exact.

        Args:
            dt_s: the new sample period [s], between 1e-4 s and the skill's duration.

        Returns:
            The resampled skill, with the same phases and contacts.

        Raises:
            ConfigError: ``dt_s`` out of range.
        """
        from dexskill.skills.forces import skill_from_geometry

        dt = as_float(dt_s, "resample dt_s", minimum=1e-4, maximum=max(self.duration_s, 1e-4), unit="s")
        t = np.round(np.arange(0.0, self.duration_s + 1e-9, dt), 12)
        if t[-1] < self.duration_s - 1e-9:
            t = np.append(t, self.duration_s)
        n, k = len(t), len(self.contacts)
        codes = np.zeros((n, k), dtype=np.uint8)
        points = np.full((n, k, 3), np.nan)
        normals = np.full((n, k, 3), np.nan)
        slip = np.full((n, k, 3), np.nan)
        wrench = np.zeros((n, 6))
        for i, time_s in enumerate(t):
            instant = self.at(float(time_s))
            wrench[i] = instant.wrench_obj
            for row, pc in enumerate(instant.phase.contacts):
                codes[i, pc.index] = pc.state.code
                points[i, pc.index] = instant.points_obj[row]
                normals[i, pc.index] = instant.normals_obj[row]
                if pc.slip_obj is not None:
                    slip[i, pc.index] = pc.slip_obj
        return skill_from_geometry(
            t_s=t,
            rests=self._rests_on(t),
            object_pos_m=np.asarray(self._position_spline(t), dtype=float),
            object_quat=self._rotation_spline(t).as_quat(scalar_first=True),
            contacts=self.contacts,
            points_obj=points,
            normals_obj=normals,
            state_codes=codes,
            slip_obj=slip,
            wrench_obj=wrench,
            phases=self.phases,
            f0_n=self.f0_n,
            mass_kg=self.mass_kg,
            provenance=dict(self.provenance),
            name=self.name,
        )

    def _rests_on(self, t: FloatArray) -> RestTracks:
        """The rest contacts on the times ``t``: geometry interpolated, states of the nearer sample."""
        from dexskill.skills.forces import RestTracks

        assert self.rest_points_obj is not None and self.rest_normals_obj is not None
        assert self.rest_state_codes is not None and self.rest_slip_obj is not None
        i = np.clip(np.searchsorted(self.t_s, t, side="right") - 1, 0, len(self.t_s) - 2)
        w = ((t - self.t_s[i]) / (self.t_s[i + 1] - self.t_s[i]))[:, None, None]
        near = np.where(w[:, 0, 0] < 0.5, i, i + 1)
        codes = self.rest_state_codes[near]
        on = (codes > 0)[..., None]

        def blend(values: FloatArray) -> FloatArray:
            a, b = values[i], values[i + 1]
            a, b = np.where(np.isfinite(a), a, b), np.where(np.isfinite(b), b, a)
            return np.where(on, (1 - w) * a + w * b, np.nan)

        normals = blend(self.rest_normals_obj)
        normals /= np.maximum(np.linalg.norm(normals, axis=-1, keepdims=True), 1e-12)
        return RestTracks(self.rests, blend(self.rest_points_obj), normals, codes, self.rest_slip_obj[near])

    def summary(self) -> dict[str, Any]:
        """The skill's summary: the body of ``skill show --json`` without the store's fields."""
        steps = np.linalg.norm(np.diff(self.object_pos_m, axis=0), axis=1)
        angles = Rotation.from_quat(self.object_quat, scalar_first=True).magnitude()
        total = self.total_normal_n
        finite = total[np.isfinite(total) & np.any(self.active, axis=1)]
        return {
            "duration_s": self.duration_s,
            "phases": [
                {
                    "t0": phase.t0_s,
                    "t1": phase.t1_s,
                    "contacts": [
                        {
                            "role": self.contacts[pc.index].role.value,
                            "finger": self.contacts[pc.index].finger,
                            "state": pc.state.value,
                        }
                        for pc in phase.contacts
                    ],
                }
                for phase in self.phases
            ],
            "object_path_length_m": float(steps.sum()),
            "object_rotation_deg": float(np.degrees(angles.max())),
            "total_normal_n": {
                "min": float(finite.min()) if finite.size else None,
                "max": float(finite.max()) if finite.size else None,
            },
        }

    # ------------------------------------------------------------------ parts

    def to_parts(self) -> tuple[dict[str, Any], dict[str, NDArray[Any]]]:
        """The skill as the skill store keeps it: JSON-able metadata and named arrays.

        What follows from the rest is not kept: ``active`` (the state codes), the
        per-sample slips (the phases') and the tangents (:func:`tangent_frames`).

        Returns:
            ``(meta, arrays)``; :meth:`from_parts` rebuilds an equal skill from them.
        """
        phase_rows = [(p.t0_s, p.t1_s) for p in self.phases]
        k = len(self.contacts)
        phase_state = np.zeros((len(self.phases), k), dtype=np.uint8)
        phase_slip = np.full((len(self.phases), k, 3), np.nan)
        for row, phase in enumerate(self.phases):
            for pc in phase.contacts:
                phase_state[row, pc.index] = pc.state.code
                if pc.slip_obj is not None:
                    phase_slip[row, pc.index] = pc.slip_obj
        meta: dict[str, Any] = {
            "format": SKILL_FORMAT,
            "contact_model": self.contact_model.value,
            "contacts": [{"finger": c.finger, "role": c.role.value, "mu": c.mu} for c in self.contacts],
            "f0_n": self.f0_n,
            "mass_kg": self.mass_kg,
            "provenance": dict(self.provenance),
            "summary": self.summary(),
        }
        arrays: dict[str, NDArray[Any]] = {
            "t_s": self.t_s,
            "object_pos_m": self.object_pos_m,
            "object_quat": self.object_quat,
            "points_obj": self.points_obj,
            "normals_obj": self.normals_obj,
            "state_codes": self.state_codes,
            "wrench_obj": self.wrench_obj,
            "c": self.c,
            "phase_t_s": np.array(phase_rows, dtype=float).reshape(-1, 2),
            "phase_state": phase_state,
            "phase_slip_obj": phase_slip,
        }
        if self.rests:
            # Only a skill with rest contacts names them, so one without keeps its old parts and hash.
            meta["rests"] = [{"source": c.source.value, "mu": c.mu} for c in self.rests]
            arrays |= {key: getattr(self, key) for key in _REST_PARTS}
        return meta, {key: np.ascontiguousarray(value) for key, value in arrays.items()}

    @classmethod
    def from_parts(cls, meta: dict[str, Any], arrays: dict[str, NDArray[Any]], *, name: str = "") -> Skill:
        """A skill from the parts :meth:`to_parts` wrote.

        Args:
            meta: the metadata.
            arrays: the named arrays.
            name: the skill's name in its store.

        Returns:
            The skill.

        Raises:
            StoreError: parts of another format, or with a missing or malformed entry.
        """
        where = f"skill {name!r}" if name else "skill"
        if meta.get("format") != SKILL_FORMAT:
            raise StoreError(
                f"{where}: skill format {meta.get('format')!r}; this dexskill reads {SKILL_FORMAT}"
            )
        try:
            contacts = tuple(
                SkillContact(finger=str(c["finger"]), role=Role(c["role"]), mu=float(c["mu"]))
                for c in meta["contacts"]
            )
            phases = []
            for row, (t0, t1) in enumerate(np.asarray(arrays["phase_t_s"], dtype=float)):
                members = []
                for j, code in enumerate(np.asarray(arrays["phase_state"])[row]):
                    state = ContactState.from_code(int(code))
                    if state is None:
                        continue
                    slip = np.asarray(arrays["phase_slip_obj"], dtype=float)[row, j]
                    members.append(PhaseContact(j, state, slip.copy() if np.all(np.isfinite(slip)) else None))
                phases.append(Phase(float(t0), float(t1), tuple(members)))
            t = np.asarray(arrays["t_s"], dtype=float)
            codes = np.asarray(arrays["state_codes"], dtype=np.uint8)
            rests = tuple(
                RestContact(source=RestSource(c["source"]), mu=float(c["mu"])) for c in meta.get("rests", ())
            )
            rest = {
                key: np.asarray(arrays[key], dtype=np.uint8 if key == "rest_state_codes" else float)
                for key in (_REST_PARTS if rests else ())
            }
            normals = np.asarray(arrays["normals_obj"], dtype=float)
            return cls(
                t_s=t,
                object_pos_m=np.asarray(arrays["object_pos_m"], dtype=float),
                object_quat=np.asarray(arrays["object_quat"], dtype=float),
                contacts=contacts,
                active=codes > 0,
                points_obj=np.asarray(arrays["points_obj"], dtype=float),
                normals_obj=normals,
                state_codes=codes,
                slip_obj=slip_per_sample(t, tuple(phases), len(contacts)),
                wrench_obj=np.asarray(arrays["wrench_obj"], dtype=float),
                c=np.asarray(arrays["c"], dtype=float),
                tangents_obj=tangent_frames(normals),
                phases=tuple(phases),
                f0_n=float(meta["f0_n"]),
                mass_kg=None if meta.get("mass_kg") is None else float(meta["mass_kg"]),
                provenance=dict(meta.get("provenance", {})),
                name=name,
                rests=rests,
                **rest,
            )
        except (KeyError, TypeError, ValueError, ConfigError) as exc:
            raise StoreError(f"{where}: malformed parts ({type(exc).__name__}: {exc})") from None
