"""The planner's limits on where a contact may lie on its pad, against what the simulated pad reads.

Probes are pressed into the world's pad model at known places and forces; the WTS-FT frame's point
contact (summed force, barycentre put on the fingertip as the controller puts it) is compared
with the truth. The limits hold if every contact they allow is read within the error bound.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from dexskill.devices.tactile import TactileFrame
from dexskill.hands.allegro import PAD_LENGTH_M, PAD_WIDTH_M, pad_surface
from dexskill.planning import GraspSetup, TripodParams, design_tripod, hold_trial
from dexskill.planning.mechanics import (
    PATCH_MARGIN_M,
    SENSED_POINT_ERROR_M,
    WIDE_PATCH_MARGIN_M,
    TripodJudge,
    read_room_m,
    sensed_along_limit_m,
    sensing_room_m,
)
from dexskill.sim import load_object
from dexskill.sim.object_geometry import ObjectGeometry
from dexskill.sim.objects import object_from_dict
from dexskill.sim.random_objects import random_objects
from dexskill.sim.tactile_synthesis import TactileSynthesizer

FORCES_N = (2.0, 5.0, 9.0)
"""Index and middle regulate near F_d = 5 N; the thumb carries up to about 9 N."""

# (fields, axis): a cylinder lying across the finger (axis 0: the pad's x) or along it (1), or a box
# face (None). The random family is 45-75 mm across, laid across the fingers.
_Probe = tuple[TactileSynthesizer, dict[str, Any], int | None]
_PROBES: tuple[tuple[dict[str, Any], int | None], ...] = (
    ({"shape": "cylinder", "radius": 0.0225, "height": 0.11}, 0),
    ({"shape": "cylinder", "radius": 0.0375, "height": 0.11}, 0),
    ({"shape": "cylinder", "radius": 0.0225, "height": 0.11}, 1),
    ({"shape": "box", "size": [0.06, 0.06, 0.11]}, None),
)


@pytest.fixture(scope="module")
def probes() -> list[_Probe]:
    out: list[_Probe] = []
    for fields, axis in _PROBES:
        spec = object_from_dict({"name": "probe", "mass": 0.15, **fields}, base_dir=Path("."))
        out.append((TactileSynthesizer(ObjectGeometry.from_spec(spec)), fields, axis))
    return out


def _read(
    synth: TactileSynthesizer,
    fields: dict[str, Any],
    axis: int | None,
    offset_m: np.ndarray,
    force_n: float,
) -> tuple[float, float]:
    """(the tactile sum's error [N], the sensed point's distance from the true contact [m])."""
    point, normal = pad_surface(offset_m)
    if axis is None:  # the box's x face is the tangent plane at the contact
        y = np.array([1.0, 0.0, 0.0]) - normal * normal[0]
        y /= np.linalg.norm(y)
        R = np.stack([-normal, y, np.cross(-normal, y)], axis=1)
        depth = 0.5 * float(fields["size"][0])
    else:
        along_axis = np.eye(3)[axis] - normal * normal[axis]
        along_axis /= np.linalg.norm(along_axis)
        R = np.stack([normal, np.cross(along_axis, normal), along_axis], axis=1)
        depth = float(fields["radius"])
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, point + depth * normal
    frame = TactileFrame.from_forces(synth.texel_forces(np.eye(4)[None], T, np.array([force_n]))[0])
    contact = frame.contact()
    assert contact is not None
    read, _ = pad_surface(contact.point_pad[:2])
    return contact.force_n - force_n, float(np.linalg.norm(read - point))


def _worst(probes: list[_Probe], offset_m: np.ndarray) -> tuple[float, float]:
    """The largest |sum error| [N] and point error [m] over the probes and `FORCES_N`."""
    errors = np.array([_read(s, fields, axis, offset_m, f) for s, fields, axis in probes for f in FORCES_N])
    return float(np.max(np.abs(errors[:, 0]))), float(np.max(errors[:, 1]))


def test_the_bound_is_what_the_strict_limits_already_read(probes: list[_Probe]) -> None:
    """The strict rectangle's corner (5.1 mm across, 10.2 mm along) is read within the bound, and the
    bound is not slack: that corner reads within 0.1 mm of it."""
    corner = 0.5 * np.array([PAD_WIDTH_M, PAD_LENGTH_M]) - PATCH_MARGIN_M
    _sum, point = _worst(probes, corner)
    assert SENSED_POINT_ERROR_M - 1e-4 <= point <= SENSED_POINT_ERROR_M


def test_every_contact_the_wide_limits_allow_along_is_read_within_the_bound(probes: list[_Probe]) -> None:
    """On the wide rounds' limit along, from the centre line to 5.1 mm across, on either side and
    at either end of the pad, the sensed point lies within `SENSED_POINT_ERROR_M` of the truth; the
    tactile sum is no worse there than at the pad's centre (what it loses is saturation)."""
    centre_sum, _ = _worst(probes, np.zeros(2))
    for across_m in (0.0, 0.001, 0.002, 0.003, 0.004, 0.0051):
        along_m = sensed_along_limit_m(across_m)
        for sign_x, sign_y in ((1, 1), (-1, -1)):
            worst_sum, worst_point = _worst(probes, np.array([sign_x * across_m, sign_y * along_m]))
            assert worst_point <= SENSED_POINT_ERROR_M, (across_m, along_m, worst_point)
            assert worst_sum <= centre_sum + 0.05, (across_m, along_m, worst_sum)


def test_the_limit_along_is_not_slack(probes: list[_Probe]) -> None:
    """0.4 mm beyond the limit on the centre line the pad reads the point worse than the bound: a
    wider limit along would allow contacts the pad misplaces."""
    _sum, point = _worst(probes, np.array([0.0, sensed_along_limit_m(0.0) + 0.0004]))
    assert point > SENSED_POINT_ERROR_M


def test_what_the_pad_reads_contains_every_contact_the_wide_rounds_allow() -> None:
    """`read_room_m` contains the wide rounds' rectangle (6.0 mm across, 10.2 mm along) and reaches
    further along only: a tripod it marks `read_along` is one the margin alone rejected."""
    half = 0.5 * np.array([PAD_WIDTH_M, PAD_LENGTH_M])
    strict = half - PATCH_MARGIN_M
    assert np.all(sensing_room_m(strict) == pytest.approx(0.0, abs=1e-12))
    wide = half - WIDE_PATCH_MARGIN_M
    for across_m in np.linspace(0.0, wide[0], 13):
        assert np.all(read_room_m(np.array([across_m, wide[1]])) >= -1e-12)
        assert read_room_m(np.array([across_m, 0.0]))[0] == pytest.approx(wide[0] - across_m)
    assert read_room_m(np.array([wide[0] + 1e-4, 0.0]))[0] < 0.0
    assert read_room_m(np.array([0.0, 0.013]))[1] > 0.0  # a thumb 13 mm along is read
    assert read_room_m(np.array([0.0, 0.0136]))[1] < 0.0


def test_an_assessment_names_the_pad_beyond_its_limits_and_by_how_much() -> None:
    judge = TripodJudge(load_object("bottle"))
    tripod = design_tripod(judge.geometry, TripodParams(0.1, 0.0, 0.2, 0.15, 1.15, 0.23, 0.14, -0.008, 0.0))
    assert not isinstance(tripod, str), tripod
    assert judge.assess(tripod).off_area is None  # the bottle's placement: every contact within
    # The thumb's contact moved 14.6 mm along its pad, index's 5.5 mm across: the thumb is farther
    # beyond its limit (in shares of the half-sizes the violation weighs), so it is the one named.
    moved = list(tripod.contacts)
    moved[0] = dataclasses.replace(moved[0], pad_offset_m=np.array([0.0055, 0.0]))
    moved[2] = dataclasses.replace(moved[2], pad_offset_m=np.array([-0.0006, -0.0146]))
    far = dataclasses.replace(tripod, contacts=tuple(moved))
    strict = judge.assess(far)
    assert strict.off_area == "the thumb's contact lies 14.6 mm along its pad, where 10.2 mm is allowed"
    judge.widen()
    limit_mm = sensed_along_limit_m(-0.0006) * 1000
    wide = judge.assess(far)
    assert (
        wide.off_area == f"the thumb's contact lies 14.6 mm along its pad, where {limit_mm:.1f} mm is allowed"
    )
    assert not strict.read_along and not wide.read_along
    # Only 12.0 mm along: beyond the margin (a violation still), within what the pad reads.
    moved[2] = dataclasses.replace(moved[2], pad_offset_m=np.array([-0.0006, -0.012]))
    near = judge.assess(dataclasses.replace(tripod, contacts=tuple(moved)))
    assert near.violation > 0.0 and near.read_along and near.off_area is not None
    assert "10.2 mm is allowed" in near.off_area


# Random object 20 of seed 0 (a mesh 47 mm across, friction 0.73) had no plan through version 10:
# its first rounds allowed no tripod and its wide rounds none either. Version 11 plans it with this
# design of its first rounds, judged again by the wide limits: the middle 5.8 mm across its pad (the
# wide rounds allow 6.0), the thumb 10.3 mm along (0.1 mm beyond the margin, within what the pad
# reads). It holds; it does not turn (the rotation run loses it after 8.5°).
MESH_20_PARAMS = [
    *(0.0990051666543755, -0.0016655168525523904, 0.1710496322237967, 0.15392645899316548),
    *(1.2357471923508765, 0.19335785620329093, -0.11650357923601229, -0.009313563969890047),
    *(5.929805413068088, 0.0, 0.0, 1.396),
]


def test_an_object_whose_thumb_lies_just_beyond_the_margin_along_is_held() -> None:
    spec = random_objects(21, 0)[20]
    judge = TripodJudge(spec)
    tripod = design_tripod(judge.geometry, TripodParams.from_vector(np.array(MESH_20_PARAMS)))
    assert not isinstance(tripod, str), tripod
    assert judge.assess(tripod).violation > 0.0  # the first rounds' limits reject it
    judge.widen()
    wide = judge.assess(tripod)
    assert wide.violation > 0.0 and wide.read_along  # only the margin along: tried after all others
    thumb_along_m = abs(float(tripod.contacts[2].pad_offset_m[1]))
    assert 0.0102 < thumb_along_m <= sensed_along_limit_m(float(tripod.contacts[2].pad_offset_m[0]))
    setup = GraspSetup(tripod.q, tripod.object_pos, tripod.object_quat, thumb_along_pad=True)
    held = hold_trial(spec, setup, hold_s=3.0)
    assert held and held.hold_slip_m <= 1e-3
