"""A skill's internal forces: c(t) over its phases with the grasp core (seed 000 §3.1–3.2).

Within a phase the contact set and states are fixed, so one phase is one call of
:func:`dexskill.grasp.solve_trajectory`: minimum total normal force with every touching
contact's normal at least f0, sliding contacts on their cone's boundary against the slip.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dexskill.grasp import ContactLimits, ContactModel, Method, SolveStatus, solve_trajectory
from dexskill.grasp.wrench import wrench_matrix_batch
from dexskill.skills.model import Skill
from dexskill.skills.phases import ContactState, Phase, RestContact, SkillContact, tangent_frames

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class RestTracks:
    """A skill's rest contacts (the palm, a support) per sample; r tracks, n samples.

    Attributes:
        contacts: the tracks (r,).
        points_obj: contact points, object frame [m] (n, r, 3); NaN where not touching.
        normals_obj: inward unit normals (n, r, 3); NaN where not touching.
        state_codes: :attr:`ContactState.code` per sample (n, r), 0 without contact.
        slip_obj: the unit slip (object relative to the body) where sliding, else NaN (n, r, 3).
    """

    contacts: tuple[RestContact, ...]
    points_obj: FloatArray
    normals_obj: FloatArray
    state_codes: NDArray[np.uint8]
    slip_obj: FloatArray

    @classmethod
    def none(cls, n: int) -> RestTracks:
        """No rest contacts over n samples.

        Args:
            n: the number of samples.

        Returns:
            Tracks with r = 0.
        """
        return cls(
            (),
            np.zeros((n, 0, 3)),
            np.zeros((n, 0, 3)),
            np.zeros((n, 0), dtype=np.uint8),
            np.zeros((n, 0, 3)),
        )


@dataclass(frozen=True, eq=False)
class SkillForces:
    """c(t) of a skill and how each sample was solved.

    Attributes:
        c: per track, normal then t1, t2 [N] (n, k, 3); NaN where not touching or infeasible.
        status: the solver's verdict per sample; None where fewer than two contacts touch.
        residual: ``max |W c + f|`` per sample [N, N·m] (n,); NaN where not solved.
        rest_c: the rest contacts' intensities, as ``c`` [N] (n, r, 3).
    """

    c: FloatArray
    status: tuple[SolveStatus | None, ...]
    residual: FloatArray
    rest_c: FloatArray | None = None


def solve_skill_forces(
    t_s: FloatArray,
    phases: Sequence[Phase],
    points_obj: FloatArray,
    normals_obj: FloatArray,
    tangents_obj: FloatArray,
    mu: Sequence[float],
    wrench_obj: FloatArray,
    *,
    f0_n: float,
    method: Method = Method.LP,
    rests: RestTracks | None = None,
) -> SkillForces:
    """The optimal intensities of every sample, phase by phase.

    The rest contacts, where given, join W at the samples they touch. The objective stays
    the least total normal force, theirs included: the palm's push is force the grasp needs
    as much as a fingertip's, and a rest force outside the sum would cost nothing, so the
    optimum could trade any squeeze against it; counted, the passive support carries what
    it can and the fingertips squeeze no harder than the load needs. A rest contact's normal
    may fall to 0 (it is not pressed, so f0 does not bind it).

    Args:
        t_s: sample times [s] (n,).
        phases: the skill's phases, covering the samples.
        points_obj: contact points, object frame [m] (n, k, 3).
        normals_obj: inward unit normals (n, k, 3).
        tangents_obj: t1, t2 per contact (n, k, 2, 3).
        mu: each track's friction coefficient (k,).
        wrench_obj: the external wrench on the object, object frame (n, 6).
        f0_n: the smallest normal force (seed 000 eq. 17) [N].
        method: LP (HiGHS, the paper's friction box) or SOCP (Clarabel, the exact cone).
        rests: the palm's and the supports' contacts; None for none.

    Returns:
        c(t), the statuses and the equilibrium residuals.
    """
    n, k = points_obj.shape[:2]
    rests = rests if rests is not None else RestTracks.none(n)
    r = len(rests.contacts)
    rest_tangents = tangent_frames(rests.normals_obj)
    c = np.full((n, k, 3), np.nan)
    rest_c = np.full((n, r, 3), np.nan)
    status: list[SolveStatus | None] = [None] * n
    residual = np.full(n, np.nan)
    phase_of = _phase_index(t_s, phases)
    rest_on = rests.state_codes > 0
    for row, phase in enumerate(phases):
        in_phase = np.flatnonzero(phase_of == row)
        idx = np.array([pc.index for pc in phase.contacts], dtype=np.intp)
        # Within a phase the rest contacts may come and go: one solve per run of the same set.
        for samples in _runs_of_equal_rows(in_phase, rest_on):
            jdx = np.flatnonzero(rest_on[samples[0]]) if r else np.zeros(0, dtype=np.intp)
            m = len(idx) + len(jdx)
            if samples.size == 0 or m < 2:
                continue
            P = np.concatenate(
                [points_obj[np.ix_(samples, idx)], rests.points_obj[np.ix_(samples, jdx)]], axis=1
            )
            Nrm = np.concatenate(
                [normals_obj[np.ix_(samples, idx)], rests.normals_obj[np.ix_(samples, jdx)]], axis=1
            )
            T = np.concatenate(
                [tangents_obj[np.ix_(samples, idx)], rest_tangents[np.ix_(samples, jdx)]], axis=1
            )
            if not (np.all(np.isfinite(P)) and np.all(np.isfinite(Nrm))):
                continue
            W = wrench_matrix_batch(P, Nrm, T[:, :, 0], T[:, :, 1], [ContactModel.POINT_FRICTION] * m)
            slip = np.full((samples.size, m, 3), np.nan)
            for j, pc in enumerate(phase.contacts):
                if pc.state is ContactState.SLIDING and pc.slip_obj is not None:
                    slip[:, j] = pc.slip_obj
            slip[:, len(idx) :] = rests.slip_obj[np.ix_(samples, jdx)]
            mus = np.array([*(mu[i] for i in idx), *(rests.contacts[j].mu for j in jdx)], dtype=float)
            floor = np.array([f0_n] * len(idx) + [0.0] * len(jdx))
            limits = _limits(T, slip, mus, floor)
            trajectory = solve_trajectory(t_s[samples], W, wrench_obj[samples], limits, method=method)
            solved = trajectory.c.reshape(samples.size, m, 3)
            c[np.ix_(samples, idx)] = solved[:, : len(idx)]
            rest_c[np.ix_(samples, jdx)] = solved[:, len(idx) :]
            residual[samples] = trajectory.residual
            for s, verdict in zip(samples, trajectory.status, strict=True):
                status[s] = verdict
    return SkillForces(c=c, status=tuple(status), residual=residual, rest_c=rest_c)


def _phase_index(t_s: FloatArray, phases: Sequence[Phase]) -> NDArray[np.intp]:
    """Which phase each sample falls in; the last sample belongs to the last phase."""
    starts = np.array([p.t0_s for p in phases])
    return np.clip(np.searchsorted(starts, t_s, side="right") - 1, 0, len(phases) - 1)


def _runs_of_equal_rows(samples: NDArray[np.intp], mask: NDArray[np.bool_]) -> list[NDArray[np.intp]]:
    """``samples`` (consecutive) split where their rows of ``mask`` (n, r) change."""
    if samples.size == 0:
        return [samples]
    rows = mask[samples]
    cuts = np.flatnonzero(np.any(rows[1:] != rows[:-1], axis=1)) + 1
    return np.split(samples, cuts)


def _limits(
    tangents: FloatArray,
    slip_obj: FloatArray,
    mu: FloatArray,
    min_normal: FloatArray,
) -> list[ContactLimits]:
    """The friction limits of each sample of a run: (T, m, 2, 3) tangents, (T, m, 3) slips.

    ``slip_obj`` is NaN for a contact that does not slide at that sample. Samples whose
    slips agree to 1e-9 share one limits value.
    """
    m = tangents.shape[1]
    sliding = np.all(np.isfinite(slip_obj), axis=-1)
    coords = np.einsum("tkad,tkd->tka", tangents, np.where(sliding[..., None], slip_obj, 0.0))
    norm = np.linalg.norm(coords, axis=-1, keepdims=True)
    # A slip along the normal has no tangential part: the contact then counts as sticking.
    slip = np.where(sliding[..., None] & (norm > 1e-6), coords / np.maximum(norm, 1e-12), 0.0)
    models = (ContactModel.POINT_FRICTION,) * m
    cache: dict[bytes, ContactLimits] = {}
    out = []
    for row in slip:
        key = np.round(row, 9).tobytes()
        if key not in cache:
            cache[key] = ContactLimits(
                models=models,
                mu=mu,
                torsion_mu=np.zeros(m),
                min_normal=min_normal,
                max_normal=np.full(m, np.inf),
                slip=row.copy(),
                sliding=np.linalg.norm(row, axis=1) > 0,
            )
        out.append(cache[key])
    return out


def skill_from_geometry(
    *,
    t_s: FloatArray,
    object_pos_m: FloatArray,
    object_quat: FloatArray,
    contacts: tuple[SkillContact, ...],
    points_obj: FloatArray,
    normals_obj: FloatArray,
    state_codes: NDArray[np.uint8],
    slip_obj: FloatArray,
    wrench_obj: FloatArray,
    phases: tuple[Phase, ...],
    f0_n: float,
    mass_kg: float | None,
    provenance: dict[str, Any],
    name: str,
    method: Method = Method.LP,
    rests: RestTracks | None = None,
) -> Skill:
    """A skill from its geometry and phases: the tangents chosen and c(t) solved here.

    Args:
        t_s: sample times [s] (n,).
        object_pos_m: the object's path, start frame [m] (n, 3).
        object_quat: its orientation relative to the start (n, 4); either sign.
        contacts: the contact tracks (k).
        points_obj: contact points, object frame [m] (n, k, 3), NaN where not touching.
        normals_obj: inward unit normals (n, k, 3).
        state_codes: :attr:`ContactState.code` per sample and track (n, k).
        slip_obj: unit slip directions where sliding (n, k, 3).
        wrench_obj: the external wrench, object frame (n, 6).
        phases: the phases.
        f0_n: the least normal force [N].
        mass_kg: the object's mass, None where unknown.
        provenance: where the skill came from.
        name: the skill's name.
        method: LP or SOCP for c(t).
        rests: the palm's and the supports' contacts, solved with the fingertips; None: none.

    Returns:
        The skill, its quaternions with w >= 0.
    """
    tangents = tangent_frames(normals_obj)
    forces = solve_skill_forces(
        t_s,
        phases,
        points_obj,
        normals_obj,
        tangents,
        [c.mu for c in contacts],
        wrench_obj,
        f0_n=f0_n,
        method=method,
        rests=rests,
    )
    rests = rests if rests is not None else RestTracks.none(len(t_s))
    return Skill(
        t_s=t_s,
        object_pos_m=object_pos_m,
        object_quat=np.where(object_quat[:, :1] < 0, -object_quat, object_quat),
        contacts=contacts,
        active=state_codes > 0,
        points_obj=points_obj,
        normals_obj=normals_obj,
        state_codes=state_codes,
        slip_obj=slip_obj,
        wrench_obj=wrench_obj,
        c=forces.c,
        tangents_obj=tangents,
        phases=phases,
        f0_n=f0_n,
        mass_kg=mass_kg,
        provenance=provenance,
        name=name,
        rests=rests.contacts,
        rest_points_obj=rests.points_obj,
        rest_normals_obj=rests.normals_obj,
        rest_state_codes=rests.state_codes,
        rest_slip_obj=rests.slip_obj,
        rest_c=forces.rest_c,
    )
