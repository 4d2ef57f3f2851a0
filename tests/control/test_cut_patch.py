"""A patch cut by the sensing area's side: its contact placed at the outermost column, not at the
barycentre that the cut pulls inwards, on cylinders pressed into the simulated pad at known places."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from dexskill.control.touch import OUTER_COLUMN_M, cut_patch_point_pad
from dexskill.devices.tactile import TactileFrame
from dexskill.sim.object_geometry import ObjectGeometry
from dexskill.sim.objects import object_from_dict
from dexskill.sim.tactile_synthesis import TactileSynthesizer
from tests.helpers import cylinder_on_pad


def _pressed(synth: TactileSynthesizer, radius_m: float, across_m: float, force_n: float) -> TactileFrame:
    """The frame of a cylinder lying along the pad, touching it ``across_m`` [m] across its crest."""
    T_pad_object = cylinder_on_pad(across_m, radius_m, axis=1)
    return TactileFrame.from_forces(synth.texel_forces(np.eye(4)[None], T_pad_object, np.array([force_n]))[0])


def test_a_contact_beyond_the_outer_column_is_read_closer_than_by_its_barycentre() -> None:
    """Cylinders of 40–90 mm pressed at 3–9 N, 6–8 mm across (beyond the outer column's centre at
    5.7 mm, up to the matrix's side at 7.6 mm), on either side: the barycentre reads them up to
    3.3 mm inside, the cut-aware point within 2.3 mm and never farther."""
    for radius_m in (0.02, 0.045):
        spec = object_from_dict(
            {"name": "probe", "mass": 0.15, "shape": "cylinder", "radius": radius_m, "height": 0.11},
            base_dir=Path("."),
        )
        synth = TactileSynthesizer(ObjectGeometry.from_spec(spec))
        for across_m in (-0.008, -0.007, -0.006, 0.006, 0.007, 0.008):
            for force_n in (3.0, 6.0, 9.0):
                frame = _pressed(synth, radius_m, across_m, force_n)
                contact = frame.contact()
                assert contact is not None
                barycentre_error = abs(contact.point_pad[0] - across_m)
                cut_error = abs(cut_patch_point_pad(frame, contact)[0] - across_m)
                assert cut_error <= 0.0023 + 1e-9
                assert cut_error < barycentre_error + 1e-9
                # Along the pad nothing is cut: the barycentre's reading stays.
                assert cut_patch_point_pad(frame, contact)[1] == contact.point_pad[1]


def test_a_patch_whose_heaviest_column_is_inner_keeps_its_barycentre() -> None:
    spec = object_from_dict(
        {"name": "probe", "mass": 0.15, "shape": "cylinder", "radius": 0.03, "height": 0.11},
        base_dir=Path("."),
    )
    synth = TactileSynthesizer(ObjectGeometry.from_spec(spec))
    for across_m in (-0.003, 0.0, 0.002):
        frame = _pressed(synth, 0.03, across_m, 6.0)
        contact = frame.contact()
        assert contact is not None
        assert np.array_equal(cut_patch_point_pad(frame, contact), contact.point_pad[:2])
        assert abs(contact.point_pad[0]) < OUTER_COLUMN_M
