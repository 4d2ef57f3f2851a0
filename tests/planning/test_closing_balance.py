"""The closing that pushes along the sensed normals leaves the object on the pads, not on the weld.

The weld stands for the user's hand until the hand has closed. What it carries when the
closing ends is the contacts' net force plus the object's weight, read here from the
simulator's truth; the controller reads only joints and touch.
"""

from __future__ import annotations

import numpy as np
import pytest

from dexskill.control import Closing, ForceGrasp, ForceRegulation, GraspConfig, GraspStatus
from dexskill.control.initial_grasp import balanced_forces
from dexskill.control.touch import sense_contacts
from dexskill.core.errors import ConfigError
from dexskill.experiments.grasp_setups import SHIPPED_SETUPS
from dexskill.hands import Finger
from dexskill.sim import load_object
from dexskill.sim.world import World

PADS = (0, 1, 3)  # index, middle, thumb


def _closed(closing: Closing) -> World:
    spec = load_object("bottle")
    setup = SHIPPED_SETUPS["bottle"]
    world = setup.world(spec)
    config = GraspConfig(regulation=ForceRegulation(target_n=5.0), share_load=True, closing=closing)
    outcome = ForceGrasp(world, setup.grasp_config(config)).close()
    assert outcome.status is GraspStatus.GRASPED, outcome
    return world


def _weld_force_n(world: World) -> float:
    wrench = world.object_contact_wrench()
    _, gravity = world.object_weight()
    return float(np.linalg.norm(wrench[:3] + gravity))


def _cone_shares(world: World) -> list[float]:
    """Each pad's tangential force over μ times its normal force (1 on the friction cone)."""
    shares = []
    contacts = world.object_contacts()
    for pad in PADS:
        mine = [c for c in contacts if c.pad == pad]
        force = sum((c.force for c in mine), np.zeros(3))
        normal = sum((c.normal * c.normal_force_n for c in mine), np.zeros(3))
        n = normal / np.linalg.norm(normal)
        tangential = np.linalg.norm(force - (force @ n) * n)
        shares.append(float(tangential / (mine[0].mu * (force @ n))))
    return shares


def test_the_pads_balance_each_other_and_stay_inside_their_cones() -> None:
    balanced = _closed(Closing.SENSED_NORMAL)
    weight_n = float(np.linalg.norm(balanced.object_weight()[1]))
    # The pads' pushes (about 5 N each) cancel to within less than the bottle's weight (1.5 N),
    # and no pad sits near its friction cone, so none slides when the weld lets go.
    assert _weld_force_n(balanced) < weight_n
    assert max(_cone_shares(balanced)) < 0.8
    # Closing along the line to the thumb presses the bottle against the weld instead: its
    # pads end on their cones and the weld carries several times the weight.
    pressed = _closed(Closing.TOWARDS_THUMB)
    assert _weld_force_n(pressed) > 3 * weight_n
    assert min(_cone_shares(pressed)) > 0.9


def test_the_bottles_thumb_pushes_near_its_true_contact_normal() -> None:
    """The bottle's thumb closes with its patch cut by its sensing area's side (truth: 36° across, the
    outermost texel column at 27°). The balanced closing pushes along the cut-aware normal: within 8°
    of the true contact's normal, where the barycentre's normal is more than 10° inside it."""
    balanced = _closed(Closing.SENSED_NORMAL)
    mine = [c for c in balanced.object_contacts() if c.pad == Finger.THUMB.value]
    true_n = sum((c.normal * c.normal_force_n for c in mine), np.zeros(3))
    true_n /= np.linalg.norm(true_n)
    q, frames = balanced.joint_positions(), balanced.tactile_frames()

    def off_deg(cut_aware: bool) -> float:
        sensed = sense_contacts(q, frames, [Finger.THUMB], cut_aware=cut_aware)[Finger.THUMB]
        assert sensed is not None
        return float(np.degrees(np.arccos(np.clip(sensed.normal_palm @ true_n, -1.0, 1.0))))

    assert off_deg(cut_aware=True) < 8.0
    assert off_deg(cut_aware=False) > 10.0


def _wrench(p: np.ndarray, f: np.ndarray) -> np.ndarray:
    centre = p.mean(axis=0)
    return np.concatenate([f.sum(axis=0), np.cross(p - centre, f).sum(axis=0)])


def test_balanced_forces_leave_no_net_wrench_on_a_tripod() -> None:
    rng = np.random.default_rng(3)
    for _ in range(20):
        # Three contacts round a 30-mm sphere, roughly a thumb opposite two fingers.
        directions = np.array([[1.0, 0.2, 0.0], [-0.8, 0.5, 0.3], [-0.8, -0.5, -0.3]])
        directions += rng.normal(scale=0.15, size=directions.shape)
        directions /= np.linalg.norm(directions, axis=1, keepdims=True)
        p = 0.03 * directions
        n = -directions  # into the object
        normals, tangentials = balanced_forces(p, n, np.array([5.0, 5.0, 5.0]), friction=1.0)
        f = normals[:, None] * n + tangentials
        # An independent check: the net wrench of the forces themselves, every part within its cone.
        residual = _wrench(p, f)
        assert np.linalg.norm(residual[:3]) < 0.05 * normals.sum()
        assert np.linalg.norm(residual[3:]) < 0.05 * normals.sum() * 0.03
        assert np.all(np.linalg.norm(tangentials, axis=1) <= normals + 1e-12)
        assert np.all(normals > 0)


def test_an_out_of_range_push_setting_is_refused() -> None:
    with pytest.raises(ConfigError, match="assumed_friction"):
        GraspConfig(assumed_friction=0.0)
    with pytest.raises(ConfigError, match="push_gain"):
        GraspConfig(push_gain=1.5)
