"""Tactile synthesis: the batched fast path against a straightforward reference.

The reference takes every pad and every sample on its own: the sample's ray is
cast with MuJoCo's ``mj_ray`` against the compiled object, and the Winkler
indentation δ is found by bisection. The synthesizer moves all pads' rays at
once, meets them with the object's face planes in one product, culls the
slices no ray reaches and solves δ in closed form from one sort. The two
paths share only the pad's shape (`pad_surface`) and the object's MJCF.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import pytest

from dexskill.devices.tactile import COLUMNS, ROWS, TEXEL_PITCH_M
from dexskill.hands.allegro import pad_surface
from dexskill.sim.object_geometry import ObjectGeometry
from dexskill.sim.objects import ObjectSpec, load_object, object_from_dict
from dexskill.sim.ray_casting import RayBundle
from dexskill.sim.tactile_synthesis import PadModel, TactileSynthesizer, winkler_loads
from tests.helpers import cylinder_on_pad

INLINE: dict[str, dict[str, Any]] = {
    "cylinder": {"shape": "cylinder", "radius": 0.03, "height": 0.11},
    "sphere": {"shape": "sphere", "radius": 0.035},
    "box": {"shape": "box", "size": [0.05, 0.06, 0.10]},
    "ellipsoid": {"shape": "ellipsoid", "size": [0.05, 0.07, 0.12]},
}
OBJECTS = ("bottle", "curvy-bottle", "flat-jar", *INLINE)
DEFAULT_PAD = PadModel()


def _spec(name: str) -> ObjectSpec:
    if name in INLINE:
        return object_from_dict({"name": name, "mass": 0.15, **INLINE[name]}, base_dir=Path("."))
    return load_object(name)


class _MjObject:
    """The object alone in a MuJoCo world, placed by a pose, for ``mj_ray``."""

    def __init__(self, geometry: ObjectGeometry, T_world_object: np.ndarray) -> None:
        xml = f"""
        <mujoco>
          <asset>{geometry.mjcf_assets("obj")}</asset>
          <worldbody><body name="obj"><freejoint/>{geometry.mjcf_inertial()}
            {geometry.mjcf_geoms("obj")}</body></worldbody>
        </mujoco>"""
        self.model = mujoco.MjModel.from_xml_string(xml)
        self.data = mujoco.MjData(self.model)
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, T_world_object[:3, :3].ravel())
        self.data.qpos[:3] = T_world_object[:3, 3]
        self.data.qpos[3:7] = quat
        mujoco.mj_forward(self.model, self.data)
        self._geomid = np.zeros(1, np.int32)

    def ray(self, origin: np.ndarray, direction: np.ndarray) -> float:
        t = mujoco.mj_ray(self.model, self.data, origin, direction, None, 1, -1, self._geomid)
        return float("inf") if t < 0 else float(t)


def _bisect_delta(gaps: np.ndarray, force_n: float, k_area: float) -> float:
    """δ with Σ k_area · max(0, δ − g) = force_n, by bisection between min g and min g + F / k_area."""
    lo = float(gaps.min())
    hi = lo + force_n / k_area
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if k_area * np.maximum(mid - gaps, 0.0).sum() < force_n:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def _pad_rays(model: PadModel) -> list[tuple[int, int, np.ndarray, np.ndarray]]:
    """(row, column, origin [m], direction) of every sample ray, pad frame, written out texel by texel."""
    n = model.samples_per_texel
    sub = ((np.arange(n) + 0.5) / n - 0.5) * TEXEL_PITCH_M
    rays = []
    for row in range(ROWS):
        for col in range(COLUMNS):
            for du in sub:
                for dv in sub:
                    x = (col - (COLUMNS - 1) / 2) * TEXEL_PITCH_M + du
                    y = (row - (ROWS - 1) / 2) * TEXEL_PITCH_M + dv
                    point, normal = pad_surface(np.array([x, y]))
                    rays.append((row, col, point - model.backoff_m * normal, normal))
    return rays


def _reference_texel_forces(
    geometry: ObjectGeometry,
    model: PadModel,
    T_world_pads: np.ndarray,
    T_world_object: np.ndarray,
    force_n: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Texel forces (P, ROWS, COLUMNS) [N], pad by pad and sample by sample, and each loaded pad's
    smallest gap [m] (P,) (inf for a pad without force).

    Every ray origin must lie outside the object (`_pads_on` makes sure): from inside,
    ``mj_ray`` reports the exit, where the synthesis takes the entry behind the origin.
    """
    mj = _MjObject(geometry, T_world_object)
    k_area = model.stiffness_n_per_m3 * TEXEL_PITCH_M**2 / model.samples_per_texel**2
    rays = _pad_rays(model)
    out = np.zeros((len(T_world_pads), ROWS, COLUMNS))
    smallest = np.full(len(T_world_pads), np.inf)
    for p, T in enumerate(T_world_pads):
        if force_n[p] <= 0:
            continue
        gaps = np.array(
            [mj.ray(T[:3, :3] @ o + T[:3, 3], T[:3, :3] @ u) - model.backoff_m for _, _, o, u in rays]
        )
        smallest[p] = gaps.min()
        if not np.isfinite(gaps).any():
            continue
        delta = _bisect_delta(gaps[np.isfinite(gaps)], float(force_n[p]), k_area)
        for (row, col, _, _), gap in zip(rays, gaps, strict=True):
            out[p, row, col] += k_area * max(0.0, delta - gap)
    return out, smallest


def _random_rotation(rng: np.random.Generator) -> np.ndarray:
    q = rng.normal(size=4)
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, q / np.linalg.norm(q))
    return R.reshape(3, 3)


def _frame(z: np.ndarray, origin: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A pose (4, 4) whose z axis is ``z`` (unit), turned randomly about it."""
    x = np.cross(z, rng.normal(size=3))
    x /= np.linalg.norm(x)
    T = np.eye(4)
    T[:3, :3] = np.column_stack([x, np.cross(z, x), z])
    T[:3, 3] = origin
    return T


def _pads_on(
    geometry: ObjectGeometry,
    T_world_object: np.ndarray,
    rng: np.random.Generator,
    *,
    model: PadModel = DEFAULT_PAD,
    max_z_m: float = 1.0,
    hover: bool = False,
) -> tuple[np.ndarray, np.ndarray]:
    """Four pad poses (4, 4, 4) and forces (4,): three pressed on the object (the first of them
    hovering 2–3.5 mm above it if ``hover``), and one with no force or far away, looking away.

    A pad sits at a random surface point, its normal within about 10° of the surface normal
    (taken from three nearby hits), no farther than ``max_z_m`` from the object's mid-plane. A
    pose with a ray origin inside the object (the ray back from it hits) is drawn again.
    """
    mj = _MjObject(geometry, T_world_object)
    R, centre = T_world_object[:3, :3], T_world_object[:3, 3]
    rays = _pad_rays(model)

    def hit(d: np.ndarray) -> np.ndarray | None:
        d = R @ (d / np.linalg.norm(d))
        t = mj.ray(centre + 0.3 * d, -d)
        return None if not np.isfinite(t) else centre + (0.3 - t) * d

    pads, forces = [], []
    while len(pads) < 3:
        d = rng.normal(size=3) * [1.0, 1.0, 0.6]
        d[2] = np.clip(d[2], -max_z_m, max_z_m)
        a, b = np.cross(d, rng.normal(size=3)), np.zeros(3)
        b = np.cross(d, a)
        points = [hit(d), hit(d + 0.01 * a / np.linalg.norm(a)), hit(d + 0.01 * b / np.linalg.norm(b))]
        if any(p is None for p in points):
            continue
        p0, p1, p2 = (np.asarray(p) for p in points)
        outward = np.cross(p1 - p0, p2 - p0)
        outward *= np.sign(outward @ (p0 - centre)) / np.linalg.norm(outward)
        tilt = rng.normal(size=3) * 0.1
        z = -outward + tilt - (tilt @ outward) * outward
        z /= np.linalg.norm(z)
        # The gap of the crest: < 0 pressed into the surface, > 0 hovering above it.
        gap = rng.uniform(0.002, 0.0035) if hover and not pads else rng.uniform(-0.0015, 0.001)
        T = _frame(z, p0 - gap * z, rng)
        if any(np.isfinite(mj.ray(T[:3, :3] @ o + T[:3, 3], -(T[:3, :3] @ u))) for _, _, o, u in rays):
            continue
        pads.append(T)
        forces.append(rng.uniform(0.3, 15.0))
    if rng.random() < 0.5:
        pads.append(pads[0].copy())
        forces.append(0.0)  # touching, but no force on the sensing area
    else:
        away = pads[1].copy()
        away[:3, 3] -= 0.5 * away[:3, 2]  # half a metre off the surface
        away[:3, 2] *= -1.0  # and looking away from the object: every ray misses
        away[:3, 0] *= -1.0
        forces.append(4.0)
        pads.append(away)
    return np.stack(pads), np.array(forces)


@pytest.mark.parametrize("samples_per_texel", [1, 2])
@pytest.mark.parametrize("name", OBJECTS)
def test_fast_synthesis_matches_the_sample_by_sample_reference(name: str, samples_per_texel: int) -> None:
    rng = np.random.default_rng([samples_per_texel, *name.encode()])
    geometry = ObjectGeometry.from_spec(_spec(name))
    model = PadModel(samples_per_texel=samples_per_texel)
    synth = TactileSynthesizer(geometry, model)
    trials = 6 if samples_per_texel == 1 else 2
    lit, recast = 0, 0
    for trial in range(trials):
        T_world_object = np.eye(4)
        T_world_object[:3, :3] = _random_rotation(rng)
        T_world_object[:3, 3] = rng.uniform(-0.1, 0.1, size=3)
        pads, forces = _pads_on(geometry, T_world_object, rng, model=model, hover=trial % 2 == 1)
        expected, smallest_gap = _reference_texel_forces(geometry, model, pads, T_world_object, forces)
        got = synth.texel_forces(pads, T_world_object, forces)
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-6)
        # The loads carry each pressed pad's force; the fourth pad stays dark.
        np.testing.assert_allclose(got[:3].sum(axis=(1, 2)), forces[:3], rtol=1e-9)
        assert not got[3].any()
        lit += int((got[:3] > 1e-3).sum())
        recast += smallest_gap.max() > 0.001
    assert lit > 10 * trials  # patches, not single texels
    # A pad whose smallest gap exceeds the 1 mm the first, culled cast expects: the full recast.
    assert recast >= trials // 2


def test_a_subset_of_pieces_restricts_the_cast() -> None:
    """``pieces`` confines the synthesis to those slices: the same as Winkler loads over gaps cast
    ray by ray (`ObjectGeometry.ray_distance`) against just those slices."""
    geometry = ObjectGeometry.from_spec(load_object("curvy-bottle"))
    model = PadModel()
    synth = TactileSynthesizer(geometry, model)
    pads, forces = _pads_on(geometry, np.eye(4), np.random.default_rng(5), max_z_m=0.1)
    rays = _pad_rays(model)
    origins = np.array([o for _, _, o, _ in rays])
    directions = np.array([u for _, _, _, u in rays])
    k_area = model.stiffness_n_per_m3 * TEXEL_PITCH_M**2
    full = synth.texel_forces(pads, np.eye(4), forces)
    assert full[:3].all(axis=(1, 2)).sum() == 0 and full[:3].any(axis=(1, 2)).all()
    for subset in [(0,), (4, 5), (2, 3, 4, 5, 6, 7), tuple(range(len(geometry.pieces)))]:
        gaps = np.stack(
            [
                geometry.ray_distance(
                    origins @ T[:3, :3].T + T[:3, 3], directions @ T[:3, :3].T, pieces=subset
                )
                for T in pads
            ]
        )
        expected = winkler_loads(gaps - model.backoff_m, forces, k_area).reshape(-1, ROWS, COLUMNS)
        got = synth.texel_forces(pads, np.eye(4), forces, pieces=subset)
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-9)
    np.testing.assert_allclose(got, full, rtol=0, atol=1e-9)


@pytest.mark.parametrize("name", OBJECTS)
def test_cast_bundle_agrees_with_ray_distance(name: str) -> None:
    """Every bundle ray moved by every frame, cast one by one, gives the same answers; with a
    reach, answers up to it are the same and answers beyond it are the same or inf."""
    rng = np.random.default_rng(len(name))
    geometry = ObjectGeometry.from_spec(_spec(name))
    origins = rng.normal(size=(40, 3)) * 0.01
    directions = rng.normal(size=(40, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    bundle = RayBundle.from_rays(origins, directions)
    frames = np.tile(np.eye(4), (5, 1, 1))
    for T in frames:
        T[:3, :3] = _random_rotation(rng)
        T[:3, 3] = rng.normal(size=3) * [0.02, 0.02, 0.05]
    expected = np.stack(
        [geometry.ray_distance(origins @ T[:3, :3].T + T[:3, 3], directions @ T[:3, :3].T) for T in frames]
    )
    hit = np.isfinite(expected)
    assert 20 < hit.sum() < 180
    got = geometry.cast_bundle(bundle, frames)
    np.testing.assert_array_equal(np.isfinite(got), hit)
    np.testing.assert_allclose(got[hit], expected[hit], rtol=0, atol=1e-12)
    reach = rng.uniform(0.0, 0.03, size=len(frames))
    near = geometry.cast_bundle(bundle, frames, max_distance=reach)
    within = expected <= reach[:, None]
    assert within.sum() > 10
    np.testing.assert_allclose(near[within], expected[within], rtol=0, atol=1e-12)
    beyond = ~within
    assert np.all(np.isinf(near[beyond]) | np.isclose(near[beyond], expected[beyond], rtol=0, atol=1e-12))
    if len(geometry.pieces) > 1:  # a stack of slices: some slices out of reach were skipped
        assert np.isinf(near[beyond & hit]).any()


def test_a_slice_met_at_the_end_of_the_reach_is_cast() -> None:
    """Rays down the bottle's axis from above its neck, 20 mm off the axis, miss the neck and enter
    the shoulder slice at 18.5 mm: a reach just past that finds it, a shorter one may skip it."""
    geometry = ObjectGeometry.from_spec(load_object("bottle"))
    angles = np.linspace(0.0, 2 * np.pi, 9)[:-1]
    origins = np.column_stack([0.02 * np.cos(angles), 0.02 * np.sin(angles), np.full(8, 0.07)])
    bundle = RayBundle.from_rays(origins, np.tile([0.0, 0.0, -1.0], (8, 1)))
    frame = np.eye(4)[None]
    expected = geometry.ray_distance(origins, np.tile([0.0, 0.0, -1.0], (8, 1)))
    assert np.all((expected > 0.0184) & (expected < 0.0186))
    np.testing.assert_allclose(geometry.cast_bundle(bundle, frame, max_distance=[0.0187])[0], expected)
    assert np.isinf(geometry.cast_bundle(bundle, frame, max_distance=[0.01])).all()


def test_bundle_checks_its_inputs() -> None:
    geometry = ObjectGeometry.from_spec(load_object("bottle"))
    with pytest.raises(ValueError, match=r"\(S, 3\)"):
        RayBundle.from_rays(np.zeros((3, 3)), np.zeros((3, 2)))
    bundle = RayBundle.from_rays(np.zeros((3, 3)), np.eye(3))
    assert bundle.size == 3
    with pytest.raises(ValueError, match=r"\(P, 4, 4\)"):
        geometry.cast_bundle(bundle, np.eye(4))
    with pytest.raises(ValueError, match="pieces"):
        geometry.cast_bundle(bundle, np.eye(4)[None], pieces=(99,), max_distance=[0.1])


def test_winkler_closed_form_matches_bisection() -> None:
    rng = np.random.default_rng(11)
    k_area = 722.0
    gaps = rng.uniform(-0.002, 0.006, size=(200, 32))
    gaps[rng.random(gaps.shape) < 0.3] = np.inf  # samples with nothing below them
    gaps[7] = np.inf  # a pad with no finite gap at all
    forces = rng.uniform(0.0, 30.0, size=200)
    forces[::9] = 0.0
    loads = winkler_loads(gaps, forces, k_area)
    for p in range(len(gaps)):
        finite = np.isfinite(gaps[p])
        if forces[p] == 0 or not finite.any():
            assert not loads[p].any()
            continue
        delta = _bisect_delta(gaps[p, finite], forces[p], k_area)
        np.testing.assert_allclose(loads[p], k_area * np.maximum(delta - gaps[p], 0.0), rtol=0, atol=1e-9)
        assert loads[p].sum() == pytest.approx(forces[p], rel=1e-12)


def _cylinder_on_pad(across_m: float, radius_m: float = 0.03) -> np.ndarray:
    """T_pad_object of a cylinder touching the pad at (across_m, 0), its axis along the pad's x, turned
    with the surface: the thumb on a bottle's body, its patch ``across_m`` off the centre line."""
    return cylinder_on_pad(across_m, radius_m, axis=0)


def test_two_by_two_samples_integrate_each_texel_as_a_fine_grid_does() -> None:
    """A texel reads the pressure over its square: the 2 × 2 midpoint rule is within 0.1 N of 8 × 8 on
    every texel, for a bottle-sized cylinder at the thumb's forces, centred or near the edge; the
    default centre sample is not (it lights fewer texels, so more of them saturate)."""
    geometry = ObjectGeometry.from_spec(_spec("cylinder"))
    fine = TactileSynthesizer(geometry, PadModel(samples_per_texel=8))
    default = TactileSynthesizer(geometry, PadModel(samples_per_texel=2))
    centre_only = TactileSynthesizer(geometry)
    worst_default, worst_centre = 0.0, 0.0
    for across_m in (0.0, 0.002, 0.004, 0.006):
        T_object = _cylinder_on_pad(across_m)
        for force_n in (5.0, 7.5, 9.5):
            want = fine.texel_forces(np.eye(4)[None], T_object, np.array([force_n]))
            got = default.texel_forces(np.eye(4)[None], T_object, np.array([force_n]))
            assert got.sum() == pytest.approx(force_n, rel=1e-9)
            worst_default = max(worst_default, float(np.abs(got - want).max()))
            coarse = centre_only.texel_forces(np.eye(4)[None], T_object, np.array([force_n]))
            worst_centre = max(worst_centre, float(np.abs(coarse - want).max()))
    assert worst_default < 0.1
    assert worst_centre > 0.2


def test_guard_cells_carry_the_part_of_a_patch_beyond_the_matrix_unread() -> None:
    """With a ring of guard cells a patch centred on the matrix's edge reads less than its force (the
    rest lies on the unread elastomer), and the compiled kernel agrees with the numpy path."""
    geometry = ObjectGeometry.from_spec(_spec("cylinder"))
    edge_m = COLUMNS / 2 * TEXEL_PITCH_M
    T_object = _cylinder_on_pad(edge_m)
    force = np.array([5.0])
    crowded = TactileSynthesizer(geometry, PadModel(samples_per_texel=2)).texel_forces(
        np.eye(4)[None], T_object, force
    )
    guarded_synth = TactileSynthesizer(geometry, PadModel(samples_per_texel=2, guard_texels=1))
    guarded = guarded_synth.texel_forces(np.eye(4)[None], T_object, force)
    assert crowded.sum() == pytest.approx(5.0, rel=1e-9)
    assert 0.5 < guarded.sum() < 4.0  # about half the patch lies beyond the matrix
    assert guarded[..., 0].sum() == 0.0 and guarded[..., -1].sum() > crowded[..., -1].sum() * 0.3
    out = np.zeros((1, ROWS * COLUMNS))
    guarded_synth.texel_forces_into(
        np.zeros((1, 3)), np.eye(3).reshape(1, 9), np.array([0]),
        T_object[:3, 3][None], T_object[:3, :3].reshape(1, 9), 0, force, out,
    )  # fmt: skip
    np.testing.assert_allclose(out.reshape(guarded.shape), guarded, rtol=0, atol=1e-9)
