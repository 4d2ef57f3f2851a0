"""What the project's mechanics says of a designed tripod: clearance, pad placement, closure, statics.

`TripodJudge` builds the object's MuJoCo model once and scores tripods on it:
`TripodJudge.assess` returns an `Assessment` whose ``cost`` the planner
minimises and whose ``violation`` is zero for a tripod it may keep.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from dexskill.grasp import Contact, ContactModel, column_slices, ferrari_canny_l1, nearest_to_targets
from dexskill.hands.allegro import LOWER_LIMITS, PAD_LENGTH_M, PAD_WIDTH_M, UPPER_LIMITS
from dexskill.planning.tripod import GAP_M, MAX_TURN_RAD, Tripod, pad_travel_m
from dexskill.sim.object_geometry import ObjectGeometry
from dexskill.sim.objects import ObjectSpec
from dexskill.sim.scene import SceneIds
from dexskill.sim.world import World

MIN_LINK_CLEARANCE_M = 0.004
"""Closest any link but a pad may come to the object in the preshape [m]."""
MIN_PAD_CLEARANCE_M = 0.002
"""Closest a pad may come to the object in the preshape [m]: the hand closes onto it."""
PATCH_MARGIN_M = np.array([0.0025, 0.005])
"""Room the contact patch needs inside the sensing area, across and along [m]."""
WIDE_PATCH_MARGIN_M = np.array([0.0016, 0.005])
"""The margin of the planner's wider rounds (`TripodJudge.widen`) [m]: a contact up to 6.0 mm
across, on the outer texel column (3.8–7.6 mm, its centre 5.7 mm). The world counts a contact's
force to 9.5 mm across, so the tactile sum still reads all of it; the barycentre reads such a
contact about 1.5 mm nearer the centre (at 5 N; 0.9 mm at the 5.1 mm `PATCH_MARGIN_M` allows).
Along, the margin stays; `read_room_m` says how far the pad still reads a contact."""
SENSED_POINT_ERROR_M = 0.00175
"""Largest error of the sensed contact point the pads' limits accept [m]: where the simulated pad's
barycentre, put on the fingertip as the controller puts it (`hands.pad_surface`), lies from the
true contact, over 2–9 N and four probes (cylinders 45 and 75 mm across lying across the finger,
one lying along it, a box face; `bench/pad_sensing_error.py`). It is what `PATCH_MARGIN_M`'s corner
(5.1 mm across, 10.2 mm along) already reads: 1.73 mm, at 9 N."""
SENSED_ALONG_CENTRE_M = 0.0132
"""How far along its pad a contact on the pad's centre line may lie and be read [m]: the
barycentre reads it within `SENSED_POINT_ERROR_M` (1.47 mm at 9 N; 13.6 mm reads 1.82 mm). The
margin along (`PATCH_MARGIN_M`) is the room to roll while turning; a tripod with a contact beyond
it but within this is tried only after every tripod within it (`Assessment.read_along`), and the
turn itself is judged in the world (the planner's further test)."""
OFF_SENSING_AREA = "a contact lies off its pad's sensing area"
"""The name of the limit on where contacts lie on their pads (`sensing_room_m`)."""
LINK_TOO_NEAR = "a link would touch the object"
"""The name of the limit `MIN_LINK_CLEARANCE_M`."""
MAX_GAP_ERROR_M = 0.002
"""Largest difference of a pad's start gap from `GAP_M` where the surface curves under it [m]."""
MIN_JOINT_MARGIN_RAD = 0.05
"""All but one of index's and of middle's in-plane joints keep this much from their limits [rad],
turned as the rotation controller turns them (`Tripod.held_pitch_margin_rad`): random object 21
of seed 0 was held with its middle's joints 6 and 7 on their stops; it could not press and
stopped both turns at its weak grip. A tripod below it (`Assessment.pinned`) is tried in the
world after the others of its round; as a limit, or as a cost, it cost tripods that held and
turned other objects (random objects 1 and 3 of seed 0)."""
TORSION_MU_M = 0.005
"""Torsional friction of a pad's contact [m], as the world's pads have."""
WORST_FRICTION_SCALE = 0.7
"""The statics is judged at this share of the object's friction: the user's guess may be high."""
MASS_SCALES = (0.5, 2.0)
"""…and at these multiples of its mass: the floor is worst at one end of the range."""
MAX_THUMB_FORCE_N = 12.0
"""Largest force the thumb may need to balance index and middle at F_d [N]."""
CENTRING_WEIGHT = 1.0
"""Cost of each contact's offset from its pad's centre, squared in half-sizes: a contact at
the centre has the most room to roll either way before the sensing area's edge."""
FAR_FROM_ALLOWED = 0.5
"""A tripod whose placement violates its limits by more than this is scored by them alone,
without the solvers (and the planner does not solve its room to close and turn)."""
MOVING_JOINTS = np.array([1, 2, 3, 5, 6, 7, 14, 15])
"""Index, middle and thumb joints that turn the object in its working planes."""


_Placement = tuple[dict[str, float], np.ndarray, float, float]
"""A placement's violations by name, its pads' travel (3, 2) [m], and its link and pad clearances [m]."""


@dataclass(frozen=True)
class Assessment:
    """A tripod's figures and the planner's cost.

    Attributes:
        cost: what the planner minimises (lower is better); includes ``violation``.
        violation: how far the tripod is from allowed, summed over the limits
            (0: every limit holds).
        reason: the limit violated most, in words; None when none is.
        clearance_m: the smallest link (not pad) distance to the object [m].
        pad_clearance_m: the smallest pad distance to the object [m].
        epsilon: the Ferrari–Canny ε of the three soft-finger contacts (0 without force closure).
        statics_floor_n: the smallest max |F − F_d| over index and middle that
            balanced forces allow, the thumb free, at the worst friction and mass [N].
        thumb_force_n: the thumb's normal force in that balance [N].
        joint_margin_rad: the moving joints' smallest distance to a limit [rad].
        pad_travel_m: the smallest room left on a pad before its edge [m].
        violations: each limit's violation by name (0: it holds).
        pinned: index or middle would turn with two in-plane joints within
            `MIN_JOINT_MARGIN_RAD` of their stops (`Tripod.held_pitch_margin_rad`).
        off_area: the contact farthest beyond its pad's limits, in words (which pad, how
            far across or along, and the limit there; in the wide rounds the limits of
            `read_room_m` where a contact lies beyond them); None when every contact is within.
        read_along: in the wide rounds, every limit holds but that some contact lies further
            along its pad than the margin allows and within `read_room_m`.
    """

    cost: float
    violation: float
    reason: str | None
    clearance_m: float = float("nan")
    pad_clearance_m: float = float("nan")
    epsilon: float = 0.0
    statics_floor_n: float = float("inf")
    thumb_force_n: float = float("nan")
    joint_margin_rad: float = float("nan")
    pad_travel_m: float = float("nan")
    violations: dict[str, float] = field(default_factory=dict)
    pinned: bool = False
    off_area: str | None = None
    read_along: bool = False


def sensed_along_limit_m(across_m: float) -> float:
    """How far along its pad a contact may lie and be read well enough [m], given its offset across [m].

    A straight trade from `SENSED_ALONG_CENTRE_M` on the centre line to `PATCH_MARGIN_M`'s corner
    (10.2 mm along at 5.1 mm across): a patch near the area's end and side is cut by both, and
    along that line the simulated pad reads every contact within `SENSED_POINT_ERROR_M`
    (tests/planning/test_sensing_limits.py). Beyond 5.1 mm across it stays 10.2 mm, where the
    wide rounds allowed contacts before.

    Args:
        across_m: the contact's offset across its pad from the centre line [m], either side.

    Returns:
        The largest offset along the pad [m] at which it is read within the bound.
    """
    half = 0.5 * np.array([PAD_WIDTH_M, PAD_LENGTH_M])
    corner = half - PATCH_MARGIN_M
    slope = (SENSED_ALONG_CENTRE_M - corner[1]) / corner[0]
    return float(max(corner[1], SENSED_ALONG_CENTRE_M - slope * abs(across_m)))


def _off_area_words(tripod: Tripod, room_m: np.ndarray) -> str | None:
    """The contact farthest beyond its limits (``room_m``, (3, 2) [m]) in words; None if none is."""
    half = 0.5 * np.array([PAD_WIDTH_M, PAD_LENGTH_M])
    beyond = -room_m / half  # as the violation weighs them
    k, axis = np.unravel_index(int(np.argmax(beyond)), beyond.shape)
    if beyond[k, axis] <= 0.0:
        return None
    contact = tripod.contacts[k]
    offset = abs(float(contact.pad_offset_m[axis]))
    limit = offset + float(room_m[k, axis])
    direction = ("across", "along")[axis]
    return (
        f"the {contact.finger.label}'s contact lies {offset * 1000:.1f} mm {direction} its pad, "
        f"where {limit * 1000:.1f} mm is allowed"
    )


def sensing_room_m(pad_offset_m: np.ndarray, *, wide: bool = False) -> np.ndarray:
    """What is left, across and along, between a contact and its pad's limits [m].

    Args:
        pad_offset_m: the contact's offset from the pad's centre, across and along, (2,) [m].
        wide: the wide rounds' margin across (`WIDE_PATCH_MARGIN_M`) instead of `PATCH_MARGIN_M`.

    Returns:
        (2,) [m]; negative where the contact lies beyond a limit.
    """
    return pad_travel_m(pad_offset_m) - (WIDE_PATCH_MARGIN_M if wide else PATCH_MARGIN_M)


def read_room_m(pad_offset_m: np.ndarray) -> np.ndarray:
    """What is left between a contact and where the pad still reads it well enough [m]: the wide
    rounds' limit across, `sensed_along_limit_m` along.

    Args:
        pad_offset_m: the contact's offset from the pad's centre, across and along, (2,) [m].

    Returns:
        (2,) [m]; negative where the contact lies beyond a limit.
    """
    room = sensing_room_m(pad_offset_m, wide=True)
    room[1] = sensed_along_limit_m(float(pad_offset_m[0])) - abs(float(pad_offset_m[1]))
    return room


class TripodJudge:
    """Scores tripods on one object, its MuJoCo model built once.

    Args:
        spec: the object.
        force_n: F_d of index and middle [N].
        geometry: the object's geometry, if the caller has built it already.
    """

    def __init__(
        self, spec: ObjectSpec, force_n: float = 5.0, geometry: ObjectGeometry | None = None
    ) -> None:
        self.spec = spec
        self.force_n = float(force_n)
        self.world = World(spec)
        self.geometry = geometry if geometry is not None else ObjectGeometry.from_spec(spec)
        m = self.world.model
        ids = SceneIds.lookup(m, has_object=True)
        self._object_geoms = ids.object_geoms.tolist()
        self._pad_geoms = set(ids.pad_geoms.tolist())
        hand = [g for g in range(m.ngeom) if m.geom_bodyid[g] not in (0, ids.object_body)]
        self._link_geoms = [g for g in hand if g not in self._pad_geoms]
        self._qpos = ids.object_qpos
        self._fromto = np.zeros(6)
        self._last_placement: tuple[tuple[bytes, ...], _Placement] | None = None
        self.wide = False

    def widen(self) -> None:
        """Allow contacts out to `WIDE_PATCH_MARGIN_M` across (the rounds after one with none
        allowed), and mark a tripod allowed but for contacts within `read_room_m` along as
        `Assessment.read_along`."""
        self.wide = True
        self._last_placement = None

    def clearances(self, tripod: Tripod) -> tuple[float, float]:
        """The smallest distance [m] from the object to a link, and to a pad, in the preshape.

        Args:
            tripod: the tripod.

        Returns:
            (links, pads) [m]; 0.05 where nothing lies within 5 cm.
        """
        m, d = self.world.model, self.world.data
        d.qpos[:16] = tripod.q
        d.qpos[self._qpos : self._qpos + 3] = tripod.object_pos
        d.qpos[self._qpos + 3 : self._qpos + 7] = tripod.object_quat
        mujoco.mj_kinematics(m, d)
        links = min(self._distance(g, o) for g in self._link_geoms for o in self._object_geoms)
        pads = min(self._distance(g, o) for g in self._pad_geoms for o in self._object_geoms)
        return links, pads

    def _distance(self, a: int, b: int) -> float:
        return float(mujoco.mj_geomDistance(self.world.model, self.world.data, a, b, 0.05, self._fromto))

    def contacts(self, tripod: Tripod, friction_scale: float = 1.0) -> list[Contact]:
        """The three pads' contacts as soft fingers, about the centre of mass, palm axes.

        Args:
            tripod: the tripod.
            friction_scale: the share of the object's friction to use.

        Returns:
            Index, middle and thumb contacts, normals into the object.
        """
        com = tripod.object_pos + tripod.R_palm_object @ self.spec.com_offset
        return [
            Contact(
                c.point_palm - com,
                -c.normal_palm,
                model=ContactModel.SOFT_FINGER,
                mu=self.spec.friction * friction_scale,
                torsion_mu=TORSION_MU_M,
            )
            for c in tripod.contacts
        ]

    def statics(self, tripod: Tripod) -> tuple[float, float]:
        """The statics floor of index and middle at F_d with the thumb free, and the thumb's force [N].

        Judged at `WORST_FRICTION_SCALE` and each of `MASS_SCALES`; the worst is kept.

        Args:
            tripod: the tripod.

        Returns:
            (floor, thumb force) [N]: inf and NaN when nothing balances.
        """
        contacts = self.contacts(tripod, WORST_FRICTION_SCALE)
        thumb_col = column_slices([c.model for c in contacts])[2].start
        gravity = np.asarray(self.world.model.opt.gravity, dtype=float)
        floor, thumb = 0.0, 0.0
        for scale in MASS_SCALES:
            load = np.concatenate([gravity * self.spec.mass_kg * scale, np.zeros(3)])
            result = nearest_to_targets(contacts, load, self.force_n, groups=[[0], [1]])
            if result.c is None:
                return float("inf"), float("nan")
            floor = max(floor, result.spread_n)
            thumb = max(thumb, float(result.c[thumb_col]))
        return floor, thumb

    def placement_violation(self, tripod: Tripod) -> float:
        """How far the tripod as placed is from allowed: its contacts on the pads, gaps and clearances.

        These limits need only the open preshape, not the room to close and turn; above
        `FAR_FROM_ALLOWED` `assess` scores the tripod by them alone.

        Args:
            tripod: the tripod, finished or only placed (`design_tripod`'s ``keep_placement``).

        Returns:
            The sum of those limits' violations (0: all hold).
        """
        return float(sum(self._placement(tripod)[0].values()))

    def _placement(self, tripod: Tripod) -> _Placement:
        """The placement's violations by name, the pads' travel (3, 2) [m] and the clearances [m].

        The last answer is kept: the planner asks of the placed tripod and then assesses it.
        """
        points = np.array([c.point_palm for c in tripod.contacts])
        offsets = np.array([c.pad_offset_m for c in tripod.contacts])
        key = (
            tripod.q.tobytes(),
            tripod.object_pos.tobytes(),
            tripod.object_quat.tobytes(),
            points.tobytes(),
            offsets.tobytes(),
        )
        if self._last_placement is not None and self._last_placement[0] == key:
            kept, travel, links, pads = self._last_placement[1]
            return dict(kept), travel, links, pads
        violations: dict[str, float] = {}
        travel = np.array([sensing_room_m(c.pad_offset_m, wide=self.wide) for c in tripod.contacts])
        half = 0.5 * np.array([PAD_WIDTH_M, PAD_LENGTH_M])
        violations[OFF_SENSING_AREA] = float(np.sum(np.maximum(0.0, -travel) / half))
        gap_error = max(abs(c.gap_m - GAP_M) for c in tripod.contacts)
        violations["the surface curves away under a pad"] = (
            max(0.0, gap_error - MAX_GAP_ERROR_M) / MAX_GAP_ERROR_M
        )
        links, pads = self.clearances(tripod)
        violations[LINK_TOO_NEAR] = max(0.0, MIN_LINK_CLEARANCE_M - links) / MIN_LINK_CLEARANCE_M
        violations["a pad would touch the object before closing"] = (
            max(0.0, MIN_PAD_CLEARANCE_M - pads) / MIN_PAD_CLEARANCE_M
        )
        self._last_placement = (key, (dict(violations), travel, links, pads))
        return violations, travel, links, pads

    def assess(self, tripod: Tripod | str) -> Assessment:
        """Every figure of ``tripod`` and its cost; a reason string scores as unreachable.

        Args:
            tripod: a designed tripod, or the reason `design_tripod` gave for none.

        Returns:
            The assessment.
        """
        if isinstance(tripod, str):
            return Assessment(cost=1e3, violation=1e3, reason=tripod)
        violations, travel, links, pads = self._placement(tripod)
        # Where a contact lies beyond the pad's reading too, the reason names that limit.
        read = np.array([read_room_m(c.pad_offset_m) for c in tripod.contacts]) if self.wide else travel
        off_area = _off_area_words(tripod, read) or _off_area_words(tripod, travel)
        q = tripod.q_reach[:, MOVING_JOINTS]
        margin = float(np.min(np.minimum(q - LOWER_LIMITS[MOVING_JOINTS], UPPER_LIMITS[MOVING_JOINTS] - q)))
        half = 0.5 * np.array([PAD_WIDTH_M, PAD_LENGTH_M])
        geometric = sum(violations.values())
        if geometric > FAR_FROM_ALLOWED:  # skip the solvers
            reason = max(violations, key=lambda k: violations[k])
            return Assessment(
                10.0 + 10.0 * geometric,
                geometric,
                reason,
                links,
                pads,
                joint_margin_rad=margin,
                violations=violations,
                off_area=off_area,
            )
        quality = ferrari_canny_l1(self.contacts(tripod, WORST_FRICTION_SCALE))
        violations["no force closure"] = 0.0 if quality.force_closure else 1.0
        floor, thumb = self.statics(tripod)
        violations["statics allows no balance near F_d"] = min(5.0, max(0.0, floor - 1.0))
        violations["the thumb would carry too much"] = (
            max(0.0, thumb - MAX_THUMB_FORCE_N) / MAX_THUMB_FORCE_N if np.isfinite(thumb) else 1.0
        )
        violation = sum(violations.values())
        worst = max(violations, key=lambda k: violations[k])
        # Allowed but for contacts along their pads that the pad still reads (the search's cost is
        # unchanged by it: such tripods are tried after every allowed one, `plan_grasp`).
        read_along = (
            self.wide
            and violations[OFF_SENSING_AREA] > 0.0
            and bool(np.all(read >= 0.0))
            and all(v == 0.0 for k, v in violations.items() if k != OFF_SENSING_AREA)
        )
        smallest_travel = float(travel.min())
        offsets = np.array([c.pad_offset_m for c in tripod.contacts])
        cost = (
            10.0 * violation
            + min(floor, 5.0)
            + 0.02 / max(quality.epsilon, 1e-3)
            + 1.0 * max(0.0, 0.006 - smallest_travel) / 0.006
            + CENTRING_WEIGHT * float(np.sum((offsets / half) ** 2))
            + 2.0 * max(0.0, 0.3 - margin)
            + 2.0 * float(np.sum(MAX_TURN_RAD - tripod.turn_room_rad)) / MAX_TURN_RAD
        )
        return Assessment(
            cost=float(cost),
            violation=float(violation),
            reason=worst if violation > 0 else None,
            clearance_m=links,
            pad_clearance_m=pads,
            epsilon=quality.epsilon,
            statics_floor_n=floor,
            thumb_force_n=thumb,
            joint_margin_rad=margin,
            pad_travel_m=smallest_travel,
            violations=violations,
            pinned=tripod.held_pitch_margin_rad < MIN_JOINT_MARGIN_RAD,
            off_area=off_area,
            read_along=read_along,
        )
