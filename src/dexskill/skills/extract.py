"""Skill extraction (seed 000 §2.1, flow 1): a demonstration's essential parameters as a :class:`Skill`.

Contacts come from the fingertips' normal forces (on/off with hysteresis); each contact's
state from the relative velocity of the two bodies' material points at it: sliding when
they move apart, rolling when they agree but the contact moves over the object, fixed
otherwise. Transitions of all contacts that fall close together are merged into one phase
boundary. docs/skills.md gives the thresholds and why.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation, Slerp

from dexskill.core.config import as_float
from dexskill.core.errors import ConfigError
from dexskill.grasp import Method
from dexskill.skills.demonstration import DEFAULT_MU, Demonstration, demonstration_from_episode
from dexskill.skills.forces import skill_from_geometry
from dexskill.skills.model import Skill
from dexskill.skills.phases import ContactState, Phase, PhaseContact, Role, SkillContact
from dexskill.skills.signals import (
    debounce,
    debounce_codes,
    derivative,
    drop_short_travel,
    fill_nearest,
    hysteresis,
    interp_rows,
    interp_valid,
    merge_close_transitions,
    nearest_index,
    refine_runs,
    sample_rows,
    second_derivative,
    smooth,
    speed_noise,
    true_runs,
)

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


@dataclass(frozen=True)
class ExtractionSettings:
    """The thresholds of extraction.

    Attributes:
        dt_s: the skill's sample period [s].
        touch_on_n: a fingertip's normal force that starts a contact [N].
        touch_off_n: the force below which it ends [N].
        slide_on_m_s: relative speed of the material points that starts sliding [m/s].
        slide_off_m_s: the speed below which sliding ends [m/s].
        move_on_m_s: speed of the contact over the object that starts rolling [m/s].
        move_off_m_s: the speed below which rolling ends [m/s].
        smooth_s: the Savitzky–Golay window for the velocities [s].
        min_run_s: the shortest contact or state run kept; shorter ones join their neighbour [s].
        merge_s: transitions of different contacts closer than this make one phase boundary, at
            their median [s]: a hand-over, or the fingers of one roll coming to rest one by one.
        min_travel_m: the least distance a sliding or rolling run must cover [m]; shorter
            runs are the lower state (sliding then rolling or fixed, rolling then fixed).
        noise_factor: a speed threshold is at least this many times the contact's own speed
            noise (measured from its positions' jitter), the off threshold 60 % of that.
        f0_n: the smallest normal force of a touching contact in c(t) [N] (eq. 17).
        method: LP (the paper's friction box) or SOCP (the exact cone) for c(t).
    """

    dt_s: float = 0.01
    touch_on_n: float = 0.05
    touch_off_n: float = 0.02
    slide_on_m_s: float = 0.003
    slide_off_m_s: float = 0.0015
    move_on_m_s: float = 0.003
    move_off_m_s: float = 0.0015
    smooth_s: float = 0.09
    min_run_s: float = 0.08
    merge_s: float = 0.12
    min_travel_m: float = 0.001
    noise_factor: float = 4.0
    f0_n: float = 0.1
    method: Method = Method.LP

    def __post_init__(self) -> None:
        for name in ("dt_s", "smooth_s", "min_run_s", "merge_s"):
            object.__setattr__(
                self,
                name,
                as_float(getattr(self, name), f"extraction {name}", minimum=1e-4, maximum=10.0, unit="s"),
            )
        object.__setattr__(
            self,
            "noise_factor",
            as_float(self.noise_factor, "extraction noise_factor", minimum=0.0, maximum=100.0),
        )
        for name in ("touch_on_n", "touch_off_n", "f0_n"):
            object.__setattr__(
                self,
                name,
                as_float(getattr(self, name), f"extraction {name}", minimum=0.0, maximum=1e3, unit="N"),
            )
        for on, off in (("slide_on_m_s", "slide_off_m_s"), ("move_on_m_s", "move_off_m_s")):
            high = as_float(getattr(self, on), f"extraction {on}", minimum=1e-6, maximum=10.0, unit="m/s")
            low = as_float(getattr(self, off), f"extraction {off}", minimum=0.0, maximum=high, unit="m/s")
            object.__setattr__(self, on, high)
            object.__setattr__(self, off, low)
        if self.touch_off_n > self.touch_on_n:
            raise ConfigError("extraction touch_off_n: must not exceed touch_on_n")


def extract(
    recording: str | Path,
    episode: str | None = None,
    *,
    name: str = "",
    settings: ExtractionSettings | None = None,
) -> Skill:
    """The skill a recorded world episode shows (``acquire``, ``rotate``, ``sim grasp``).

    Args:
        recording: the HDF5 recording.
        episode: the episode; the file's last when None.
        name: the skill's name.
        settings: the thresholds; the defaults when None.

    Returns:
        The skill.

    Raises:
        StoreError: the recording cannot be read or lacks what extraction needs.
    """
    return extract_demonstration(demonstration_from_episode(recording, episode), name=name, settings=settings)


def extract_demonstration(
    demo: Demonstration, *, name: str = "", settings: ExtractionSettings | None = None
) -> Skill:
    """The skill of a demonstration: contacts, states, phases, wrench and c(t).

    Args:
        demo: the demonstration.
        name: the skill's name.
        settings: the thresholds; the defaults when None.

    Returns:
        The skill, sampled every ``settings.dt_s`` from the demonstration's start.

    Raises:
        ConfigError: a demonstration shorter than two skill samples.
    """
    s = settings or ExtractionSettings()
    t_raw = demo.t_s - demo.t_s[0]
    if t_raw[-1] < s.dt_s:
        raise ConfigError(f"demonstration: {t_raw[-1]:.3f} s is shorter than one skill sample ({s.dt_s:g} s)")
    t = np.minimum(np.round(np.arange(0.0, t_raw[-1] + 1e-9, s.dt_s), 12), t_raw[-1])
    # States are found at the demonstration's own rate, then sampled on the skill's grid.
    dt_raw = float(np.median(np.diff(t_raw)))
    raw_run = max(1, round(s.min_run_s / dt_raw))
    merge_samples = max(1, round(s.merge_s / s.dt_s))
    nearest = nearest_index(t_raw, t)
    raw_active = hysteresis(np.nan_to_num(demo.normal_force_n), s.touch_on_n, s.touch_off_n)
    R_raw = Rotation.from_quat(demo.object_quat_world, scalar_first=True)
    x_raw = demo.object_pos_world
    # Gaps the debouncing closes get their points by interpolation over the touching samples.
    points_w = interp_valid(t_raw, demo.points_world, t_raw)
    normals_w = interp_valid(t_raw, demo.normals_world, t_raw)
    k = len(demo.fingers)
    codes_raw = np.zeros((len(t_raw), k), dtype=np.uint8)
    slip_raw = np.full((len(t_raw), k, 3), np.nan)
    points_raw = np.full((len(t_raw), k, 3), np.nan)
    normals_raw = np.full((len(t_raw), k, 3), np.nan)
    for j in range(k):
        on = debounce(raw_active[:, j] & np.all(np.isfinite(points_w[:, j]), axis=1), raw_run)
        R_tip = Rotation.from_matrix(demo.T_world_tip[:, j, :3, :3])
        p_obj = R_raw.inv().apply(points_w[:, j] - x_raw)
        p_tip = R_tip.inv().apply(points_w[:, j] - demo.T_world_tip[:, j, :3, 3])
        n_obj = R_raw.inv().apply(normals_w[:, j])
        for start, stop in true_runs(on):
            span = slice(start, stop)
            v_obj = derivative(p_obj[span], dt_raw, s.smooth_s)
            v_tip = derivative(p_tip[span], dt_raw, s.smooth_s)
            # Material points' relative velocity, object minus fingertip, object frame.
            rel = R_raw[span].inv().apply(R_tip[span].apply(v_tip)) - v_obj
            slide_speed = np.linalg.norm(rel, axis=1)
            move_speed = np.linalg.norm(v_obj, axis=1)
            # Thresholds stay above this contact's own noise floor (a glove's jitter, say).
            noise_obj = speed_noise(p_obj[span], dt_raw, s.smooth_s)
            noise_rel = float(np.hypot(noise_obj, speed_noise(p_tip[span], dt_raw, s.smooth_s)))
            slide_on, slide_off = _thresholds(s.slide_on_m_s, s.slide_off_m_s, noise_rel, s.noise_factor)
            move_on, move_off = _thresholds(s.move_on_m_s, s.move_off_m_s, noise_obj, s.noise_factor)
            sliding = refine_runs(
                debounce(hysteresis(slide_speed, slide_on, slide_off), raw_run), slide_speed
            )
            sliding = drop_short_travel(sliding, slide_speed, dt_raw, s.min_travel_m)
            moving = refine_runs(debounce(hysteresis(move_speed, move_on, move_off), raw_run), move_speed)
            moving = drop_short_travel(moving, move_speed, dt_raw, s.min_travel_m)
            code = np.where(
                sliding,
                ContactState.SLIDING.code,
                np.where(moving, ContactState.ROLLING.code, ContactState.FIXED.code),
            ).astype(np.uint8)
            codes_raw[span, j] = debounce_codes(code, raw_run)
            slip_raw[span, j] = rel
            points_raw[span, j] = smooth(p_obj[span], dt_raw, s.smooth_s)
            n_s = smooth(n_obj[span], dt_raw, s.smooth_s)
            normals_raw[span, j] = n_s / np.linalg.norm(n_s, axis=1, keepdims=True)
    states = codes_raw[nearest]
    slip = sample_rows(t_raw, slip_raw, t, nearest)
    points_obj = sample_rows(t_raw, points_raw, t, nearest)
    normals_obj = sample_rows(t_raw, normals_raw, t, nearest)
    normals_obj /= np.linalg.norm(normals_obj, axis=-1, keepdims=True)
    # The object relative to its start.
    R_obj = Slerp(t_raw, R_raw)(t)
    x_obj = interp_rows(t_raw, x_raw, t)
    R0, x0 = R_obj[0], x_obj[0]
    rel_rot = R0.inv() * R_obj
    rel_pos = R0.inv().apply(x_obj - x0)
    states = merge_close_transitions(states, merge_samples)
    active = states > 0
    # A transition moved onto its neighbours' time can make a sample touch that had no point.
    points_obj = fill_nearest(points_obj, active)
    normals_obj = fill_nearest(normals_obj, active)
    slip = fill_nearest(slip, active)
    phases = _phases(t, states, slip)
    slip_dirs = np.full_like(slip, np.nan)
    for phase in phases:
        rows = (t >= phase.t0_s) & (t < phase.t1_s) if phase is not phases[-1] else t >= phase.t0_s
        for pc in phase.contacts:
            if pc.slip_obj is not None:
                slip_dirs[rows, pc.index] = pc.slip_obj
    mu = demo.mu if demo.mu is not None else DEFAULT_MU
    contacts = _contacts(demo.fingers, normals_obj, active, mu)
    wrench = _external_wrench(demo, t, rel_rot, rel_pos, R0, s)
    provenance = dict(demo.provenance)
    provenance["mu_source"] = "object" if demo.mu is not None else "default"
    provenance["mass_source"] = "object" if demo.mass_kg is not None else "none"
    return skill_from_geometry(
        t_s=t,
        object_pos_m=rel_pos,
        object_quat=rel_rot.as_quat(scalar_first=True),
        contacts=contacts,
        points_obj=points_obj,
        normals_obj=normals_obj,
        state_codes=states,
        slip_obj=slip_dirs,
        wrench_obj=wrench,
        phases=tuple(phases),
        f0_n=s.f0_n,
        mass_kg=demo.mass_kg,
        provenance=provenance,
        name=name,
        method=s.method,
    )


# ---------------------------------------------------------------------- thresholds


def _thresholds(on: float, off: float, noise: float, factor: float) -> tuple[float, float]:
    """The on/off thresholds of a speed: the settings', raised to ``factor`` times its noise (off at 60 %)."""
    return max(on, factor * noise), max(off, 0.6 * factor * noise)


# ---------------------------------------------------------------------- phases and roles


def _phases(t: FloatArray, states: NDArray[np.uint8], slip: FloatArray) -> list[Phase]:
    """Phases from the per-sample states: a new one wherever any track's state changes."""
    bounds = [0, *(int(i) + 1 for i in np.flatnonzero(np.any(np.diff(states, axis=0) != 0, axis=1))), len(t)]
    phases = []
    for start, stop in itertools.pairwise(bounds):
        members = []
        for j in np.flatnonzero(states[start] > 0):
            state = ContactState.from_code(int(states[start, j]))
            assert state is not None
            direction = None
            if state is ContactState.SLIDING:
                mean = np.nanmean(slip[start:stop, j], axis=0)
                norm = float(np.linalg.norm(mean))
                direction = mean / norm if norm > 1e-12 else None
                if direction is None:
                    state = ContactState.FIXED
            members.append(PhaseContact(int(j), state, direction))
        t1 = float(t[stop]) if stop < len(t) else float(t[-1])
        phases.append(Phase(float(t[start]), t1, tuple(members)))
    return phases


def _contacts(
    fingers: tuple[str, ...], normals: FloatArray, active: BoolArray, mu: float
) -> tuple[SkillContact, ...]:
    """Each track's role: the thumb; fingers whose normal opposes the thumb's; the rest support.

    Without a touching thumb the finger that touches longest stands in for it as the
    reference, and is itself opposing.
    """
    touched = active.sum(axis=0)
    mean_normals = np.array(
        [
            np.nanmean(normals[active[:, j], j], axis=0) if touched[j] else np.zeros(3)
            for j in range(len(fingers))
        ]
    )
    reference = (
        fingers.index("thumb")
        if "thumb" in fingers and touched[fingers.index("thumb")]
        else int(np.argmax(touched))
    )
    contacts = []
    for j, finger in enumerate(fingers):
        if finger == "thumb" and j == reference:
            role = Role.THUMB
        elif j == reference or float(mean_normals[j] @ mean_normals[reference]) < -0.3:
            role = Role.OPPOSING
        else:
            role = Role.SUPPORTING
        contacts.append(SkillContact(finger=finger, role=role, mu=mu))
    return tuple(contacts)


# ---------------------------------------------------------------------- wrench


def _external_wrench(
    demo: Demonstration,
    t: FloatArray,
    rel_rot: Rotation,
    rel_pos: FloatArray,
    R0: Rotation,
    s: ExtractionSettings,
) -> FloatArray:
    """The wrench on the object besides the contacts, object frame, about its origin (n, 6).

    Weight minus the inertial force of the centre of mass, and minus the Euler torque
    I α + ω × I ω; zero where the mass is unknown.
    """
    if demo.mass_kg is None:
        return np.zeros((len(t), 6))
    m = demo.mass_kg
    R_world = R0 * rel_rot
    com_world = R0.apply(rel_pos) + R_world.apply(demo.com_obj)
    acc_world = second_derivative(com_world, s.dt_s, s.smooth_s)
    # Body angular velocity from the rotation between neighbouring samples, then smoothed.
    step = (R_world[:-1].inv() * R_world[1:]).as_rotvec() / s.dt_s
    omega_body = smooth(
        np.concatenate([step[:1], 0.5 * (step[:-1] + step[1:]), step[-1:]]), s.dt_s, s.smooth_s
    )
    alpha_body = derivative(omega_body, s.dt_s, s.smooth_s)
    force_obj = R_world.inv().apply(m * (demo.gravity_world - acc_world))
    inertia = demo.inertia_obj
    euler = alpha_body @ inertia.T + np.cross(omega_body, omega_body @ inertia.T)
    moment = np.cross(demo.com_obj, force_obj) - euler
    return np.concatenate([force_obj, moment], axis=1)
