"""Skill transfer, IAS flow 2: plan a stored skill for a hand of another structure.

:func:`transfer` maps the skill's contact roles onto the hand's fingers, places each
contact on the object where that finger reaches it (the skill's own contact as the
preference), keeps the skill's object trajectory, moves each contact point with the
object phase by phase (fixed contacts ride on it, rolling and sliding ones follow the
skill's drift over the surface), solves the tip paths by IK and re-solves the internal
forces on the new contacts. :func:`dexskill.skills.execute.execute` runs the plan.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from dexskill.core.config import as_float, parse_toml
from dexskill.core.errors import ConfigError
from dexskill.grasp import Method
from dexskill.hands import HandModel
from dexskill.hands.allegro import FINGERS
from dexskill.hands.hand_model import HandKind
from dexskill.planning import GraspPlan, plan_grasp
from dexskill.planning.planner import MIN_LENGTH_M
from dexskill.sim import load_object
from dexskill.sim.object_geometry import ObjectGeometry
from dexskill.sim.objects import ObjectSpec, Shape, object_from_dict
from dexskill.sim.world_config import AXIS_ACROSS_FINGERS
from dexskill.skills.clearance import LinkClearance
from dexskill.skills.forces import SkillForces, solve_skill_forces
from dexskill.skills.hand_ik import HandIK, IKSolution
from dexskill.skills.model import Skill
from dexskill.skills.phases import ContactState, Phase, PhaseContact, Role, SkillContact, tangent_frames
from dexskill.skills.placement import (
    LINK_OVERLAP_M,
    REACH_TOLERANCE_M,
    facing_contacts,
    outside_sensing_rad,
    palm_gap_m,
    reachable_shift,
    surface_along,
)

FloatArray = NDArray[np.float64]

PLACEMENTS = ("auto", "skill", "planner")
"""How the contacts are placed on the object (:func:`transfer`)."""

PLAN_PERIOD_S = 0.02
"""The plan's sample period [s]; execution interpolates between samples."""

APPROACH_CLEARANCE_M = 0.012
"""How far off its contact a finger waits, along the normal, while its track does not touch [m]."""

LIFT_OFF_M = 0.002
"""How far off the surface a finger waits after it lets go while the others hold on [m]."""

APPROACH_S = 0.3
"""How long a finger takes from its waiting place to its contact, and back [s]."""

PLAN_F0_N = 0.8
"""The smallest normal force the plan asks of a touching contact [N].

The skill's own f0 (0.1 N) is below what a tactile pad resolves against its noise; the
executing hand needs a grip it can sense.
"""

LEANING_FORCE_N = 50.0
"""A demonstration whose fingertips would need more than this to carry the load leaned on
something else: its palm or links [N]."""

MAX_START_SHIFT_M = 0.03
"""Where a link sinks into the object along the path (deeper than the placement's
LINK_OVERLAP_M), the object's start moves out of the deepest link, step by step, up to
this far from the hand's site [m]."""

WARM_ITERATIONS = 12
"""IK steps for a plan sample warm-started from the one before (the first gets 60)."""

CLEARANCE_EVERY = 10
"""Every this many touching samples of the path are checked for links in the object."""

UNSOLVED_BRIDGE_S = 0.1
"""A balance lost for no longer than this is bridged from the samples around it [s]."""

PALM_SUPPORT_M = 0.012
"""A hand whose palm lies within this below the object can lean it on the palm, as a
demonstrator's hand did [m] (the object's bounding box, so a round object counts as nearer)."""

ROLL_PASSES = 4
"""How often a path with rolling contacts is solved again, its contacts moved back by part of
the planned tips' slip over the object (:func:`_slipped_m`)."""

ROLL_STEP = 0.5
"""The part of its tip's slip each pass moves a contact back by [-]. The slip shrinks by
(1 + r/ρ − β) times the move (tip radius r, the object's radius of curvature ρ, β the
share of its aim the pad turns by, 0–1): 0.4–1.4 on the rolls' roller and cylinders, so a
whole step can overshoot and half a step cannot."""


FACING_FALLBACK_M = 0.08
"""A robot finger that falls short of the skill's contact by less than this looks for the
nearest point its pad faces (:func:`dexskill.skills.placement.facing_contacts`) [m]."""

FRICTION_MARGIN = 2.0
"""The plan solves the forces with μ divided by this: a margin against slip [-]."""

SUPPORT_FLOOR = 0.5
"""The share of its force target the supporting thumb keeps, however little the fingers push
on it, for an object no heavier than the skill's [-]."""

HEAVY_SUPPORT_FLOOR = 1.0
"""The same for a heavier object [-]: its extra weight rests on the thumb, which at half its
target backs off under it, and the object sinks 10 mm into the grip (0.22 kg for 0.15 kg).
Also for a thumb the fingers do not oppose (:func:`_thumb_opposed`)."""


@dataclass(frozen=True, eq=False)
class TransferPlan:
    """A skill planned for one hand: object path, contacts, tip paths, joints and forces.

    Per-sample arrays have ``m`` rows on ``t_s`` and one column per assigned track.

    Attributes:
        skill: the skill's name.
        hand: the hand.
        spec: the object.
        feasible: the hand can do the skill; False with ``reason`` when it cannot.
        reason: why not; None when feasible.
        tracks: the skill's contact track of each column.
        fingers: the hand's finger (0 index … 3 thumb) of each column.
        t_s: sample times [s] (m,).
        object_pos_palm: the planned object position, palm frame [m] (m, 3).
        object_quat_palm: its orientation, w x y z (m, 4).
        active: whether each column touches (m, c).
        points_obj, normals_obj: each contact and its inward normal, object frame (m, c, 3).
        tip_palm: the nominal tip centres, palm frame [m] (m, c, 3), off the surface by the
            pad radius where touching, by :data:`APPROACH_CLEARANCE_M` more where not.
        q: the joint trajectory [rad] (m, 16).
        ik_error_m: each tip's distance to its target [m] (m, c).
        force_n: the normal-force target of each contact [N] (m, c); 0 where not touching.
        c: the re-solved intensities, normal, t1, t2 [N] (m, c, 3).
        residual: max |W c + f| per sample (m,).
        seconds: planning time [s].
        dropped: the skill's tracks no finger of this hand reaches, each with the reason;
            the other contacts carry their load.
        tip_compliance: K⁻¹ Jᵀ of each tip over its finger's joints at ``q`` [rad/N]
            (m, c, 4, 3): the joint offset under which the position servo (stiffness K)
            presses the tip with a force, palm frame, on a contact that does not give.
        no_margin_s: how long the forces hold only with the full friction estimate, no
            margin (:data:`FRICTION_MARGIN`) [s].
        notes: how the placement was chosen where it was not the default.
        support_kept: the object stays on the world's support all through (``keep_support``):
            the fingers grip and move on it, and the support carries what they do not.
        support_floor: the share of its force target the supporting thumb keeps [-]
            (:data:`SUPPORT_FLOOR`; :data:`HEAVY_SUPPORT_FLOOR` for an object heavier than the
            skill's, or where the fingers' planned forces push the thumb less than its own along
            its normal: :func:`_thumb_opposed`).
        rolling: where each column's contact rolls over a robot's rigid tip (m, c); empty for
            a human hand, whose soft pads did what the skill recorded. The executor keeps these
            tips' material at the contact on its planned path (:mod:`dexskill.skills.execute`).
    """

    skill: str
    hand: HandModel
    spec: ObjectSpec
    feasible: bool
    reason: str | None
    tracks: tuple[int, ...] = ()
    fingers: tuple[int, ...] = ()
    t_s: FloatArray = field(default_factory=lambda: np.zeros(0))
    object_pos_palm: FloatArray = field(default_factory=lambda: np.zeros((0, 3)))
    object_quat_palm: FloatArray = field(default_factory=lambda: np.zeros((0, 4)))
    active: NDArray[np.bool_] = field(default_factory=lambda: np.zeros((0, 0), dtype=bool))
    points_obj: FloatArray = field(default_factory=lambda: np.zeros((0, 0, 3)))
    normals_obj: FloatArray = field(default_factory=lambda: np.zeros((0, 0, 3)))
    tip_palm: FloatArray = field(default_factory=lambda: np.zeros((0, 0, 3)))
    q: FloatArray = field(default_factory=lambda: np.zeros((0, 16)))
    ik_error_m: FloatArray = field(default_factory=lambda: np.zeros((0, 0)))
    force_n: FloatArray = field(default_factory=lambda: np.zeros((0, 0)))
    c: FloatArray = field(default_factory=lambda: np.zeros((0, 0, 3)))
    residual: FloatArray = field(default_factory=lambda: np.zeros(0))
    seconds: float = 0.0
    dropped: tuple[tuple[int, str], ...] = ()
    tip_compliance: FloatArray = field(default_factory=lambda: np.zeros((0, 0, 4, 3)))
    no_margin_s: float = 0.0
    notes: tuple[str, ...] = ()
    support_kept: bool = False
    support_floor: float = SUPPORT_FLOOR
    rolling: NDArray[np.bool_] = field(default_factory=lambda: np.zeros((0, 0), dtype=bool))

    @property
    def duration_s(self) -> float:
        """The plan's length [s]."""
        return float(self.t_s[-1]) if self.t_s.size else 0.0

    def to_json(self) -> dict[str, Any]:
        """The plan's summary: feasibility, the finger of each track, reach and force figures."""
        doc: dict[str, Any] = {
            "skill": self.skill,
            "hand": self.hand.name,
            "object": self.spec.name,
            "feasible": self.feasible,
            "reason": self.reason,
            "seconds": round(self.seconds, 4),
        }
        if self.feasible:
            doc["fingers"] = {
                str(t): FINGERS[f].label for t, f in zip(self.tracks, self.fingers, strict=True)
            }
            doc["duration_s"] = self.duration_s
            touching = self.active
            doc["ik_error_max_mm"] = float(np.max(self.ik_error_m[touching], initial=0.0) * 1000)
            doc["force_max_n"] = float(np.max(self.force_n, initial=0.0))
            solved = self.residual[np.isfinite(self.residual)]
            doc["residual_max"] = float(np.max(solved, initial=0.0))
            doc["unbalanced_s"] = round(
                float(np.sum(~np.isfinite(self.residual) & (self.active.sum(axis=1) >= 2)))
                * (self.t_s[1] - self.t_s[0] if self.t_s.size > 1 else 0.0),
                3,
            )
            doc["no_margin_s"] = round(self.no_margin_s, 3)
            doc["notes"] = list(self.notes)
            doc["support_kept"] = self.support_kept
            doc["dropped"] = [{"track": track, "reason": why} for track, why in self.dropped]
        return doc


def assign_fingers(
    skill: Skill, fingers: tuple[int, ...] = (0, 1, 2, 3)
) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """Map the skill's touching tracks onto a hand's fingers by role.

    The thumb's track goes to the thumb; every other track to the finger of its name
    when the hand has it, else to the free fingers in order.

    Args:
        skill: the skill.
        fingers: the hand's fingers (0 index, 1 middle, 2 ring, 3 thumb).

    Returns:
        The tracks and, in the same order, their fingers.

    Raises:
        ConfigError: the skill needs more contacts than the hand has fingers, or a thumb
            the hand lacks (its message is the reason the hand cannot).
    """
    used = [i for i in range(len(skill.contacts)) if skill.active[:, i].any()]
    labels = {FINGERS[f].label: f for f in fingers}
    if len(used) > len(fingers):
        raise ConfigError(
            f"the skill touches with {len(used)} contacts and the hand has {len(fingers)} fingers"
        )
    thumbs = [i for i in used if skill.contacts[i].role is Role.THUMB]
    if len(thumbs) > 1:
        raise ConfigError(f"the skill has {len(thumbs)} thumb contacts; a hand has one thumb")
    out: dict[int, int] = {}
    if thumbs:
        if "thumb" not in labels:
            raise ConfigError("the skill opposes a thumb and the hand has none")
        out[thumbs[0]] = labels["thumb"]
    for i in used:
        if i in out:
            continue
        name = skill.contacts[i].finger
        if name in labels and labels[name] not in out.values() and name != "thumb":
            out[i] = labels[name]
    free = [f for f in fingers if f not in out.values() and FINGERS[f].label != "thumb"]
    for i in used:
        if i not in out:
            if not free:
                raise ConfigError(f"no finger left for the skill's {skill.contacts[i].finger} contact")
            out[i] = free.pop(0)
    tracks = tuple(sorted(out))
    return tracks, tuple(out[t] for t in tracks)


def _long_runs(mask: NDArray[np.bool_], length: int) -> NDArray[np.bool_]:
    """The samples of ``mask`` that lie in a run of more than ``length`` true samples."""
    out = np.zeros_like(mask)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(int), [0]])))
    for start, stop in zip(edges[::2], edges[1::2], strict=True):
        if stop - start > length:
            out[start:stop] = True
    return out


def _clearance_m(active: NDArray[np.bool_]) -> FloatArray:
    """How far off its contact each column waits where it does not touch [m] (m, c).

    :data:`APPROACH_CLEARANCE_M`, except after a column leaves while two others still hold
    the object: that finger lifts off by :data:`LIFT_OFF_M`, as a demonstrator's finger
    that loses its touch mid-grasp stays by the object rather than opening.
    """
    m, cols = active.shape
    out = np.full((m, cols), APPROACH_CLEARANCE_M)
    for col in range(cols):
        on = np.flatnonzero(active[:, col])
        if on.size == 0 or on[-1] + 1 >= m:
            continue
        others = np.delete(active, col, axis=1).sum(axis=1)
        if others[on[-1] + 1] >= 2:
            out[on[-1] + 1 :, col] = LIFT_OFF_M
    return out


def _contact_weight(t: FloatArray, active: NDArray[np.bool_]) -> FloatArray:
    """1 where a column touches, ramping over :data:`APPROACH_S` before it touches and after (m, c)."""
    weight = active.astype(float)
    for col in range(active.shape[1]):
        on = np.flatnonzero(active[:, col])
        if on.size == 0:
            continue
        before = t < t[on[0]]
        weight[before, col] = np.clip(1.0 - (t[on[0]] - t[before]) / APPROACH_S, 0.0, 1.0)
        after = t > t[on[-1]]
        weight[after, col] = np.clip(1.0 - (t[after] - t[on[-1]]) / APPROACH_S, 0.0, 1.0)
    return weight


SUPPORT_GAP_M = 0.003
"""The least gap between the tip spheres of a pinch and its added support [m]."""

SUPPORT_ADDED = "transfer_support_finger"
"""The provenance key of a skill to which :func:`with_supporting_finger` added a track."""


def with_supporting_finger(
    skill: Skill,
    beside: int,
    point_obj: FloatArray,
    normal_obj: FloatArray,
    *,
    finger: str = "middle",
) -> Skill:
    """The skill with one more contact track: ``finger`` at a point of its own, touching as ``beside`` does.

    A two-finger pinch of point contacts holds no moment about the line between them; a
    hand that pinches with fingertips adds a third, which touches when the track beside it
    does, with its state, and no demonstrated load: the forces are solved again on the new
    hand's contacts.

    Args:
        skill: the skill.
        beside: the track whose timing and state the new finger takes (the pinch's finger).
        point_obj: the new contact, object frame [m] (3,); it rides on the object.
        normal_obj: its inward unit normal, object frame (3,).
        finger: the new track's finger.

    Returns:
        The skill with the track appended (index ``len(skill.contacts)``); its provenance
        names the finger under :data:`SUPPORT_ADDED`.

    Raises:
        ConfigError: ``beside`` is not a track of the skill.
    """
    k = len(skill.contacts)
    if not 0 <= beside < k:
        raise ConfigError(f"with_supporting_finger: beside must be a track 0..{k - 1}, got {beside}")
    mu = skill.contacts[beside].mu

    def append(values: Any, column: Any = None) -> Any:
        column = values[:, beside] if column is None else column
        return np.concatenate([values, np.asarray(column)[:, None]], axis=1)

    on = skill.active[:, beside, None]
    zero_c = np.where(on, 0.0, np.nan) * np.ones((1, 3))
    points = np.where(on, np.asarray(point_obj, dtype=float)[None, :], np.nan)
    normals = np.where(on, np.asarray(normal_obj, dtype=float)[None, :], np.nan)
    phases = tuple(
        dataclasses.replace(
            phase,
            contacts=phase.contacts
            + tuple(PhaseContact(k, pc.state, pc.slip_obj) for pc in phase.contacts if pc.index == beside),
        )
        for phase in skill.phases
    )
    return dataclasses.replace(
        skill,
        contacts=(*skill.contacts, SkillContact(finger, Role.SUPPORTING, mu)),
        active=append(skill.active),
        points_obj=append(skill.points_obj, points),
        normals_obj=append(skill.normals_obj, normals),
        state_codes=append(skill.state_codes),
        slip_obj=append(skill.slip_obj),
        c=append(skill.c, zero_c),
        tangents_obj=append(skill.tangents_obj),
        phases=phases,
        provenance={**skill.provenance, SUPPORT_ADDED: finger},
    )


def _under_load(skill: Skill, track: int, geometry: ObjectGeometry) -> tuple[FloatArray | None, FloatArray]:
    """The surface point the skill's load pushes towards, object frame [m], and its inward normal.

    Where a supporting finger carries the weight that a demonstrator's palm took: under the
    object, along the mean external force while ``track`` touches.
    """
    on = skill.active[:, track]
    force = skill.wrench_obj[on, :3].mean(axis=0) if on.any() else np.zeros(3)
    size = float(np.linalg.norm(force))
    if size < 1e-9:
        return None, np.zeros(3)
    down = force / size
    hit = geometry.ray_distance((down * 1.0)[None], (-down)[None])
    if not np.all(np.isfinite(hit)):
        return None, np.zeros(3)
    point, normal = surface_along(geometry, (down * (1.0 - float(hit[0])))[None], (-down)[None])
    if not np.all(np.isfinite(point)):
        return None, np.zeros(3)
    return point[0], normal[0]


def _pinch_with_support(
    skill: Skill,
    hand: HandModel,
    geometry: ObjectGeometry,
    tracks: tuple[int, ...],
    fingers: tuple[int, ...],
    pos0: FloatArray,
    quat0: FloatArray,
    q_start: FloatArray,
) -> dict[int, tuple[FloatArray, FloatArray]]:
    """Contacts for the thumb and the added support of a pinch, where this hand's pads face them.

    The pinch's finger keeps the skill's contact; the thumb goes where its pad faces the
    surface most nearly against that finger (the pinch's squeeze); the support goes where
    its pad faces the surface most nearly against the load (under the object), clear of
    the other two tips. A column keeps the skill's contact where its finger faces no point.

    Returns:
        The planned point and inward normal, object frame, of each column so placed.
    """
    ik = HandIK(hand)
    R0 = Rotation.from_quat(quat0, scalar_first=True).as_matrix()
    cols = {FINGERS[f].label: col for col, f in enumerate(fingers)}
    pinch = cols["index"]
    on = np.flatnonzero(skill.active[:, tracks[pinch]])
    sp, _ = surface_along(
        geometry, skill.points_obj[on[:1], tracks[pinch]], skill.normals_obj[on[:1], tracks[pinch]]
    )
    if not np.all(np.isfinite(sp)):
        return {}
    force = skill.wrench_obj[on, :3].mean(axis=0)
    up = -force / max(float(np.linalg.norm(force)), 1e-9)
    out: dict[int, tuple[FloatArray, FloatArray]] = {}
    taken: list[FloatArray] = []
    n_thumb = -up
    scores_of = (
        ("thumb", lambda n: float(n @ up)),  # pushing down the least
        ("index", lambda n: -float(n @ n_thumb)),  # the squeeze against the thumb
        ("middle", lambda n: -float(n @ n_thumb)),  # beside the index, against the thumb
    )
    for label, score_of in scores_of:
        col = cols[label]
        f = fingers[col]
        points, normals, tips = facing_contacts(ik, geometry, f, pos0, R0, q_start)
        if points.shape[0] == 0:
            continue
        clear = np.ones(points.shape[0], dtype=bool)
        for tip in taken:
            clear &= np.linalg.norm(tips - tip, axis=1) >= 2 * ik.pad_radius_m[f] + SUPPORT_GAP_M
        if not clear.any():
            continue
        scores = np.where(clear, [score_of(n) for n in normals], -np.inf)
        best = int(np.argmax(scores))
        if label == "thumb":
            n_thumb = normals[best]
        out[col] = (points[best], normals[best])
        taken.append(tips[best])
    return out


def _tripod_pose(
    spec: ObjectSpec, progress: Callable[[str], None] | None
) -> tuple[FloatArray, FloatArray, FloatArray] | None:
    """Where the Allegro's planned tripod holds a short cylinder: the pose and preshape for its pinch.

    The grasp planner puts index and middle side by side along a cylinder's axis and so
    plans none on one shorter than :data:`MIN_LENGTH_M`; its tripod on the same cylinder
    lengthened to that places the object where the thumb and the fingers face it.

    Returns:
        The object's position [m] (3,) and orientation w x y z (4,), palm frame, and the
        preshape [rad] (16,); None for another shape, or where no tripod is planned.
    """
    if spec.shape is not Shape.CYLINDER or spec.height is None or spec.height >= MIN_LENGTH_M:
        return None
    grasp = plan_grasp(
        dataclasses.replace(spec, name=f"{spec.name}-long", height=MIN_LENGTH_M), progress=progress
    )
    if not grasp.feasible or grasp.setup is None:
        return None
    setup = grasp.setup
    return (
        np.asarray(setup.object_pos, dtype=float),
        np.asarray(setup.object_quat, dtype=float),
        np.asarray(setup.q_preshape, dtype=float),
    )


def _rolled_pad(normal_palm: FloatArray, drift_palm: FloatArray, radius_m: float) -> FloatArray:
    """Where a tip's pad points after it has rolled ``drift_palm`` over the object without slip (3,).

    Rolling without slip moves the contact over the tip's sphere as far as over the object,
    so the pad (the tip's point that first touched) turns away from the contact's inward
    normal by the drift over the tip's radius, back along the drift. A pad kept facing the
    normal would drag the object along instead.

    Args:
        normal_palm: the contact's inward normal, palm frame (3,).
        drift_palm: the contact's drift over the object since it began to roll, palm frame [m] (3,).
        radius_m: the tip's radius [m].

    Returns:
        The pad's outward direction, palm frame, unit (3,).
    """
    along = drift_palm - (drift_palm @ normal_palm) * normal_palm
    length = float(np.linalg.norm(along))
    if length < 1e-9:
        return normal_palm
    angle = length / radius_m
    return np.cos(angle) * normal_palm - np.sin(angle) * along / length


def _slipped_m(
    tip_centres: FloatArray,
    tip_rotations: FloatArray,
    active: NDArray[np.bool_],
    points_obj: FloatArray,
    normals_obj: FloatArray,
    object_pos: FloatArray,
    R_t: Rotation,
) -> FloatArray:
    """How far each tip's material slips over the object at its contact, summed, object frame [m] (m, c, 3).

    Rolling without slip moves a tip's material point at the contact with the object's. Of
    each sample's step the difference of the two (the tip's from its pose, the object's from
    its path), tangential to the surface, is summed from the column's first touching sample;
    a step with either end off contact adds nothing.

    Args:
        tip_centres: each column's tip centre, palm frame [m] (m, c, 3).
        tip_rotations: each column's tip orientation, palm frame (m, c, 3, 3); it turns with
            the distal link.
        active: whether each column touches (m, c).
        points_obj, normals_obj: the contacts and their inward normals, object frame (m, c, 3).
        object_pos: the object's position, palm frame [m] (m, 3).
        R_t: the object's orientation per sample.

    Returns:
        The summed slip of each tip over the object.
    """
    m, cols = active.shape
    out = np.zeros((m, cols, 3))
    if m < 2:
        return out
    R = R_t.as_matrix()
    contact = object_pos[:, None, :] + np.einsum("mij,mcj->mci", R, points_obj)
    turn_obj = (R_t[1:] * R_t[:-1].inv()).as_rotvec()  # each step's turn [rad] (m - 1, 3)
    o_mid = 0.5 * (object_pos[1:] + object_pos[:-1])
    for col in range(cols):
        c_mid = 0.5 * (contact[1:, col] + contact[:-1, col])
        moved_obj = object_pos[1:] - object_pos[:-1] + np.cross(turn_obj, c_mid - o_mid)
        steps = np.einsum("mij,mkj->mik", tip_rotations[1:, col], tip_rotations[:-1, col])
        turn_tip = Rotation.from_matrix(steps).as_rotvec()
        t_mid = 0.5 * (tip_centres[1:, col] + tip_centres[:-1, col])
        moved_tip = tip_centres[1:, col] - tip_centres[:-1, col] + np.cross(turn_tip, c_mid - t_mid)
        step = R_t[:-1].inv().apply(moved_tip - moved_obj)
        n = normals_obj[:-1, col]
        step -= np.einsum("mj,mj->m", step, n)[:, None] * n
        on = active[1:, col] & active[:-1, col] & np.isfinite(step).all(axis=1)
        step[~on] = 0.0
        out[1:, col] = np.cumsum(step, axis=0)
    return out


SENSING_MARGIN_RAD = float(np.radians(5.0))
"""A robot finger whose contact comes within this of its pad's sensing area's edge looks for
a point its pad faces [rad]; one outside the edge is a "cannot"."""


def _servo_strain(
    ik: HandIK,
    q: FloatArray,
    fingers: tuple[int, ...],
    active: NDArray[np.bool_],
    c: FloatArray,
    force_n: FloatArray,
    normals_obj: FloatArray,
    tangents_obj: FloatArray,
    R_t: Rotation,
) -> tuple[float, int, int, int]:
    """The joint torque the planned contact forces ask, where it is largest against its servo's limit.

    Each touching contact's force on the object, ``c`` on its normal and tangents (its normal
    target alone where ``c`` has no balance), is what its finger's tip must push with: the
    joints give Jᵀ f of it.

    Returns:
        The torque [N m], and its sample, column and joint (0–15); 0 and zeros where nothing touches.
    """
    R = R_t.as_matrix()
    worst = (0.0, 0, 0, 0)
    ratio_worst = 0.0
    for row in np.flatnonzero(active.any(axis=1)).tolist():
        for col in np.flatnonzero(active[row]).tolist():
            n, t1, t2 = normals_obj[row, col], tangents_obj[row, col, 0], tangents_obj[row, col, 1]
            cc = c[row, col]
            f_obj = cc[0] * n + cc[1] * t1 + cc[2] * t2 if np.all(np.isfinite(cc)) else force_n[row, col] * n
            if not np.all(np.isfinite(f_obj)):
                continue
            f = fingers[col]
            tau = np.abs(ik.jacobian(q[row], f).T @ (R[row] @ f_obj))
            ratios = tau / ik.max_torque_nm[4 * f : 4 * f + 4]
            j = int(np.argmax(ratios))
            if ratios[j] > ratio_worst:
                ratio_worst = float(ratios[j])
                worst = (float(tau[j]), row, col, 4 * f + j)
    return worst


def _thumb_opposed(
    fingers: tuple[int, ...],
    active: NDArray[np.bool_],
    force_n: FloatArray,
    normals_obj: FloatArray,
    R_t: Rotation,
) -> bool:
    """Whether the fingers' planned forces push the thumb, along its normal, at least as hard as its own.

    The executor's supporting thumb presses what the other touching fingers push along its
    normal, kept to no less than a share of its target (:data:`SUPPORT_FLOOR`). That gives
    its planned force only where it opposes them: the Allegro's tripod thumb gets 1.02-1.07
    of its target so; the LEAP's, high on the bottle and 50° off the fingers' line, 0.34-0.66,
    and the bottle slid out of the grip. True as well where no thumb touches with another.
    The plan asks it of robot hands only: the demonstrator's own hand keeps its floor.

    Args:
        fingers: each column's finger.
        active: whether each column touches (m, c).
        force_n: the planned normal forces [N] (m, c).
        normals_obj: the inward normals, object frame (m, c, 3).
        R_t: the object's orientation per sample.
    """
    thumbs = [col for col, f in enumerate(fingers) if FINGERS[f].label == "thumb"]
    if not thumbs:
        return True
    k = thumbs[0]
    rows = active[:, k] & (active.sum(axis=1) >= 2) & (force_n[:, k] > 0.0)
    if not rows.any():
        return True
    normals = np.nan_to_num(np.einsum("mij,mcj->mci", R_t.as_matrix()[rows], normals_obj[rows]))
    others = np.delete(np.arange(len(fingers)), k)
    along = np.einsum(
        "mc,mcj,mj->m",
        np.where(active[rows][:, others], force_n[rows][:, others], 0.0),
        -normals[:, others],
        normals[:, k],
    )
    return bool(np.all(along >= force_n[rows, k]))


CONE_MARGINS = (1.4, 1.2, 1.0)
"""The friction margins tried, largest first, where a grip holds only in the exact cone [-]
(the box's margin of :data:`FRICTION_MARGIN` leaving none)."""


CONE_TOLERANCE_N = 1e-6
"""A tangential force this far outside its cone still counts as inside it [N]."""


def _outside_cone(c: FloatArray, active: NDArray[np.bool_], mu: list[float]) -> NDArray[np.bool_]:
    """The samples where a touching contact's solved force lies outside its Coulomb cone (m,).

    Args:
        c: the intensities, normal, t1, t2 [N] (m, k, 3); NaN where unsolved.
        active: whether each contact touches (m, k).
        mu: each contact's friction coefficient (k,).
    """
    tangential = np.linalg.norm(np.nan_to_num(c[:, :, 1:]), axis=2)
    excess = tangential - np.asarray(mu)[None, :] * np.nan_to_num(c[:, :, 0])
    # The cone solver's own tolerance puts a grip on the cone's edge up to ~1e-8 N outside it.
    return np.asarray(np.any(active & np.isfinite(c[:, :, 0]) & (excess > CONE_TOLERANCE_N), axis=1))


def _exact_cone_forces(
    forces: SkillForces,
    rows: NDArray[np.bool_],
    active: NDArray[np.bool_],
    t: FloatArray,
    phases: tuple[Phase, ...],
    points: FloatArray,
    normals: FloatArray,
    tangents: FloatArray,
    mu: list[float],
    wrench: FloatArray,
    f0: float,
) -> SkillForces:
    """``forces`` with ``rows`` solved again in the exact friction cone, at the largest margin that holds.

    Each margin of :data:`CONE_MARGINS` in turn (SOCP, Clarabel) gives the rows it solves
    their forces; rows that no margin solves become unsolved (NaN), so that the plan says no
    grip balances the load there.
    """
    c, residual = forces.c.copy(), forces.residual.copy()
    c[rows], residual[rows] = np.nan, np.nan
    left = rows.copy()
    for margin in CONE_MARGINS:
        rows_left = np.flatnonzero(left)
        if rows_left.size == 0:
            break
        # Only the samples still unsolved: each is its own problem, and the cone's solver is slow.
        cone = solve_skill_forces(
            t[rows_left],
            phases,
            points[rows_left],
            normals[rows_left],
            tangents[rows_left],
            [m_ / margin for m_ in mu],
            wrench[rows_left],
            f0_n=f0,
            method=Method.SOCP,
        )
        solved = np.isfinite(cone.c[:, :, 0]).all(axis=1, where=active[rows_left])
        c[rows_left[solved]], residual[rows_left[solved]] = cone.c[solved], cone.residual[solved]
        left[rows_left[solved]] = False
    return SkillForces(c, forces.status, residual)


def _fewer_unsensed(after: FloatArray, before: FloatArray) -> bool:
    """Whether ``after`` leaves fewer contacts outside their pads' sensing areas than ``before``.

    Or as many, none as far out. Both (m, c), from :func:`_sensing_miss`.
    """
    out_after, out_before = int((after.max(axis=0) > 0.0).sum()), int((before.max(axis=0) > 0.0).sum())
    return out_after < out_before or (out_after == out_before and float(after.max()) < float(before.max()))


def _sensing_miss(
    ik: HandIK,
    q: FloatArray,
    fingers: tuple[int, ...],
    active: NDArray[np.bool_],
    normals_obj: FloatArray,
    R_t: Rotation,
) -> FloatArray:
    """How far each touching contact lies outside its pad's sensing area at the planned joints [rad] (m, c).

    -inf where a column does not touch (:func:`dexskill.skills.placement.outside_sensing_rad`).
    """
    m, cols = active.shape
    out = np.full((m, cols), -np.inf)
    normals_palm = np.einsum("mij,mcj->mci", R_t.as_matrix(), normals_obj)
    for row in np.flatnonzero(active.any(axis=1)).tolist():
        frames = ik.pad_frames(q[row])[list(fingers)]
        miss = outside_sensing_rad(frames, np.nan_to_num(normals_palm[row]))
        out[row] = np.where(active[row], miss, -np.inf)
    return out


def skill_object(skill: Skill) -> ObjectSpec:
    """The object a skill was demonstrated on: its recorded description, else the shipped object it names.

    Args:
        skill: the skill.

    Returns:
        The object.

    Raises:
        ConfigError: the skill carries no description and names no shipped object.
    """
    text = skill.provenance.get("object_toml")
    source = f"skill {skill.name!r}: provenance object_toml"
    if isinstance(text, str):
        return object_from_dict(parse_toml(text, source=source), source=source)
    name = skill.provenance.get("object")
    if not name:
        raise ConfigError(f"skill {skill.name!r} names no object; give one (--object)")
    return load_object(str(name))


def _demonstrated_start(skill: Skill, hand: HandModel) -> bool:
    """Whether ``hand`` is the demonstrator's and the skill records where its object started."""
    demonstrator = hand.user is not None and skill.provenance.get("user") == hand.user.name
    recorded = skill.provenance.get("object_start_palm") is not None and skill.provenance.get("hand_json")
    return bool(demonstrator and recorded)


def _object_start(skill: Skill, hand: HandModel) -> tuple[FloatArray, FloatArray]:
    """Where the object starts in this hand's palm: the demonstration's own start on its own hand."""
    if _demonstrated_start(skill, hand):
        start = skill.provenance["object_start_palm"]
        return np.asarray(start[:3], dtype=float), np.asarray(start[3:], dtype=float)
    return np.asarray(hand.grasp_site_palm, dtype=float), AXIS_ACROSS_FINGERS.copy()


def _start_posture(hand: HandModel) -> FloatArray:
    """Where the reach search and the path's IK start [rad] (16,): a human hand's own tripod, else home.

    A human finger's DIP follows its PIP (:class:`HandIK`), which leaves it two ways to put
    its tip on a point; the demonstrator's tripod picks the one the demonstrator used.
    """
    q = np.asarray(hand.home_pose, dtype=float).copy()
    if hand.grasp_theta_rad is not None:  # rows index, the others (middle and ring), thumb
        for finger, row in enumerate((0, 1, 1, 2)):
            q[4 * finger + 1 : 4 * finger + 4] = hand.grasp_theta_rad[row]
    return np.clip(q, hand.lower_limits, hand.upper_limits)


def transfer(
    skill: Skill,
    hand: HandModel,
    *,
    spec: ObjectSpec | None = None,
    period_s: float = PLAN_PERIOD_S,
    f0_n: float = PLAN_F0_N,
    placement: str = "auto",
    grasp: GraspPlan | None = None,
    progress: Callable[[str], None] | None = None,
    start_shift_m: FloatArray | None = None,
    keep_support: bool = False,
) -> TransferPlan:
    """Plan ``skill`` for ``hand`` on ``spec`` (the skill's own object when None).

    Args:
        skill: the skill.
        hand: the hand that will do it.
        spec: the object; None loads the one the skill names (``provenance["object"]``).
        period_s: the plan's sample period [s].
        f0_n: the smallest normal force of a touching contact [N].
        placement: ``skill`` (the skill's own contacts, moved into the hand's reach),
            ``planner`` (the initial-grasp planner's tripod, :func:`dexskill.planning.plan_grasp`;
            the Allegro's only) or ``auto`` (the planner on the Allegro, else the skill's).
        grasp: the planner's grasp to use for ``planner`` placement; None plans it
            (:func:`dexskill.planning.plan_grasp`, cached per object).
        progress: called with a line on each stage of a grasp plan not in the cache.
        start_shift_m: start the object this far from the hand's site (or the planned tripod's
            pose, the contacts moving with it), palm frame [m] (3,);
            the plan moves it itself while a link runs into the object.
        keep_support: the object stays on its support, as a demonstration did whose object
            lay on one (the pen of seed 000 §4.2, pressed from above at μ 0.25, which no
            fingertip grip holds): where no grip of the fingertips balances the load, each
            touching contact gets the plan's least force and the support carries the rest.
            A skill does not record its object's support; the caller says so.

    Returns:
        The plan; ``feasible`` False with the reason when the hand cannot do the skill
        (too few fingers, a contact out of reach, forces that no grip balances).

    Raises:
        ConfigError: an unknown object, or options out of range.
    """
    started = time.perf_counter()
    # The plan reads the fingertips' c(t), and where it is unsolved takes the demonstrator to have
    # leaned on its palm: a skill's rest contacts (docs/skills.md) are not yet part of the plan.
    skill = skill.without_rests()
    start_shift_m = np.zeros(3) if start_shift_m is None else np.asarray(start_shift_m, dtype=float)
    period = as_float(period_s, "period_s", minimum=1e-3, maximum=0.2, unit="s")
    f0 = as_float(f0_n, "f0_n", minimum=0.0, maximum=20.0, unit="N")
    if placement not in PLACEMENTS:
        raise ConfigError(f"placement must be one of {', '.join(PLACEMENTS)}, got {placement!r}")
    if placement == "planner" and hand.kind is not HandKind.ALLEGRO:
        raise ConfigError(
            f"placement 'planner': the grasp planner plans the Allegro's tripod, not {hand.name}'s"
        )
    if spec is None:
        spec = skill_object(skill)
    geometry = ObjectGeometry.from_spec(spec)

    def cannot(reason: str) -> TransferPlan:
        return TransferPlan(skill.name, hand, spec, False, reason, seconds=time.perf_counter() - started)

    try:
        tracks, fingers = assign_fingers(skill)
    except ConfigError as exc:
        return cannot(str(exc))
    if len(tracks) < 2:
        return cannot(f"the skill touches with {len(tracks)} contact(s); a grasp needs two")
    # The Allegro's pinch of thumb and index gets the middle beside the index: two point
    # contacts hold no moment about their line, a planned tripod does.
    if placement != "skill" and hand.kind is HandKind.ALLEGRO and set(fingers) == {0, 3}:
        beside = tracks[fingers.index(0)]
        point, normal = _under_load(skill, beside, geometry)
        if point is not None:
            skill = with_supporting_finger(skill, beside, point, normal)
            tracks, fingers = assign_fingers(skill)
    plan_skill = skill.resample(period) if period < skill.duration_s else skill
    t = plan_skill.t_s
    m, cols = len(t), len(tracks)
    active = plan_skill.active[:, np.array(tracks)]

    # Where the object starts: the grasp planner's tripod on the Allegro, else the hand's own site.
    preset: dict[int, tuple[FloatArray, FloatArray]] = {}
    dropped: list[tuple[int, str]] = []
    notes: list[str] = []
    if SUPPORT_ADDED in skill.provenance:
        added = skill.provenance[SUPPORT_ADDED]
        notes.append(
            f"the {added} finger added beside the pinch's as a support, its force solved with the others"
        )
    # The planner plans a tripod: it serves a skill whose contacts take index, middle and thumb.
    tripod_skill = {0, 1, 3} <= set(fingers)
    own_start = False
    use_planner = placement == "planner" or (
        placement == "auto" and hand.kind is HandKind.ALLEGRO and tripod_skill
    )
    if use_planner and grasp is None:
        grasp = plan_grasp(spec, progress=progress)
    if use_planner and grasp is not None and (not grasp.feasible or grasp.setup is None):
        if placement == "planner":
            return cannot(f"the grasp planner finds no tripod of {hand.name} for {spec.name}: {grasp.reason}")
        if SUPPORT_ADDED not in skill.provenance:  # the pinch's own placement says where it goes
            notes.append(
                f"the grasp planner finds no tripod for {spec.name} ({grasp.reason}): the skill's contacts"
            )
        use_planner = False
    if use_planner and grasp is not None and grasp.setup is not None:
        pos0, quat0 = grasp.setup.object_pos + start_shift_m, grasp.setup.object_quat
        q_start = np.asarray(grasp.setup.q_preshape, dtype=float)
        R_start = Rotation.from_quat(quat0, scalar_first=True).as_matrix()
        planned = {pad.finger.value: pad for pad in grasp.contacts}
        keep = [col for col, f in enumerate(fingers) if f in planned]
        for col, f in enumerate(fingers):
            if f not in planned:
                dropped.append(
                    (tracks[col], f"the planned tripod of {hand.name} has no {FINGERS[f].label} finger")
                )
        if len(keep) < 2:
            return cannot(
                f"the skill's contacts meet only {len(keep)} finger(s) of {hand.name}'s planned tripod"
            )
        tracks = tuple(tracks[c] for c in keep)
        fingers = tuple(fingers[c] for c in keep)
        active = active[:, keep]
        cols = len(keep)
        for col, f in enumerate(fingers):
            pad = planned[f]
            preset[col] = (
                R_start.T @ (pad.point_palm - grasp.setup.object_pos),
                -(R_start.T @ pad.normal_palm),
            )
    else:
        pos0, quat0 = _object_start(skill, hand)
        own_start = _demonstrated_start(skill, hand)
        pos0 = pos0 + np.asarray(start_shift_m, dtype=float)
        q_start = _start_posture(hand)
        if SUPPORT_ADDED in skill.provenance:
            pose = _tripod_pose(spec, progress)
            if pose is not None:
                pos0, quat0, q_start = pose[0] + start_shift_m, pose[1], pose[2]
                notes.append(
                    f"the object starts where the planner's tripod holds {spec.name} lengthened to "
                    f"{MIN_LENGTH_M * 1000:.0f} mm"
                )
            preset.update(_pinch_with_support(skill, hand, geometry, tracks, fingers, pos0, quat0, q_start))

    # A robot hand's thumb stays on where the demonstrator's let go mid-grasp: the fingers
    # alone, on one side of the object, hold it only against the demonstrator's palm.
    held_on = np.zeros_like(active)
    if not own_start:
        for col, f in enumerate(fingers):
            on = np.flatnonzero(active[:, col])
            if FINGERS[f].label != "thumb" or on.size == 0:
                continue
            others = np.delete(active, col, axis=1).sum(axis=1)
            row = int(on[-1]) + 1
            while row < m and others[row] >= 2 and not active[row, col]:
                held_on[row, col] = True
                row += 1
        if held_on.any():
            active = active | held_on
            notes.append(
                f"the thumb stays on for {held_on.any(axis=1).sum() * period:.2f} s where the skill's let go"
            )

    # The object's path in the palm: the skill's motion relative to its start, from this start.
    R0 = Rotation.from_quat(quat0, scalar_first=True)
    R_rel = Rotation.from_quat(plan_skill.object_quat, scalar_first=True)
    R_t = R0 * R_rel
    object_pos = pos0 + R0.apply(plan_skill.object_pos_m)
    object_quat = R_t.as_quat(scalar_first=True)

    # A robot's rigid fingertip under position control does not slide on an object it carries:
    # the executor regulates normal forces, not slide friction, and a dragged pad pushes the
    # object (a thumb sliding along a roller's axis tilts it 5° about its cross axis). On the
    # starter skills the forces of every such slide held only as sticking anyway.
    stick_slides = hand.kind is not HandKind.HUMAN and not keep_support
    slid = stick_slides and bool(
        np.any(plan_skill.state_codes[:, np.array(tracks)] == ContactState.SLIDING.code)
    )
    if slid:
        notes.append("the skill's sliding contacts stick: their points held on the object")
    # Contacts: the skill's point of each track moved onto this object, then its drift over the surface.
    points = np.full((m, cols, 3), np.nan)
    normals = np.full((m, cols, 3), np.nan)
    for col, track in enumerate(tracks):
        rows = np.flatnonzero(active[:, col] & ~held_on[:, col])
        if rows.size == 0:
            continue
        p_skill = plan_skill.points_obj[:, track]
        n_skill = plan_skill.normals_obj[:, track]
        first, last_row = rows[0], rows[-1]
        if stick_slides:  # the contact holds its point on the object: its drift while sliding removed
            sliding = plan_skill.state_codes[:, track] == ContactState.SLIDING.code
            step = np.nan_to_num(np.diff(p_skill, axis=0, prepend=p_skill[:1]))
            step[~sliding] = 0.0
            p_skill = p_skill - np.cumsum(step, axis=0)
        # Off contact, a finger waits over the point it will touch, or over the one it left.
        after = (np.arange(m) > last_row)[:, None]
        p_rest = np.where(after, p_skill[last_row], p_skill[first])
        n_rest = np.where(after, n_skill[last_row], n_skill[first])
        p_all = np.where(active[:, col, None], p_skill, p_rest)
        n_all = np.where(active[:, col, None], n_skill, n_rest)
        p_all = np.where(np.isfinite(p_all), p_all, p_rest)
        n_all = np.where(np.isfinite(n_all), n_all, n_rest)
        sp, sn = surface_along(geometry, p_all, n_all)
        if not np.all(np.isfinite(sp)):
            return cannot(
                f"the skill's {skill.contacts[track].finger} contact finds no surface on {spec.name}"
            )
        points[:, col], normals[:, col] = sp, sn

    # Where a finger cannot reach the skill's contact, the nearest surface point it reaches instead.
    ik = HandIK(hand)
    firsts = [int(np.flatnonzero(active[:, col])[0]) if active[:, col].any() else 0 for col in range(cols)]
    # The demonstrator's own hand at the demonstration's start needs no check: it was there.
    clearance = None if use_planner or own_start else LinkClearance(hand, spec)
    shift, normals_new, short, q_seed = reachable_shift(
        ik, geometry, fingers, firsts, points, normals, object_pos, R_t, preset, q_start, clearance
    )
    near_miss = (short > REACH_TOLERANCE_M) & (short < FACING_FALLBACK_M)
    faced = dict(preset)

    def face(columns: list[int]) -> bool:
        """Give each of ``columns`` the surface point nearest its skill's contact that its pad faces."""
        added = False
        for col in columns:
            first = firsts[col]
            candidates, inward, _ = facing_contacts(
                ik, geometry, fingers[col], object_pos[first], R_t[first].as_matrix(), q_start
            )
            if candidates.shape[0]:
                best = int(np.argmin(np.linalg.norm(candidates - points[first, col], axis=1)))
                faced[col] = (candidates[best], inward[best])
                added = True
        return added

    # A robot finger that reaches nothing near the skill's contact takes the faced surface
    # point nearest it (the Allegro's thumb opposes from the palm's side, not the human's).
    if hand.kind is not HandKind.HUMAN and near_miss.any() and face(np.flatnonzero(near_miss).tolist()):
        shift, normals_new, short, q_seed = reachable_shift(
            ik, geometry, fingers, firsts, points, normals, object_pos, R_t, faced, q_start, clearance
        )
        notes.append("a finger short of the skill's contact takes the nearest point its pad faces")

    def walked(
        points: FloatArray, normals: FloatArray, shift: FloatArray, normals_new: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """The contacts moved by each column's shift at its first touch, their drift kept."""
        points, normals = points.copy(), normals.copy()
        for col in range(points.shape[1]):
            first = firsts[col]
            p_new, n_new = points[first, col] + shift[col], normals_new[col]
            if np.any(shift[col] != 0.0):
                drift = points[:, col] - points[first, col]
                turn = n_new + normals[:, col] - normals[first, col]
                turn /= np.linalg.norm(turn, axis=1, keepdims=True)
                points[:, col], normals[:, col] = surface_along(geometry, p_new + drift, turn)
        return points, normals

    skill_points, skill_normals = points, normals
    points, normals = walked(points, normals, shift, normals_new)
    # A finger that reaches no point of the surface leaves its load to the others, if a grasp remains.
    out_of_reach = (short > REACH_TOLERANCE_M) | ~np.isfinite(points).all(axis=(0, 2))
    thumb_col = [col for col, f in enumerate(fingers) if FINGERS[f].label == "thumb"]
    if out_of_reach.any():
        col = int(np.flatnonzero(out_of_reach)[0])
        why = (
            f"the {FINGERS[fingers[col]].label} finger of {hand.name} reaches no point of {spec.name} "
            f"near the skill's {skill.contacts[tracks[col]].finger} contact "
            f"({short[col] * 1000:.1f} mm short)"
        )
        if any(out_of_reach[c] for c in thumb_col) or cols - int(out_of_reach.sum()) < 2:
            return cannot(why)
        dropped += [(tracks[c], why) for c in np.flatnonzero(out_of_reach)]
        kept = np.flatnonzero(~out_of_reach)
        tracks = tuple(tracks[c] for c in kept)
        fingers = tuple(fingers[c] for c in kept)
        active, points, normals = active[:, kept], points[:, kept], normals[:, kept]
        held_on = held_on[:, kept]
        cols = len(kept)

    # Tip paths in the palm and the joints that reach them.
    codes = plan_skill.state_codes[:, np.array(tracks)]
    # A robot's rigid tip sphere rolls as the plan says only if its pad turns as it rolls; the
    # demonstrator's own soft pad did what the skill recorded.
    rolling_tips = hand.kind is not HandKind.HUMAN
    moving = active & np.isin(codes, (ContactState.ROLLING.code, ContactState.SLIDING.code))
    rolling = active & (codes == ContactState.ROLLING.code)

    def solve_path(
        points: FloatArray, normals: FloatArray
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
        """Tips and joints along the contacts (changed where a moving contact lands elsewhere)."""
        pts_palm = object_pos[:, None, :] + np.einsum("mij,mcj->mci", R_t.as_matrix(), points)
        nrm_palm = np.einsum("mij,mcj->mci", R_t.as_matrix(), normals)
        back = ik.pad_radius_m[np.array(fingers)][None, :] + (
            1.0 - _contact_weight(t, active)
        ) * _clearance_m(active)
        tips = pts_palm - nrm_palm * back[..., None]
        q = np.zeros((m, 16))
        error = np.zeros((m, cols))
        q_prev = q_seed
        mask = np.zeros(4, dtype=bool)
        mask[list(fingers)] = True
        target = np.zeros((4, 3))
        facing = np.zeros((4, 3))
        offset = np.zeros((cols, 3))
        rolled = np.zeros((cols, 3))  # each column's contact drift over the object while rolling [m]
        for row in range(m):
            target[list(fingers)] = tips[row]
            facing[list(fingers)] = nrm_palm[row]
            if row > 0 and rolling_tips:
                step = np.where((rolling[row] & active[row - 1])[:, None], points[row] - points[row - 1], 0.0)
                rolled += np.nan_to_num(step)
                for col in np.flatnonzero(np.any(rolled != 0.0, axis=1) & active[row]).tolist():
                    facing[fingers[col]] = _rolled_pad(
                        nrm_palm[row, col], R_t[row].apply(rolled[col]), ik.pad_radius_m[fingers[col]]
                    )
            solution = ik.solve(
                target, q_prev, mask, normals_palm=facing, iterations=60 if row == 0 else WARM_ITERATIONS
            )
            if np.max(solution.error_m) > REACH_TOLERANCE_M / 3:
                retry = ik.solve(target, q_seed, mask, normals_palm=facing, iterations=60)
                better = retry.error_m < solution.error_m
                if better.any():
                    merged = solution.q.copy()
                    for finger in np.flatnonzero(better):
                        merged[4 * finger : 4 * finger + 4] = retry.q[4 * finger : 4 * finger + 4]
                    solution = IKSolution(
                        merged, np.minimum(solution.error_m, retry.error_m), solution.iterations
                    )
            # A rolling or sliding contact need not land where the skill's did: the surface point
            # under the nearest tip is as good, and the contact goes on from there.
            for col in np.flatnonzero(
                moving[row] & (solution.error_m[list(fingers)] > REACH_TOLERANCE_M / 3)
            ).tolist():
                f = fingers[col]
                R = R_t[row].as_matrix()
                reached = R.T @ (ik.tips(solution.q)[f] - object_pos[row])
                n_obj = normals[row, col]
                radius = ik.pad_radius_m[f]
                sp, sn = surface_along(geometry, (reached + n_obj * radius)[None], n_obj[None])
                if not np.all(np.isfinite(sp)):
                    continue
                offset[col] += sp[0] - points[row, col]
                points[row, col], normals[row, col] = sp[0], sn[0]
                tips[row, col] = object_pos[row] + R @ (sp[0] - sn[0] * radius)
                nrm_palm[row, col] = R @ sn[0]
                solution.error_m[f] = float(np.linalg.norm(ik.tips(solution.q)[f] - tips[row, col]))
            q[row], q_prev = solution.q, solution.q
            error[row] = solution.error_m[list(fingers)]
            if row + 1 < m and np.any(offset != 0.0):
                for col in np.flatnonzero(np.any(offset != 0.0, axis=1) & active[row + 1]).tolist():
                    R = R_t[row + 1].as_matrix()
                    sp, sn = surface_along(
                        geometry, (points[row + 1, col] + offset[col])[None], normals[row + 1, col][None]
                    )
                    if np.all(np.isfinite(sp)):
                        points[row + 1, col], normals[row + 1, col] = sp[0], sn[0]
                        radius = ik.pad_radius_m[fingers[col]]
                        tips[row + 1, col] = object_pos[row + 1] + R @ (sp[0] - sn[0] * radius)
                        nrm_palm[row + 1, col] = R @ sn[0]
        return points, normals, tips, q, error

    points, normals, tips, q, error = solve_path(points, normals)

    def replanned(shift_m: FloatArray) -> TransferPlan:
        """This transfer again, with the object's start moved by ``shift_m``."""
        return transfer(
            skill,
            hand,
            spec=spec,
            period_s=period_s,
            f0_n=f0_n,
            placement=placement,
            grasp=grasp,
            progress=progress,
            start_shift_m=shift_m,
            keep_support=keep_support,
        )

    # The links, not only the pads: where one runs into the object, start the object farther
    # from the palm (the hand's own site is for an object of its own size) and plan again.
    if clearance is not None:
        check = np.unique(np.concatenate([[0], np.flatnonzero(active.any(axis=1))[::CLEARANCE_EVERY]]))
        depths = [clearance.deepest_m(q[r], object_pos[r], object_quat[r]) for r in check]
        worst = int(np.argmax(depths))
        if depths[worst] > LINK_OVERLAP_M:
            r = int(check[worst])
            push = clearance.push_m(q[r], object_pos[r], object_quat[r])
            step = push / max(float(np.linalg.norm(push)), 1e-9) * (depths[worst] + LINK_OVERLAP_M)
            moved = start_shift_m + step
            if float(np.linalg.norm(moved)) <= MAX_START_SHIFT_M:
                return replanned(moved)
            return cannot(
                f"{hand.name}'s links run {depths[worst] * 1000:.0f} mm into {spec.name} at "
                f"t = {t[r]:.2f} s, with the object's start moved up to {MAX_START_SHIFT_M * 1000:.0f} mm"
            )
        if np.any(start_shift_m != 0.0):
            notes.append(
                f"the object starts {float(np.linalg.norm(start_shift_m)) * 1000:.0f} mm from the hand's "
                "site, clear of the links"
            )
    if rolling_tips and clearance is not None and cols == skill_points.shape[1]:
        # A rigid tip touches its object where its joints let the pad face it; a contact
        # outside the pad's sensing area loads the finger unseen, and a finger closed on
        # touch presses on until the run ends for a contact it never read (the LEAP's ring
        # on the pen: its PIP at its -0.506-rad stop, the touch 48° across its pad). Such a
        # finger takes the nearest surface point its pad faces instead.
        miss = _sensing_miss(ik, q, fingers, active, normals, R_t)
        if (miss.max(axis=0) > -SENSING_MARGIN_RAD).any() and face(
            np.flatnonzero(miss.max(axis=0) > -SENSING_MARGIN_RAD).tolist()
        ):
            shift2, normals2, short2, seed2 = reachable_shift(
                ik,
                geometry,
                fingers,
                firsts,
                skill_points,
                skill_normals,
                object_pos,
                R_t,
                faced,
                q_start,
                clearance,
            )
            if np.all(short2 <= REACH_TOLERANCE_M):
                q_seed, seed_before = seed2, q_seed
                p2, n2 = walked(skill_points, skill_normals, shift2, normals2)
                if np.isfinite(p2).all():
                    path2 = solve_path(p2, n2)
                    miss2 = _sensing_miss(ik, path2[3], fingers, active, path2[1], R_t)
                    clear = all(
                        clearance.deepest_m(path2[3][r], object_pos[r], object_quat[r]) <= LINK_OVERLAP_M
                        for r in check
                    )
                    reached = np.max(path2[4][active], initial=0.0) <= REACH_TOLERANCE_M
                    if reached and clear and _fewer_unsensed(miss2, miss):
                        points, normals, tips, q, error = path2
                        miss = miss2
                        notes.append(
                            "a finger whose pad met its contact off the sensing area takes a point it faces"
                        )
                    else:
                        q_seed = seed_before
        unsensed = miss.max(axis=0) > 0.0
        if unsensed.any():
            worst_row, worst_col = (int(k) for k in np.unravel_index(int(np.argmax(miss)), miss.shape))
            why = (
                f"the {FINGERS[fingers[worst_col]].label} finger of {hand.name} touches {spec.name} "
                f"{np.degrees(miss[worst_row, worst_col]):.0f}° outside its pad's sensing area at "
                f"t = {t[worst_row]:.2f} s "
                "(its joints turn the pad no further), so its touch would go unsensed"
            )
            if any(unsensed[c] for c in thumb_col) or cols - int(unsensed.sum()) < 2:
                return cannot(why)
            # As a finger out of reach: its load goes to the others, and it stays open, off the object.
            dropped += [(tracks[c], why) for c in np.flatnonzero(unsensed)]
            kept = np.flatnonzero(~unsensed)
            for c in np.flatnonzero(unsensed).tolist():
                joints = slice(4 * fingers[c], 4 * fingers[c] + 4)
                q_seed[joints] = np.asarray(hand.home_pose, dtype=float)[joints]
            tracks = tuple(tracks[c] for c in kept)
            fingers = tuple(fingers[c] for c in kept)
            active, points, normals = active[:, kept], points[:, kept], normals[:, kept]
            held_on, codes, moving, rolling = (
                held_on[:, kept],
                codes[:, kept],
                moving[:, kept],
                rolling[:, kept],
            )
            cols = len(kept)
            points, normals, tips, q, error = solve_path(points, normals)
            depths = [clearance.deepest_m(q[r], object_pos[r], object_quat[r]) for r in check]
            if max(depths) > LINK_OVERLAP_M:
                r = int(check[int(np.argmax(depths))])
                return cannot(
                    f"{why}; without it, {hand.name}'s links run into {spec.name} at t = {t[r]:.2f} s"
                )
    far = active & (error > REACH_TOLERANCE_M)
    travel = object_pos[-1] - object_pos[0]
    if far.any() and use_planner and not np.any(start_shift_m) and np.linalg.norm(travel) > REACH_TOLERANCE_M:
        # The planned tripod holds the object where it starts; a path that carries it out of a
        # finger's reach may lie within reach when it ends where the tripod was planned.
        moved_plan = replanned(-travel)
        if moved_plan.feasible:
            return dataclasses.replace(
                moved_plan,
                notes=(
                    *moved_plan.notes,
                    f"the object starts {float(np.linalg.norm(travel)) * 1000:.0f} mm off the planned "
                    "tripod's pose, so that the skill's path ends there: the fingers reach all of it",
                ),
                seconds=time.perf_counter() - started,
            )
    if far.any():
        row, col = np.argwhere(far)[0]
        return cannot(
            f"the {FINGERS[fingers[col]].label} finger of {hand.name} cannot reach the skill's "
            f"{skill.contacts[tracks[col]].finger} contact at t = {t[row]:.2f} s "
            f"({error[row, col] * 1000:.1f} mm short)"
        )

    if rolling_tips and rolling.any():
        # A rigid tip rolls without slip, so the object moves with each tip's material at its
        # contact: where the planned joints make a tip slip over the object (a pad that turns
        # by less than it is aimed, a contact moved where the finger reaches), the object turns
        # other than planned, by the slip over its radius. Each pass moves the contacts back by
        # part of their tips' slip and solves the joints again.
        for _ in range(ROLL_PASSES):
            frames = [ik.tip_frames(q[row]) for row in range(m)]
            centres = np.array([c[list(fingers)] for c, _ in frames])
            turns = np.array([r[list(fingers)] for _, r in frames])
            slipped = _slipped_m(centres, turns, active, points, normals, object_pos, R_t)
            moved = points - ROLL_STEP * slipped
            p_new, n_new = surface_along(geometry, moved.reshape(-1, 3), normals.reshape(-1, 3))
            p_new, n_new = p_new.reshape(m, cols, 3), n_new.reshape(m, cols, 3)
            good = np.isfinite(p_new).all(axis=2, keepdims=True)
            points, normals, tips, q, error = solve_path(
                np.where(good, p_new, points), np.where(good, n_new, normals)
            )
    compliance = np.zeros((m, cols, 4, 3))
    for row in range(m):
        for col, f in enumerate(fingers):
            compliance[row, col] = ik.jacobian(q[row], f).T / ik.kp[4 * f : 4 * f + 4, None]

    # The internal forces on the new contacts: the skill's wrench, scaled to this object's mass.
    mass_ratio = spec.mass_kg / skill.mass_kg if skill.mass_kg else 1.0
    wrench = plan_skill.wrench_obj * mass_ratio
    phases = tuple(
        type(phase)(
            phase.t0_s,
            phase.t1_s,
            tuple(
                PhaseContact(tracks.index(pc.index), pc.state, pc.slip_obj)
                if not (stick_slides and pc.state is ContactState.SLIDING)
                else PhaseContact(tracks.index(pc.index), ContactState.FIXED)
                for pc in phase.contacts
                if pc.index in tracks
            )
            + tuple(
                PhaseContact(col, ContactState.FIXED)
                for col in range(cols)
                if held_on[(t >= phase.t0_s) & (t < phase.t1_s), col].any()
                and all(tracks.index(pc.index) != col for pc in phase.contacts if pc.index in tracks)
            ),
        )
        for phase in plan_skill.phases
    )
    # The world's contacts slide at this object's friction (its geoms take priority over the
    # pads'): a skill demonstrated on a grippier object grips this one no better than that.
    mu_full = [min(plan_skill.contacts[i].mu, spec.friction) for i in tracks]
    mu = [m_ / FRICTION_MARGIN for m_ in mu_full]
    tangents = tangent_frames(normals)
    forces = solve_skill_forces(t, phases, points, normals, tangents, mu, wrench, f0_n=f0)
    short_rows = (active.sum(axis=1) >= 2) & ~np.isfinite(forces.c[:, :, 0]).all(axis=1, where=active)
    if short_rows.any():  # without the margin where the margin leaves no grip
        full = solve_skill_forces(t, phases, points, normals, tangents, mu_full, wrench, f0_n=f0)
        c_all = np.where(short_rows[:, None, None], full.c, forces.c)
        residual = np.where(short_rows, full.residual, forces.residual)
        forces = SkillForces(c_all, forces.status, residual)
        # The LP's friction box admits a tangential force up to √2 μ c_n at its corners, and the
        # least-force grip takes them: with the margin halving μ that stays inside the real
        # cone, without it not (the LEAP's thumb high on the bottle, 1.19-1.41 μ c_n asked).
        # The demonstrator's own soft pads did what the skill recorded, corners and all.
        outside = short_rows & _outside_cone(forces.c, active, mu_full) & (hand.kind is not HandKind.HUMAN)
        if outside.any():
            asked = np.linalg.norm(forces.c[outside][:, :, 1:], axis=2) / (
                np.asarray(mu_full) * forces.c[outside][:, :, 0]
            )
            notes.append(
                f"the grip solved in the exact friction cone for {outside.sum() * period:.2f} s "
                f"(the friction box at the full μ asked up to {np.nanmax(asked):.2f} μ of a contact)"
            )
            forces = _exact_cone_forces(
                forces, outside, active, t, phases, points, normals, tangents, mu_full, wrench, f0
            )
    no_margin_s = float(short_rows.sum() * period)
    still_short = (active.sum(axis=1) >= 2) & ~np.isfinite(forces.c[:, :, 0]).all(axis=1, where=active)
    if still_short.any():
        # A demonstrated slide whose friction cannot carry the load on this hand's contacts:
        # the finger sticks instead (its contact still moves as the skill's does).
        sticking = tuple(
            type(phase)(
                phase.t0_s,
                phase.t1_s,
                tuple(PhaseContact(pc.index, ContactState.FIXED) for pc in phase.contacts),
            )
            for phase in phases
        )
        stuck = solve_skill_forces(t, sticking, points, normals, tangents, mu_full, wrench, f0_n=f0)
        forces = SkillForces(
            np.where(still_short[:, None, None], stuck.c, forces.c),
            forces.status,
            np.where(still_short, stuck.residual, forces.residual),
        )
        fixed_rows = still_short & np.isfinite(stuck.c[:, :, 0]).all(axis=1, where=active)
        if fixed_rows.any():
            notes.append(f"sliding contacts solved as sticking for {fixed_rows.sum() * period:.2f} s")

    two_or_more = active.sum(axis=1) >= 2
    # A grip that needs more than LEANING_FORCE_N is no grip: an ill-posed balance, not a target.
    absurd = two_or_more & (np.where(active, np.nan_to_num(forces.c[:, :, 0]), 0.0) > LEANING_FORCE_N).any(
        axis=1
    )
    if absurd.any():
        forces = SkillForces(
            np.where(absurd[:, None, None], np.nan, forces.c),
            forces.status,
            np.where(absurd, np.nan, forces.residual),
        )
    unsolved = two_or_more & ~np.isfinite(forces.c[:, :, 0]).all(axis=1, where=active)
    # Where the demonstration's own fingertips did not balance the load either, the hand
    # leaned on its palm or links, which a skill does not record: its own hand leans again.
    shown = plan_skill.active
    shown_c = np.where(shown, plan_skill.c[:, :, 0], 0.0)
    leaning = (shown.sum(axis=1) >= 2) & ~(np.isfinite(shown_c) & (shown_c < LEANING_FORCE_N)).all(axis=1)
    palm_gap = palm_gap_m(ik, geometry, pos0, quat0)
    if palm_gap <= PALM_SUPPORT_M:  # this hand's palm is there to lean on, as the demonstrator's was
        unsolved &= ~(leaning | absurd)
        # Where the demonstration leaned, this hand leans too: a fingertip-only balance there
        # asks a squeeze (up to LEANING_FORCE_N) that the demonstrator's fingers did not give.
        strained = (
            leaning & two_or_more & (np.where(active, np.nan_to_num(forces.c[:, :, 0]), 0.0) > f0).any(axis=1)
        )
        forces = SkillForces(
            np.where(strained[:, None, None], np.nan, forces.c),
            forces.status,
            np.where(strained, np.nan, forces.residual),
        )
    # A balance lost for a sample or two (a phase's edge) is bridged from its neighbours.
    bridged = unsolved & ~_long_runs(unsolved, max(1, round(UNSOLVED_BRIDGE_S / period)))
    if bridged.any():
        notes.append(f"the balance bridged over {bridged.sum()} sample(s) from their neighbours")
        unsolved &= ~bridged
    if unsolved.any() and keep_support:
        notes.append(
            f"the support carries the load for {unsolved.sum() * period:.2f} s, the fingers at "
            f"{f0:g} N where their grip alone balances nothing"
        )
        unsolved[:] = False
    if unsolved.any():
        row = int(np.flatnonzero(unsolved)[0])
        if leaning[row]:
            return cannot(
                f"the demonstration leaned on the palm or links at t = {t[row]:.2f} s, and no grip on "
                f"{hand.name}'s fingertips alone carries the load there (its palm is "
                f"{palm_gap * 1000:.0f} mm below the object; an object that stayed on its support "
                "runs with keep_support)"
            )
        return cannot(
            f"no grip on {hand.name}'s contacts balances the skill's load at t = {t[row]:.2f} s "
            f"(μ {min(mu_full):.2f} with a margin of {FRICTION_MARGIN:g})"
        )
    normal = forces.c[:, :, 0].copy()
    for col in range(cols):
        solved = active[:, col] & np.isfinite(normal[:, col])
        gaps = active[:, col] & ~solved
        if gaps.any() and solved.any():
            normal[gaps, col] = np.interp(t[gaps], t[solved], normal[solved, col])
    force = np.where(active, np.nan_to_num(normal, nan=f0), 0.0)
    if rolling_tips:
        # A position servo presses no harder than its motor's torque: a grip whose forces need
        # more at some joint sags there, and the contacts it was to balance slip (the LEAP's
        # thumb on one user's bottle: 49 N asked, its joint 14 at its 0.95 N m for 0.6 s, then
        # the middle lost). What the joints must give is Jᵀ f of each planned contact force.
        # The forces carry the friction margin, so a servo that gives a share 1 / FRICTION_MARGIN
        # of them still gives the grip without it (the Allegro's roll of a roller twice as heavy at
        # μ 0.6 asks 0.99 N m of its 0.7 at a thumb joint, and completes).
        need, at, by, joint = _servo_strain(ik, q, fingers, active, forces.c, force, normals, tangents, R_t)
        if need > FRICTION_MARGIN * ik.max_torque_nm[joint]:
            return cannot(
                f"the {FINGERS[fingers[by]].label} finger of {hand.name} would need {need:.2f} N m at its "
                f"joint {joint} to press the planned {force[at, by]:.1f} N at t = {t[at]:.2f} s; its "
                f"servo gives {ik.max_torque_nm[joint]:.2f} N m, under 1/{FRICTION_MARGIN:g} of that "
                "(the plan's friction margin)"
            )
    return TransferPlan(
        skill.name,
        hand,
        spec,
        True,
        None,
        tracks,
        fingers,
        t,
        object_pos,
        object_quat,
        active,
        points,
        normals,
        tips,
        q,
        error,
        force,
        forces.c,
        forces.residual,
        time.perf_counter() - started,
        tuple(dropped),
        compliance,
        no_margin_s,
        tuple(notes),
        keep_support,
        SUPPORT_FLOOR
        if mass_ratio <= 1.0
        and (hand.kind is HandKind.HUMAN or _thumb_opposed(fingers, active, force, normals, R_t))
        else HEAVY_SUPPORT_FLOOR,
        rolling if rolling_tips else np.zeros((0, 0), dtype=bool),
    )
