"""Which tripods round the regular bottle can the Allegro reach, and how low is their statics floor?

    python examples/tripod_reach.py [--fine]

Issue 4 asks every finger to stay within 0.5 N RMS of F_d while rotating. On a
given set of contact points, statics bounds how close the three forces can come
to F_d at once: the floor, the smallest max |F_i − F_d| any balanced,
friction-feasible set of contact forces allows (docs/rotation.md). This script
asks the question before any simulation: over the tripods the hand can form
round the bottle, what floor do their contacts allow?

A tripod is designed from its contacts. The bottle's axis runs along the mean
of the three working-plane normals (thumb joints 12 = 1.396 and 13, index joint
0, middle joint 0 given), so every pad meets the cylinder nearly square-on. In
the bottle's cross-section the thumb's fingertip sphere sits at angle ψ_T round
the axis, index and middle at ψ_T + 180° + off ∓ a, every sphere 4 mm off the
surface, as in the shipped preshapes. In-plane IK places each sphere; index and
middle turn their pads towards the axis as nearly as their joint limits allow,
and the thumb's pad faces wherever its two in-plane joints leave it. A design
is kept when

- every pad's crest faces within 50° of the axis (the sensing area wraps 73°
  along the tip either side of its crest);
- no other part of the hand comes within 4 mm of the bottle (MuJoCo's
  ``mj_geomDistance`` on the world's own collision geometry);
- the thumb's plane crosses the axis within 12 mm of midway between index's
  and middle's, so that the three normal forces do not twist the bottle.

Its floor (``dexskill.grasp.nearest_to_targets``, HiGHS) takes each sphere's
nearest point on the cylinder as a soft-finger contact with the world's friction
(μ and torsion 0.005 m), the bottle's weight along the palm's −x, and every
finger's target F_d = 5 N. Over the sweep's friction and mass it is worst at
the lowest friction (a wider cone only widens the feasible set) and at one end
of the mass range (the optimum of an LP is convex in its right-hand side, and
the load is linear in the mass), so it is solved at friction ×0.7 with mass ×0.5
and ×2 and the larger kept. The default grid takes about three minutes on one
core; ``--fine`` scans the grid docs/rotation.md reports, about ten.
"""

from __future__ import annotations

import argparse
import itertools
from dataclasses import dataclass

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from dexskill.experiments.grasp_setups import SHIPPED_SETUPS
from dexskill.grasp import nearest_to_targets
from dexskill.grasp.contact import Contact, ContactModel
from dexskill.hands import Finger, forward_kinematics
from dexskill.hands.allegro import PAD_RADIUS_M, TIP_CENTRE_DISTAL
from dexskill.hands.working_plane import solve_in_plane, to_plane
from dexskill.sim import World, load_object

PADS = (Finger.INDEX, Finger.MIDDLE, Finger.THUMB)
GAP_M = 0.004
MAX_FACING_RAD = np.radians(50.0)
MIN_CLEARANCE_M = 0.004
MAX_TWIST_OFFSET_M = 0.012
TORSION_MU_M = 0.005
WORST_CASES = ((0.7, 0.5), (0.7, 2.0))
"""(friction scale, mass scale): the sweep's corners where its floor is largest (see above)."""

spec = load_object("bottle")
profile = spec.profile
if profile is None:
    raise SystemExit("the shipped bottle is expected to be a body of revolution with a profile")
RADIUS_M = float(profile[:, 1].max())
_straight = profile[np.isclose(profile[:, 1], RADIUS_M), 0]
AXIAL_MID_M = float(0.5 * (_straight.min() + _straight.max()))
"""The middle of the bottle's straight section along its axis [m], where the tripod goes."""


@dataclass(frozen=True)
class Placement:
    """Where the bottle's axis runs for a thumb plane (joint 13) and the leading fingers' abduction."""

    q: np.ndarray  # (16,) the preshape's joints, plane-fixing ones set [rad]
    planes: dict[Finger, np.ndarray]  # each finger's Σ_i in the palm frame, (4, 4)
    axis: np.ndarray  # (3,) the bottle's axis, palm frame
    e1: np.ndarray  # (3,) with e2, the cross-section's basis: e1 towards the palm's +x
    e2: np.ndarray
    centres: dict[Finger, np.ndarray]  # where the axis crosses each working plane, palm frame [m]
    twist_offset_m: float  # the thumb's crossing of the axis from midway between index's and middle's
    object_pos: np.ndarray  # (3,) the bottle's origin, its straight section centred on the planes [m]


def place(centre_xz: tuple[float, float], q13: float, q0: float) -> Placement:
    """The axis through ``centre_xz`` (palm x, z) [m] along the mean plane normal; joints [rad]."""
    q = SHIPPED_SETUPS["bottle"].q_preshape.copy()
    q[12], q[13], q[0], q[4] = 1.396, q13, q0, q0 - 0.1
    kin = forward_kinematics(q)
    planes = {f: kin.T_palm_plane(f) for f in PADS}
    axis = np.mean([T[:3, 1] * np.sign(T[1, 1]) for T in planes.values()], axis=0)
    axis /= np.linalg.norm(axis)
    e1 = np.array([1.0, 0.0, 0.0]) - axis[0] * axis
    e1 /= np.linalg.norm(e1)
    through = np.array([centre_xz[0], 0.0, centre_xz[1]])
    along = {f: float((T[:3, 3] - through) @ T[:3, 1] / (axis @ T[:3, 1])) for f, T in planes.items()}
    mid = 0.5 * (min(along.values()) + max(along.values()))
    return Placement(
        q=q,
        planes=planes,
        axis=axis,
        e1=e1,
        e2=np.cross(e1, axis),
        centres={f: through + t * axis for f, t in along.items()},
        twist_offset_m=along[Finger.THUMB] - 0.5 * (along[Finger.INDEX] + along[Finger.MIDDLE]),
        object_pos=through + (mid - AXIAL_MID_M) * axis,
    )


@dataclass(frozen=True)
class Tripod:
    q: np.ndarray  # (16,) preshape [rad]
    object_pos: np.ndarray  # (3,) palm frame [m]
    object_quat: np.ndarray  # (4,) w, x, y, z
    axis: np.ndarray  # (3,) the bottle's axis, palm frame
    spheres: dict[Finger, np.ndarray]  # fingertip sphere centres, palm frame [m]
    facing_rad: dict[Finger, float]  # angle between each pad's crest normal and the direction to the axis


def design(at: Placement, psi_thumb: float, off: float, half: float) -> Tripod | None:
    """The tripod with the thumb's sphere at ``psi_thumb`` round the axis [rad]; None if out of reach."""
    psi = {
        Finger.THUMB: psi_thumb,
        Finger.INDEX: psi_thumb + np.pi + off - half,
        Finger.MIDDLE: psi_thumb + np.pi + off + half,
    }
    distance = RADIUS_M + PAD_RADIUS_M + GAP_M
    q = at.q.copy()
    outward: dict[Finger, np.ndarray] = {}
    for finger in PADS:
        T = at.planes[finger]
        outward[finger] = np.cos(psi[finger]) * at.e1 + np.sin(psi[finger]) * at.e2
        uv, _ = to_plane(T, at.centres[finger] + distance * outward[finger])
        tool = TIP_CENTRE_DISTAL[finger.value]
        if finger is Finger.THUMB:
            result = solve_in_plane(finger, uv, q[finger.joints], tool_distal=tool)
        else:
            # The pitch that turns the pad's crest (distal +x) towards the axis, or the nearest feasible.
            crest_uv = T[:3, :3].T @ -outward[finger]
            pitch = float(np.arctan2(-crest_uv[2], crest_uv[0]))
            result = solve_in_plane(
                finger, uv, q[finger.joints], tool_distal=tool, pitch_rad=pitch, nearest_pitch=True
            )
        if result.q is None:
            return None
        q[finger.joints] = result.q
    kin = forward_kinematics(q)
    facing = {f: float(np.arccos(np.clip(kin.T_palm_pad(f)[:3, 2] @ -outward[f], -1.0, 1.0))) for f in PADS}
    x_local = outward[Finger.THUMB]
    frame = np.column_stack([x_local, np.cross(at.axis, x_local), at.axis])
    return Tripod(
        q=q,
        object_pos=at.object_pos,
        object_quat=np.roll(Rotation.from_matrix(frame).as_quat(), 1),
        axis=at.axis,
        spheres={f: kin.point(f, TIP_CENTRE_DISTAL[f.value]) for f in PADS},
        facing_rad=facing,
    )


class Clearance:
    """The gap [m] between the bottle and every hand geom but the fingertip pads, on one reusable world."""

    def __init__(self) -> None:
        self.world = World(spec)
        m = self.world.model
        names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or "" for g in range(m.ngeom)]
        self.object_geoms = [g for g, n in enumerate(names) if n.startswith("object")]
        self.hand_geoms = [g for g, n in enumerate(names) if n.endswith("_col")]
        self.free = int(m.joint("object_free").qposadr[0])

    def __call__(self, tripod: Tripod) -> float:
        m, d = self.world.model, self.world.data
        d.qpos[:16] = tripod.q
        d.qpos[self.free : self.free + 3] = tripod.object_pos
        d.qpos[self.free + 3 : self.free + 7] = tripod.object_quat
        mujoco.mj_kinematics(m, d)
        fromto = np.zeros(6)
        return min(
            mujoco.mj_geomDistance(m, d, h, o, 0.05, fromto)
            for h in self.hand_geoms
            for o in self.object_geoms
        )


def floor_n(tripod: Tripod, friction_scale: float, mass_scale: float) -> float:
    """The statics floor [N] of the tripod's designed contacts, all three fingers aiming at 5 N."""
    com = tripod.object_pos + Rotation.from_quat(np.roll(tripod.object_quat, -1)).apply(
        np.array(spec.com_offset)
    )
    contacts = []
    for finger in PADS:
        radial = tripod.spheres[finger] - tripod.object_pos
        radial -= (radial @ tripod.axis) * tripod.axis
        n = radial / np.linalg.norm(radial)
        point = tripod.spheres[finger] - (np.linalg.norm(radial) - RADIUS_M) * n
        contacts.append(
            Contact(
                point - com,
                -n,
                model=ContactModel.SOFT_FINGER,
                mu=spec.friction * friction_scale,
                torsion_mu=TORSION_MU_M,
            )
        )
    weight = np.array([-9.81, 0.0, 0.0]) * spec.mass_kg * mass_scale
    return nearest_to_targets(contacts, np.concatenate([weight, np.zeros(3)]), 5.0).spread_n


COARSE = (
    np.linspace(0.06, 0.09, 4),  # axis x [m]
    np.linspace(-0.01, 0.05, 7),  # axis z [m]
    np.radians(np.arange(-130, -30, 15)),  # ψ_T
)
FINE = (np.linspace(0.065, 0.105, 9), np.linspace(-0.01, 0.05, 13), np.radians(np.arange(-130, -30, 10)))


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--fine", action="store_true", help="the finer grid of docs/rotation.md")
    xs, zs, psis = FINE if parser.parse_args().fine else COARSE
    clearance = Clearance()
    best: dict[int, tuple[float, int, Tripod]] = {}
    counts = {"placements": 0, "untwisted": 0, "reached": 0, "kept": 0}
    # Thumb joint 13 [rad], and index joint 0 [rad] (the middle's is 0.1 lower).
    for x, z, q13, q0 in itertools.product(xs, zs, (0.2, 0.35, 0.5), (-0.15, 0.05)):
        at = place((x, z), q13, q0)
        counts["placements"] += 1
        if abs(at.twist_offset_m) > MAX_TWIST_OFFSET_M:
            continue
        counts["untwisted"] += 1
        for psi, half_deg, off_deg in itertools.product(
            psis, (0, 10, 20, 30, 40), (-40, -30, -20, -10, 0, 10)
        ):
            for sign in (1, -1) if half_deg else (1,):
                tripod = design(at, psi, np.radians(off_deg), sign * np.radians(half_deg))
                if tripod is None or max(tripod.facing_rad.values()) > MAX_FACING_RAD:
                    continue
                counts["reached"] += 1
                if clearance(tripod) < MIN_CLEARANCE_M:
                    continue
                counts["kept"] += 1
                worst = max(floor_n(tripod, fs, ms) for fs, ms in WORST_CASES)
                if half_deg not in best or worst < best[half_deg][0]:
                    best[half_deg] = (worst, off_deg, tripod)
    print(f"axis placements: {counts['placements']}, {counts['untwisted']} with the thumb 12 mm from midway")
    print(f"  designs on those reached with every pad facing within 50°: {counts['reached']}")
    print(f"  and clear of the rest of the hand by 4 mm: {counts['kept']}")
    print(
        "half-stagger a [deg] | lowest worst-case floor [N] | its offset [deg] | pad facing I / M / T [deg]"
    )
    for half_deg in (0, 10, 20, 30, 40):
        if half_deg not in best:
            print(f"{half_deg:3d} | none reachable")
            continue
        worst, off_deg, tripod = best[half_deg]
        facing = " / ".join(f"{np.degrees(tripod.facing_rad[f]):.0f}" for f in PADS)
        print(f"{half_deg:3d} | {worst:.2f} | {off_deg:+d} | {facing}")


if __name__ == "__main__":
    main()
