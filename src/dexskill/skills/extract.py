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
from dexskill.skills.forces import RestTracks, skill_from_geometry
from dexskill.skills.model import Skill
from dexskill.skills.phases import (
    ContactState,
    Phase,
    PhaseContact,
    RestContact,
    RestSource,
    Role,
    SkillContact,
)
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
        rest_on_m: the overlap of the palm's (or a support's) geoms with the object's that starts
            a rest contact [m]; a recording holds no force for it, so its geometry decides.
        rest_off_m: the overlap below which it ends [m].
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
    rest_on_m: float = 5e-5
    rest_off_m: float = 2e-5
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
        high = as_float(self.rest_on_m, "extraction rest_on_m", minimum=0.0, maximum=0.01, unit="m")
        low = as_float(self.rest_off_m, "extraction rest_off_m", minimum=0.0, maximum=high, unit="m")
        object.__setattr__(self, "rest_on_m", high)
        object.__setattr__(self, "rest_off_m", low)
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
    tracks = [
        _track_states(
            debounce(raw_active[:, j] & np.all(np.isfinite(points_w[:, j]), axis=1), raw_run),
            points_w[:, j],
            normals_w[:, j],
            demo.T_world_tip[:, j],
            R_raw,
            x_raw,
            dt_raw,
            raw_run,
            s,
        )
        for j in range(k)
    ]
    codes_raw, slip_raw, points_raw, normals_raw = (
        np.stack(parts, axis=1) for parts in zip(*tracks, strict=True)
    )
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
    rests = _rest_tracks(demo, t_raw, R_raw, x_raw, dt_raw, raw_run, nearest, t, mu, s)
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
        rests=rests,
    )


# ---------------------------------------------------------------------- one contact track


def _track_states(
    on: BoolArray,
    points_w: FloatArray,
    normals_w: FloatArray,
    T_world_body: FloatArray,
    R_raw: Rotation,
    x_raw: FloatArray,
    dt_raw: float,
    raw_run: int,
    s: ExtractionSettings,
) -> tuple[NDArray[np.uint8], FloatArray, FloatArray, FloatArray]:
    """One track's states, at the demonstration's rate, from its contact against a body of the hand.

    Args:
        on: where the track touches (n,).
        points_w: its contact points, world [m] (n, 3).
        normals_w: its inward normals, world (n, 3).
        T_world_body: the pose of the body the contact lies on (a fingertip, the palm) (n, 4, 4).
        R_raw: the object's orientation per sample.
        x_raw: the object's position per sample [m] (n, 3).
        dt_raw: the sample period [s].
        raw_run: the shortest run kept [samples].
        s: the settings.

    Returns:
        The state codes (n,), the material points' relative velocity (object minus body,
        object frame) [m/s] (n, 3), the smoothed points (n, 3) and normals (n, 3), object
        frame; NaN where not touching.
    """
    n = len(on)
    codes = np.zeros(n, dtype=np.uint8)
    slip = np.full((n, 3), np.nan)
    points = np.full((n, 3), np.nan)
    normals = np.full((n, 3), np.nan)
    R_body = Rotation.from_matrix(T_world_body[:, :3, :3])
    p_obj = R_raw.inv().apply(points_w - x_raw)
    p_body = R_body.inv().apply(points_w - T_world_body[:, :3, 3])
    n_obj = R_raw.inv().apply(normals_w)
    for start, stop in true_runs(on):
        span = slice(start, stop)
        v_obj = derivative(p_obj[span], dt_raw, s.smooth_s)
        v_body = derivative(p_body[span], dt_raw, s.smooth_s)
        # Material points' relative velocity, object minus the body, object frame.
        rel = R_raw[span].inv().apply(R_body[span].apply(v_body)) - v_obj
        slide_speed = np.linalg.norm(rel, axis=1)
        move_speed = np.linalg.norm(v_obj, axis=1)
        # Thresholds stay above this contact's own noise floor (a glove's jitter, say).
        noise_obj = speed_noise(p_obj[span], dt_raw, s.smooth_s)
        noise_rel = float(np.hypot(noise_obj, speed_noise(p_body[span], dt_raw, s.smooth_s)))
        slide_on, slide_off = _thresholds(s.slide_on_m_s, s.slide_off_m_s, noise_rel, s.noise_factor)
        move_on, move_off = _thresholds(s.move_on_m_s, s.move_off_m_s, noise_obj, s.noise_factor)
        sliding = refine_runs(debounce(hysteresis(slide_speed, slide_on, slide_off), raw_run), slide_speed)
        sliding = drop_short_travel(sliding, slide_speed, dt_raw, s.min_travel_m)
        moving = refine_runs(debounce(hysteresis(move_speed, move_on, move_off), raw_run), move_speed)
        moving = drop_short_travel(moving, move_speed, dt_raw, s.min_travel_m)
        code = np.where(
            sliding,
            ContactState.SLIDING.code,
            np.where(moving, ContactState.ROLLING.code, ContactState.FIXED.code),
        ).astype(np.uint8)
        codes[span] = debounce_codes(code, raw_run)
        slip[span] = rel
        points[span] = smooth(p_obj[span], dt_raw, s.smooth_s)
        n_s = smooth(n_obj[span], dt_raw, s.smooth_s)
        normals[span] = n_s / np.linalg.norm(n_s, axis=1, keepdims=True)
    return codes, slip, points, normals


def _rest_tracks(
    demo: Demonstration,
    t_raw: FloatArray,
    R_raw: Rotation,
    x_raw: FloatArray,
    dt_raw: float,
    raw_run: int,
    nearest: NDArray[np.intp],
    t: FloatArray,
    mu: float,
    s: ExtractionSettings,
) -> RestTracks:
    """The palm's and the support's contacts on the skill's grid; only those that ever touch.

    A rest contact touches while its bodies overlap by ``rest_on_m`` (until below
    ``rest_off_m``): a recording holds no force for it. Its states come as a fingertip's do,
    but are not merged with the fingertips' transitions: they make no phases.
    """
    assert demo.rest_depth_m is not None and demo.rest_points_world is not None
    assert demo.rest_normals_world is not None and demo.T_world_rest is not None
    sources: list[RestSource] = []
    codes_k: list[NDArray[np.uint8]] = []
    rel_k: list[FloatArray] = []
    points_k: list[FloatArray] = []
    normals_k: list[FloatArray] = []
    for j, source in enumerate(demo.rest_sources):
        on = debounce(
            hysteresis(demo.rest_depth_m[:, j], s.rest_on_m, s.rest_off_m)
            & np.all(np.isfinite(demo.rest_points_world[:, j]), axis=1),
            raw_run,
        )
        if not on.any():
            continue
        points_w = interp_valid(t_raw, demo.rest_points_world[:, j : j + 1], t_raw)[:, 0]
        normals_w = interp_valid(t_raw, demo.rest_normals_world[:, j : j + 1], t_raw)[:, 0]
        codes_j, rel_j, points_j, normals_j = _track_states(
            on, points_w, normals_w, demo.T_world_rest[:, j], R_raw, x_raw, dt_raw, raw_run, s
        )
        sources.append(source)
        codes_k.append(codes_j[nearest])
        rel_k.append(sample_rows(t_raw, rel_j, t, nearest))
        points_k.append(sample_rows(t_raw, points_j, t, nearest))
        normals_k.append(sample_rows(t_raw, normals_j, t, nearest))
    if not sources:
        return RestTracks.none(len(t))
    codes = np.stack(codes_k, axis=1)
    active = codes > 0
    rel = fill_nearest(np.stack(rel_k, axis=1), active)
    points = fill_nearest(np.stack(points_k, axis=1), active)
    normals = fill_nearest(np.stack(normals_k, axis=1), active)
    normals /= np.linalg.norm(normals, axis=-1, keepdims=True)
    speed = np.linalg.norm(rel, axis=-1, keepdims=True)
    sliding = (codes == ContactState.SLIDING.code)[..., None]
    slip = np.where(sliding & (speed > 1e-12), rel / np.maximum(speed, 1e-12), np.nan)
    return RestTracks(
        contacts=tuple(RestContact(source=source, mu=mu) for source in sources),
        points_obj=points,
        normals_obj=normals,
        state_codes=codes,
        slip_obj=slip,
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
