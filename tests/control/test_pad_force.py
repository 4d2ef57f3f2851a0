"""The saturation-aware pad force: the plain sum where nothing clips, the clipped texels' share recovered
from the unclipped ones on fields of known force, and bad input refused by name."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from dexskill.control import pad_force, pad_force_kernel
from dexskill.control.pad_force import (
    _BASIS,
    CURVATURE_FLAT_N,
    PadForceStatus,
    estimate_pad_force,
    estimate_texel_force,
)
from dexskill.control.touch import ESTIMATED_FINGERS, contact_forces_n
from dexskill.core.errors import ConfigError, SafetyStop
from dexskill.devices.tactile import (
    COLUMNS,
    FULL_SCALE_FORCE_N,
    ROWS,
    TEXEL_PITCH_M,
    TactileFrame,
    texel_centres_pad,
)
from dexskill.hands.allegro import PAD_RADIUS_M, Finger, pad_surface
from dexskill.sim.object_geometry import ObjectGeometry
from dexskill.sim.objects import object_from_dict
from dexskill.sim.tactile_synthesis import TactileSynthesizer


def _paraboloid(peak_n: float, u0: float, v0: float, kappa_u: float, kappa_v: float) -> np.ndarray:
    """Texel forces [N] (ROWS, COLUMNS) of max(0, peak − κu (u − u0)² − κv (v − v0)²), u, v the texel
    centres on the fingertip seen along the pad's normal [pitches] (the estimator's coordinates)."""
    u = pad_surface(texel_centres_pad())[1][..., 0] * PAD_RADIUS_M / TEXEL_PITCH_M
    v = pad_surface(texel_centres_pad())[1][..., 1] * PAD_RADIUS_M / TEXEL_PITCH_M
    return np.maximum(0.0, peak_n - kappa_u * (u - u0) ** 2 - kappa_v * (v - v0) ** 2)


def _geometry(shape: dict[str, object]) -> ObjectGeometry:
    spec = object_from_dict({"name": "probe", "mass": 0.15, **shape}, base_dir=Path("."))
    return ObjectGeometry.from_spec(spec)


def test_a_frame_with_nothing_clipped_reads_its_plain_sum() -> None:
    rng = np.random.default_rng(3)
    for _ in range(50):
        forces = rng.uniform(0.0, 1.2, size=(ROWS, COLUMNS)) * (rng.random((ROWS, COLUMNS)) < 0.5)
        frame = TactileFrame.from_forces(forces)
        estimate = estimate_pad_force(frame)
        contact = frame.contact()
        assert estimate.status is PadForceStatus.UNCLIPPED
        assert estimate.force_n == estimate.sum_n == (0.0 if contact is None else contact.force_n)


def test_a_clipped_paraboloid_of_a_flat_object_is_recovered_where_the_plain_sum_under_reads() -> None:
    """Fields of the fitted shape with a flat object's curvature, peaked 1.5–2.3 N (up to 1.9 × full
    scale) within a texel of the matrix's centre: the plain sum under-reads them by up to about 2 N,
    the estimate reads each within 0.05 N."""
    rng = np.random.default_rng(7)
    worst_plain, worst_estimate = 0.0, 0.0
    for _ in range(100):
        u0, v0 = rng.uniform(-0.5, 0.5), rng.uniform(-1.0, 1.0)
        field = _paraboloid(rng.uniform(1.5, 2.3), u0, v0, CURVATURE_FLAT_N, CURVATURE_FLAT_N)
        true_n = float(field[field > 0.01].sum())
        estimate = estimate_texel_force(np.minimum(field, FULL_SCALE_FORCE_N))
        assert estimate.status is PadForceStatus.FITTED
        worst_plain = max(worst_plain, true_n - estimate.sum_n)
        worst_estimate = max(worst_estimate, abs(estimate.force_n - true_n))
    assert worst_plain > 1.0
    assert worst_estimate < 0.05


def test_a_more_curved_clipped_paraboloid_reads_between_the_plain_sum_and_its_force() -> None:
    """A convex object adds curvature the 4-texel-wide matrix cannot always tell apart from a lower
    peak (a ring of texels around a 2 × 2 clipped core has u² + v² alike): the fit, held no flatter
    than a flat object's field, then reads a bound, never above the force and never below the sum."""
    rng = np.random.default_rng(11)
    for _ in range(100):
        field = _paraboloid(
            rng.uniform(1.5, 2.3),
            rng.uniform(-0.5, 0.5),
            rng.uniform(-1.0, 1.0),
            rng.uniform(CURVATURE_FLAT_N, 0.8),
            rng.uniform(CURVATURE_FLAT_N, 0.8),
        )
        true_n = float(field[field > 0.01].sum())
        estimate = estimate_texel_force(np.minimum(field, FULL_SCALE_FORCE_N))
        assert estimate.sum_n - 1e-9 <= estimate.force_n <= true_n + 0.05


@pytest.mark.parametrize("across_m", [0.0, 0.004])
@pytest.mark.parametrize("force_n", [9.5, 11.0])
def test_the_simulated_pad_on_a_bottle_sized_cylinder_reads_most_of_what_the_clip_loses(
    across_m: float, force_n: float
) -> None:
    """The simulated pad (a Winkler layer, default sampling) pressed by a 30-mm cylinder at the thumb's
    forces, centred and 4 mm across: the clipped sum misses 1.6–2.8 N, the estimate less than a
    quarter of that and at most 0.45 N, never reading above the force."""
    synth = TactileSynthesizer(_geometry({"shape": "cylinder", "radius": 0.03, "height": 0.11}))
    point, normal = pad_surface(np.array([across_m, 0.0]))
    axis = np.array([1.0, 0.0, 0.0]) - normal * normal[0]
    axis /= np.linalg.norm(axis)
    T_pad_object = np.eye(4)
    T_pad_object[:3, :3] = np.stack([normal, np.cross(axis, normal), axis], axis=1)
    T_pad_object[:3, 3] = point + 0.03 * normal
    forces = synth.texel_forces(np.eye(4)[None], T_pad_object, np.array([force_n]))[0]
    frame = TactileFrame.from_forces(forces)
    estimate = estimate_pad_force(frame)
    lost_n = force_n - estimate.sum_n
    assert lost_n > 1.5
    assert -0.05 < force_n - estimate.force_n < min(0.45, 0.25 * lost_n)


def test_the_curvature_bound_is_what_a_flat_object_makes_on_the_simulated_pad() -> None:
    """A box face pressed flat on the pad below full scale: a free least-squares paraboloid through its
    lit texels has the curvature the estimator assumes as its least, both ways."""
    synth = TactileSynthesizer(_geometry({"shape": "box", "size": [0.05, 0.06, 0.10]}))
    T_pad_object = np.eye(4)
    T_pad_object[2, 3] = 0.05  # the box's −z face on the pad's crest
    forces = synth.texel_forces(np.eye(4)[None], T_pad_object, np.array([6.0]))[0].ravel()
    assert forces.max() < FULL_SCALE_FORCE_N
    lit = forces > 0.01
    assert lit.sum() >= 8
    coef = np.linalg.lstsq(_BASIS[lit], forces[lit], rcond=None)[0]
    assert -coef[3] == pytest.approx(CURVATURE_FLAT_N, abs=0.03)
    assert -coef[4] == pytest.approx(CURVATURE_FLAT_N, abs=0.03)


def test_the_compiled_fit_agrees_with_the_numpy_reference() -> None:
    """Random patches, clipped or not, some with noise: the compiled active set and the numpy one give
    the same coefficients."""
    rng = np.random.default_rng(5)
    for _ in range(200):
        field = _paraboloid(
            rng.uniform(0.8, 2.6),
            rng.uniform(-2.5, 2.5),
            rng.uniform(-5.0, 5.0),
            rng.uniform(0.2, 1.0),
            rng.uniform(0.2, 1.0),
        ).ravel()
        field = np.clip(field + rng.normal(0.0, 0.02, field.shape) * (field > 0), 0.0, FULL_SCALE_FORCE_N)
        clipped = field >= FULL_SCALE_FORCE_N
        lit = field > 0.01
        free = lit & ~clipped
        if not (clipped.any() and free.any()):
            continue
        want = pad_force._fit(field, free, clipped, ~lit, 0.01, FULL_SCALE_FORCE_N)
        got = np.empty(5)
        pad_force_kernel.fit(
            field, free, clipped, ~lit, pad_force._BASIS, 0.01, FULL_SCALE_FORCE_N,
            CURVATURE_FLAT_N, pad_force.PRIOR_WEIGHT, pad_force._RIDGE, pad_force._ACTIVE_SET_ROUNDS, got,
        )  # fmt: skip
        np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9)


def test_a_clipped_patch_with_no_unclipped_texel_reads_its_plain_sum_as_a_bound() -> None:
    forces = np.zeros((ROWS, COLUMNS))
    forces[3:5, 1:3] = FULL_SCALE_FORCE_N
    estimate = estimate_texel_force(forces)
    assert estimate.status is PadForceStatus.BOUND
    assert estimate.force_n == estimate.sum_n == pytest.approx(4 * FULL_SCALE_FORCE_N)


@pytest.mark.parametrize(
    ("forces", "names"),
    [
        (np.full((ROWS, COLUMNS), np.nan), "NaN"),
        (np.full((ROWS, COLUMNS), np.inf), "infinite"),
        (np.zeros((COLUMNS, ROWS)), "shape"),
        (-np.ones((ROWS, COLUMNS)), "full scale"),
        (np.full((ROWS, COLUMNS), 2.0), "full scale"),
    ],
)
def test_garbage_texel_forces_are_refused_by_name(forces: np.ndarray, names: str) -> None:
    with pytest.raises(ConfigError, match=names):
        estimate_texel_force(forces)


def test_a_corrupt_frame_never_reaches_the_estimate() -> None:
    counts = np.zeros((ROWS, COLUMNS))
    counts[2, 2] = np.nan
    with pytest.raises(SafetyStop, match="NaN"):
        estimate_pad_force(TactileFrame(counts))


def test_the_controller_reads_the_estimate_only_on_the_fingers_it_names() -> None:
    """contact_forces_n: a clipped pad reads the estimate on the fingers ``estimated`` names (the
    rotation controller's thumb) and its plain sum elsewhere; an unclipped pad its sum everywhere."""
    clipped = TactileFrame.from_forces(
        np.minimum(_paraboloid(2.0, 0.2, 0.3, CURVATURE_FLAT_N, CURVATURE_FLAT_N), FULL_SCALE_FORCE_N)
    )
    unclipped = TactileFrame.from_forces(_paraboloid(1.0, 0.0, 0.0, CURVATURE_FLAT_N, CURVATURE_FLAT_N))
    frames = [clipped, unclipped, TactileFrame.zeros(), clipped]
    fingers = (Finger.INDEX, Finger.MIDDLE, Finger.RING, Finger.THUMB)
    read = contact_forces_n(frames, fingers, estimated=ESTIMATED_FINGERS)
    plain = contact_forces_n(frames, fingers)
    assert frozenset({Finger.THUMB}) == ESTIMATED_FINGERS
    assert read[Finger.THUMB] == estimate_pad_force(clipped).force_n > plain[Finger.THUMB] + 0.5
    assert read[Finger.INDEX] == plain[Finger.INDEX] == plain[Finger.THUMB]
    assert read[Finger.MIDDLE] == plain[Finger.MIDDLE] == unclipped.contact().force_n  # type: ignore[union-attr]
    assert read[Finger.RING] == plain[Finger.RING] == 0.0


def test_the_estimate_is_asked_for_in_the_controller_s_config_and_bad_fingers_are_refused() -> None:
    from dexskill.control.virtual_contact_config import VirtualContactConfig
    from dexskill.core.errors import ConfigError

    assert VirtualContactConfig().estimated_fingers == frozenset()  # the plain sum by default
    assert VirtualContactConfig(estimated_fingers=ESTIMATED_FINGERS).estimated_fingers == ESTIMATED_FINGERS
    with pytest.raises(ConfigError, match="estimated_fingers must hold Finger values"):
        VirtualContactConfig(estimated_fingers=frozenset({"thumb"}))  # type: ignore[arg-type]
