"""How well the simulated pad reads a contact far out on its sensing area: sum and barycentre errors.

A probe (a cylinder lying across the finger, one lying along it, or a box face) is pressed
into the world's pad model (`TactileSynthesizer`, one sample per texel, as the world's pads)
with its contact at a known place on the pad, at a known normal force, and the WTS-FT frame's
point contact (`TactileFrame.contact`: the summed force and barycentre of the texels above the
threshold) is compared with it. The whole force is given to the pad, as the world gives it for
any contact within its counted region (±9.5 mm across, ±17.1 mm along,
`sim.contact_kernels`), so the sum's error is saturation alone and the barycentre's is the cut
at the matrix's side or end and the texel grid.

    python bench/pad_sensing_error.py --along 0,5,10,11,12,13,14,15 --across 0,3,5.1,6,7
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from dexskill.devices.tactile import TactileFrame
from dexskill.hands.allegro import pad_surface
from dexskill.sim.object_geometry import ObjectGeometry
from dexskill.sim.objects import object_from_dict
from dexskill.sim.tactile_synthesis import TactileSynthesizer

PROBES: dict[str, tuple[dict[str, Any], int]] = {
    # The random family is 45-75 mm across; a tripod lays its axis across the fingers.
    "cylinder 45 mm axis across": ({"shape": "cylinder", "radius": 0.0225, "height": 0.11}, 0),
    "cylinder 75 mm axis across": ({"shape": "cylinder", "radius": 0.0375, "height": 0.11}, 0),
    "cylinder 45 mm axis along": ({"shape": "cylinder", "radius": 0.0225, "height": 0.11}, 1),
    "box face": ({"shape": "box", "size": [0.06, 0.06, 0.11]}, 2),
}


def pressed_frame(
    synth: TactileSynthesizer, kind: int, size_m: float, offset_m: np.ndarray, force_n: float
) -> TactileFrame:
    """The frame of a probe touching the pad at ``offset_m`` (across, along) [m of arc] with ``force_n`` [N].

    ``kind`` 0: a cylinder of radius ``size_m`` whose axis lies across the pad (the pad's x,
    made square to the normal); 1: its axis along the pad (y); 2: a box whose face of half-depth
    ``size_m`` is the tangent plane there.
    """
    point, normal = pad_surface(np.asarray(offset_m, dtype=float))
    if kind == 2:
        # A box's local z is its 0.11-m side; its face normal to local x touches the pad.
        x_obj = -normal
        y_obj = np.array([1.0, 0.0, 0.0]) - normal * normal[0]
        y_obj /= np.linalg.norm(y_obj)
        R = np.stack([x_obj, y_obj, np.cross(x_obj, y_obj)], axis=1)
        origin = point + size_m * normal
    else:
        axis = np.eye(3)[kind] - normal * normal[kind]
        axis /= np.linalg.norm(axis)
        R = np.stack([normal, np.cross(axis, normal), axis], axis=1)
        origin = point + size_m * normal
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, origin
    return TactileFrame.from_forces(synth.texel_forces(np.eye(4)[None], T, np.array([force_n]))[0])


def probe_synth(name: str) -> tuple[TactileSynthesizer, int, float]:
    """The synthesizer, the probe's kind and its size [m] for a `PROBES` name."""
    fields, kind = PROBES[name]
    spec = object_from_dict({"name": "probe", "mass": 0.15, **fields}, base_dir=Path("."))
    size = float(fields["radius"]) if kind != 2 else 0.5 * float(fields["size"][0])
    return TactileSynthesizer(ObjectGeometry.from_spec(spec)), kind, size


def errors(
    synth: TactileSynthesizer, kind: int, size_m: float, offset_m: np.ndarray, force_n: float
) -> tuple[float, float, float, float]:
    """The read contact against the truth: sum error [N], barycentre error across and along [m of
    arc], and the distance [m] between the surface points the two place (`pad_surface`, as the
    controller places a sensed contact); NaN where nothing is read."""
    contact = pressed_frame(synth, kind, size_m, offset_m, force_n).contact()
    if contact is None:
        return float("nan"), float("nan"), float("nan"), float("nan")
    across, along = contact.point_pad[:2] - np.asarray(offset_m)
    read, _ = pad_surface(contact.point_pad[:2])
    true, _ = pad_surface(np.asarray(offset_m))
    return contact.force_n - force_n, float(across), float(along), float(np.linalg.norm(read - true))


def _floats(text: str) -> list[float]:
    return [float(v) for v in text.split(",") if v]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--across", default="0,3,5.1,6,7", help="offsets across [mm]")
    parser.add_argument("--along", default="0,5,10.2,11,12,13,14,15", help="offsets along [mm]")
    parser.add_argument("--forces", default="2,5,9", help="normal forces [N]")
    parser.add_argument("--probes", default=";".join(PROBES), help="probe names, separated by ';'")
    args = parser.parse_args()
    print("probe | across mm | along mm | F N | sum err N | bary err across mm | along mm | point err mm")
    for name in args.probes.split(";"):
        synth, kind, size = probe_synth(name)
        for across in _floats(args.across):
            for along in _floats(args.along):
                for force in _floats(args.forces):
                    offset = 1e-3 * np.array([across, along])
                    ds, dx, dy, dp = errors(synth, kind, size, offset, force)
                    print(
                        f"{name} | {across:.1f} | {along:.1f} | {force:.0f} | {ds:+.2f} | "
                        f"{1e3 * dx:+.2f} | {1e3 * dy:+.2f} | {1e3 * dp:.2f}"
                    )


if __name__ == "__main__":
    main()
