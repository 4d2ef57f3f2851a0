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
from dexskill.skills.phases import ContactState, Phase, SkillContact, tangent_frames

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class SkillForces:
    """c(t) of a skill and how each sample was solved.

    Attributes:
        c: per track, normal then t1, t2 [N] (n, k, 3); NaN where not touching or infeasible.
        status: the solver's verdict per sample; None where fewer than two contacts touch.
        residual: ``max |W c + f|`` per sample [N, N·m] (n,); NaN where not solved.
    """

    c: FloatArray
    status: tuple[SolveStatus | None, ...]
    residual: FloatArray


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
) -> SkillForces:
    """The optimal intensities of every sample, phase by phase.

    Args:
        t_s: sample times [s] (n,).
        phases: the skill's phases, covering the samples.
        points_obj: contact points, object frame [m] (n, k, 3).
        normals_obj: inward unit normals (n, k, 3).
        tangents_obj: t1, t2 per contact (n, k, 2, 3).
        mu: each track's friction coefficient (k,).
        wrench_obj: the external wrench on the object, object frame (n, 6).
        f0_n: the smallest normal force [N] (seed 000 eq. 17).
        method: LP (HiGHS, the paper's friction box) or SOCP (Clarabel, the exact cone).

    Returns:
        c(t), the statuses and the equilibrium residuals.
    """
    n, k = points_obj.shape[:2]
    c = np.full((n, k, 3), np.nan)
    status: list[SolveStatus | None] = [None] * n
    residual = np.full(n, np.nan)
    phase_of = _phase_index(t_s, phases)
    for row, phase in enumerate(phases):
        samples = np.flatnonzero(phase_of == row)
        idx = np.array([pc.index for pc in phase.contacts], dtype=np.intp)
        if samples.size == 0 or len(idx) < 2:
            continue
        P = points_obj[np.ix_(samples, idx)]
        Nrm = normals_obj[np.ix_(samples, idx)]
        T = tangents_obj[np.ix_(samples, idx)]
        if not (np.all(np.isfinite(P)) and np.all(np.isfinite(Nrm))):
            continue
        W = wrench_matrix_batch(P, Nrm, T[:, :, 0], T[:, :, 1], [ContactModel.POINT_FRICTION] * len(idx))
        limits = _phase_limits(phase, Nrm, T, mu, f0_n)
        trajectory = solve_trajectory(t_s[samples], W, wrench_obj[samples], limits, method=method)
        c[np.ix_(samples, idx)] = trajectory.c.reshape(samples.size, len(idx), 3)
        residual[samples] = trajectory.residual
        for s, verdict in zip(samples, trajectory.status, strict=True):
            status[s] = verdict
    return SkillForces(c=c, status=tuple(status), residual=residual)


def _phase_index(t_s: FloatArray, phases: Sequence[Phase]) -> NDArray[np.intp]:
    """Which phase each sample falls in; the last sample belongs to the last phase."""
    starts = np.array([p.t0_s for p in phases])
    return np.clip(np.searchsorted(starts, t_s, side="right") - 1, 0, len(phases) - 1)


def _phase_limits(
    phase: Phase,
    normals: FloatArray,
    tangents: FloatArray,
    mu: Sequence[float],
    f0_n: float,
) -> list[ContactLimits]:
    """The friction limits of each sample of a phase: (T, m, 3) normals, (T, m, 2, 3) tangents.

    Only a sliding contact's slip, in its sample's tangent coordinates, differs between
    samples; samples whose slips agree to 1e-9 share one limits value.
    """
    m = len(phase.contacts)
    sliding = np.array(
        [pc.state is ContactState.SLIDING and pc.slip_obj is not None for pc in phase.contacts]
    )
    slip = np.zeros((normals.shape[0], m, 2))
    for j, pc in enumerate(phase.contacts):
        if not sliding[j]:
            continue
        assert pc.slip_obj is not None
        coords = np.einsum("tkd,d->tk", tangents[:, j], pc.slip_obj)
        norm = np.linalg.norm(coords, axis=1, keepdims=True)
        # A slip along the normal has no tangential part: the contact then counts as sticking.
        slip[:, j] = np.where(norm > 1e-6, coords / np.maximum(norm, 1e-12), 0.0)
    models = (ContactModel.POINT_FRICTION,) * m
    mus = np.array([mu[pc.index] for pc in phase.contacts], dtype=float)
    cache: dict[bytes, ContactLimits] = {}
    out = []
    for row in slip:
        key = np.round(row, 9).tobytes()
        if key not in cache:
            moving = sliding & (np.linalg.norm(row, axis=1) > 0)
            cache[key] = ContactLimits(
                models=models,
                mu=mus,
                torsion_mu=np.zeros(m),
                min_normal=np.full(m, f0_n),
                max_normal=np.full(m, np.inf),
                slip=row.copy(),
                sliding=moving,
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
    )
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
    )
