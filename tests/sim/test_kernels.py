"""The compiled per-period work (dexskill.sim.kernels) against the numpy reference path it replaces."""

from pathlib import Path

import mujoco
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from dexskill.control import TRIPOD_PRESHAPE, ForceGrasp, GraspConfig
from dexskill.devices.tactile import PAD_LENGTH_M, PAD_WIDTH_M, TEXEL_PITCH_M
from dexskill.hands.allegro import N_JOINTS, PAD_RADIUS_M, gravity_torques, pad_coordinates
from dexskill.hands.servo import JointServo, ServoConfig
from dexskill.sim import Recorder, kernels, load_episode
from dexskill.sim.object_geometry import ObjectGeometry
from dexskill.sim.objects import ObjectSpec, load_object, object_from_dict
from dexskill.sim.step_schema import STEP_FIELDS
from dexskill.sim.tactile_synthesis import TactileSynthesizer
from dexskill.sim.world import World, WorldConfig

SHAPES = {
    "sphere": {"shape": "sphere", "radius": 0.03},
    "box": {"shape": "box", "size": [0.05, 0.06, 0.08]},
    "cylinder": {"shape": "cylinder", "radius": 0.03, "height": 0.1},
    "ellipsoid": {"shape": "ellipsoid", "size": [0.05, 0.06, 0.08]},
    "prism": {"shape": "prism", "radius": 0.035, "height": 0.1, "sides": 6},
}


def _spec(name: str) -> ObjectSpec:
    if name in SHAPES:
        return object_from_dict({"name": name, "mass": 0.1, **SHAPES[name]})
    return load_object(name)


def _pads_on_surface(
    geometry: ObjectGeometry, T_world_object: np.ndarray, rng: np.random.Generator, n: int
) -> tuple[np.ndarray, np.ndarray]:
    """n pad frames (world) facing the object, from 3 mm off its surface to 1.5 mm into it, and forces.

    Each pad looks at the object's centre along a random direction, its crest placed where a
    ray along that direction meets the surface (found by the numpy ray cast), then shifted.
    """
    T = np.empty((n, 4, 4))
    for k in range(n):
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        t_hit = geometry.ray_distance((0.2 * u)[None], (-u)[None])[0]
        depth = rng.uniform(-0.003, 0.0015)  # < 0: the pad stands off the surface
        z = -u + rng.normal(scale=0.15, size=3)  # tilted off the line to the centre
        z /= np.linalg.norm(z)
        x = np.cross(z, rng.normal(size=3))
        x /= np.linalg.norm(x)
        T_object_pad = np.eye(4)
        T_object_pad[:3, :3] = np.column_stack([x, np.cross(z, x), z])
        T_object_pad[:3, 3] = (0.2 - t_hit) * u - depth * z
        T[k] = T_world_object @ T_object_pad
    return T, rng.uniform(0.2, 9.0, size=n)


@pytest.mark.parametrize("name", [*SHAPES, "bottle", "curvy-bottle", "flat-jar"])
def test_compiled_texel_forces_equal_the_numpy_synthesis(name: str) -> None:
    """Random pads pressed on (or standing off) every kind of solid: the two paths agree to 1e-9 N."""
    rng = np.random.default_rng(7)
    synth = TactileSynthesizer(ObjectGeometry.from_spec(_spec(name)))
    for _ in range(10):
        T_object = np.eye(4)
        T_object[:3, :3] = Rotation.random(random_state=rng).as_matrix()
        T_object[:3, 3] = rng.normal(scale=0.05, size=3)
        T_pads, force = _pads_on_surface(synth.geometry, T_object, rng, 4)
        force[rng.integers(4)] = 0.0  # an unloaded pad reads zero
        reference = synth.texel_forces(T_pads, T_object, force).reshape(4, -1)
        out = np.full((4, reference.shape[1]), np.nan)
        synth.texel_forces_into(
            np.ascontiguousarray(T_pads[:, :3, 3]),
            T_pads[:, :3, :3].reshape(4, 9).copy(),
            np.arange(4),
            T_object[None, :3, 3].copy(),
            T_object[None, :3, :3].reshape(1, 9).copy(),
            0,
            force,
            out,
        )
        np.testing.assert_allclose(out, reference, rtol=0, atol=1e-9)
        loaded = force > 0
        np.testing.assert_allclose(
            out.sum(axis=1)[loaded & (reference.sum(axis=1) > 0)],
            force[loaded & (reference.sum(axis=1) > 0)],
            rtol=1e-9,
        )


def test_pad_sums_against_trigonometric_sensing_area() -> None:
    """Synthetic contacts: sums, force-weighted points, the sensing area from pad_coordinates, overflow."""
    rng = np.random.default_rng(3)
    slots = 5
    adr = np.array([0, 40, 80, 120])
    data = np.zeros(160)
    site_xpos = rng.normal(scale=0.05, size=(4, 3))
    R = Rotation.random(4, random_state=rng).as_matrix()
    site_xmat = R.reshape(4, 9)
    found = [0, 3, 5, 7]  # the last pad overflows its five slots
    expected_total, expected_sensed = np.zeros(4), np.zeros(4)
    expected_point = np.full((4, 3), np.nan)
    half = np.array([PAD_WIDTH_M / 2, PAD_LENGTH_M / 2]) + TEXEL_PITCH_M / 2
    for p, n in enumerate(found):
        data[adr[p]] = n
        points, forces = [], []
        for k in range(min(n, slots)):
            # Points on the fingertip sphere (centre PAD_RADIUS_M below the crest), some off the pad.
            a, b = rng.uniform(-1.3, 1.3, size=2) * half / PAD_RADIUS_M
            v = PAD_RADIUS_M * np.array([np.sin(a) * np.cos(b), np.sin(b), np.cos(a) * np.cos(b)])
            v[2] -= PAD_RADIUS_M
            x = R[p] @ v + site_xpos[p]
            f = rng.uniform(0.1, 3.0)
            base = adr[p] + k * kernels.CONTACT_SLOT
            data[base], data[base + 1], data[base + 4 : base + 7] = n, f, x
            points.append(x)
            forces.append(f)
            inside = np.all(np.abs(pad_coordinates(v)) <= half)
            expected_sensed[p] += f * inside
        if forces:
            expected_total[p] = sum(forces)
            expected_point[p] = np.average(points, axis=0, weights=forces)
    total, sensed, point = np.zeros(4), np.zeros(4), np.zeros((4, 3))
    missed = kernels.pad_sums(
        data, adr, slots, site_xpos, site_xmat, np.arange(4), kernels.TAN_HALF_ACROSS,
        kernels.SIN_HALF_ALONG, PAD_RADIUS_M, total, sensed, point,
    )  # fmt: skip
    assert missed == 2
    np.testing.assert_allclose(total, expected_total, rtol=1e-12)
    np.testing.assert_allclose(sensed, expected_sensed, rtol=1e-12)
    assert 0 < sensed[1:].sum() < total[1:].sum()  # some contacts were off the sensing area
    np.testing.assert_allclose(point, expected_point, rtol=1e-12, atol=1e-15)


def test_servo_kernel_equals_the_joint_servo() -> None:
    rng = np.random.default_rng(5)
    config = ServoConfig(ki=0.3, integral_limit_nm=0.02)
    servo = JointServo(config)
    integral = np.zeros(N_JOINTS)
    ctrl = np.zeros(N_JOINTS)
    kp = 2.5
    largest = 0.0
    for k in range(60):
        q = rng.normal(size=N_JOINTS)
        q_target = q + rng.normal(loc=1.0 if k < 30 else -0.2, size=N_JOINTS)  # winds up, then back
        tau = servo.feedforward(q_target, q, 0.003)
        kernels.servo_ctrl(q_target, q, integral, config.ki, 0.003, config.integral_limit_nm, kp, ctrl)
        np.testing.assert_array_equal(integral, servo.integral_nm)
        np.testing.assert_array_equal(ctrl, q_target + tau / kp)
        largest = max(largest, float(np.abs(integral).max()))
    assert largest == pytest.approx(0.02)  # the clamp was reached, and held


def test_mujoco_gravity_compensation_is_the_model_gravity() -> None:
    """The world's actuators carry τ_g(q) computed by MuJoCo; numpy's gravity_torques gives the same."""
    world = World()
    m, d = world.model, world.data
    rng = np.random.default_rng(11)
    for _ in range(20):
        d.qpos[:N_JOINTS] = rng.uniform(
            world.model.jnt_range[:N_JOINTS, 0], world.model.jnt_range[:N_JOINTS, 1]
        )
        d.qvel[:] = 0.0
        mujoco.mj_forward(m, d)
        np.testing.assert_allclose(
            d.qfrc_gravcomp[:N_JOINTS], gravity_torques(d.qpos[:N_JOINTS], m.opt.gravity.copy()), atol=1e-12
        )


def _grasped_run(compiled: bool, name: str, path: Path, *, sensor_slots: int | None = None) -> World:
    world = World(
        load_object(name),
        q_initial=TRIPOD_PRESHAPE,
        rng=np.random.default_rng(0),
        config=WorldConfig(compiled=compiled),
    )
    if sensor_slots is not None:  # fewer slots than contacts: the compiled path falls back every period
        fallback = world._fast_path(slots=sensor_slots)
        assert world._fast is not None
        # Carry on the noise already drawn, so that both paths see the same stream.
        fallback.noise[:], fallback.noise_next = world._fast.noise, world._fast.noise_next
        world._use_fast_path(fallback)
    world.command_joints(TRIPOD_PRESHAPE)
    with Recorder(path, mode="w") as rec:
        rec.begin_episode("run")
        world.attach_recorder(rec)
        ForceGrasp(world, GraspConfig(timeout_s=1.0)).close()
        world.release_object()
        world.step(100)
        world.attach_recorder(None)
        rec.end_episode()
    return world


@pytest.mark.parametrize(("name", "slots"), [("bottle", None), ("flat-jar", None), ("bottle", 0)])
def test_compiled_world_steps_and_records_as_the_numpy_world(
    name: str, slots: int | None, tmp_path: Path
) -> None:
    """A grasp closed, held and released on both paths: the same motion, frames and recording."""
    reference = _grasped_run(False, name, tmp_path / "numpy.h5")
    compiled = _grasped_run(True, name, tmp_path / "compiled.h5", sensor_slots=slots)
    np.testing.assert_array_equal(compiled.data.qpos, reference.data.qpos)
    for a, b in zip(compiled.tactile_frames(), reference.tactile_frames(), strict=True):
        np.testing.assert_array_equal(a.counts, b.counts)
        assert a.timestamp_s == b.timestamp_s
    for a, b in zip(compiled.pad_contacts(), reference.pad_contacts(), strict=True):
        assert a.normal_force_n == pytest.approx(b.normal_force_n, rel=1e-12)
        assert a.sensed_force_n == pytest.approx(b.sensed_force_n, rel=1e-12)
    ep_c, ep_r = load_episode(tmp_path / "compiled.h5"), load_episode(tmp_path / "numpy.h5")
    assert ep_c.t_s.shape[0] == ep_r.t_s.shape[0] > 300
    assert ep_r.tactile_counts.sum() > 0 and np.isfinite(ep_r.contact_point_palm).any()
    # The truth fields hold contacts on both paths, not NaN against NaN.
    loaded = ep_r.truth_force_n > 0
    assert ep_c.has_truth_contacts and ep_r.has_truth_contacts and loaded.sum() > 300
    np.testing.assert_array_equal(ep_c.truth_force_n > 0, loaded)
    assert np.isfinite(ep_c.truth_normal_world[loaded]).all()
    assert np.isnan(ep_c.truth_point_world[~loaded]).all()
    for spec in STEP_FIELDS:
        a, b = getattr(ep_c, spec.name), getattr(ep_r, spec.name)
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-15, err_msg=spec.name)


def test_unsound_state_agrees_with_the_numpy_reference() -> None:
    """Both divergence checks give the same code on sound, non-finite, huge and warned states."""
    from dexskill.sim.divergence import FATAL_WARNINGS, unsound_state_numpy

    rng = np.random.default_rng(7)
    n_warnings = FATAL_WARNINGS.size
    seen = set()
    for trial in range(400):
        qpos, qvel = rng.normal(size=23), rng.normal(size=22)
        warnings = np.zeros(n_warnings, dtype=np.int32)
        kind = trial % 5
        if kind == 1:
            qpos[rng.integers(23)] = rng.choice([np.nan, np.inf, -np.inf, 2 * kernels.MAX_STATE_VALUE])
        elif kind == 2:
            qvel[rng.integers(22)] = rng.choice([np.nan, -np.inf, -2 * kernels.MAX_STATE_VALUE])
        elif kind == 3:
            warnings[rng.integers(n_warnings)] = rng.integers(1, 5)
        elif kind == 4:
            qvel[0] = kernels.MAX_STATE_VALUE  # the bound itself is sound
        compiled = kernels.unsound_state(qpos, qvel, warnings, FATAL_WARNINGS)
        assert compiled == unsound_state_numpy(qpos, qvel, warnings), trial
        seen.add(compiled)
    fatal = {kernels.STATE_WARNING + int(w) for w in np.flatnonzero(FATAL_WARNINGS)}
    assert {kernels.STATE_SOUND, kernels.STATE_BAD_QPOS, kernels.STATE_BAD_QVEL} <= seen
    assert seen & fatal  # some fatal warnings drawn; the harmless ones read as sound


def test_the_kernels_record_row_layout_is_the_schemas() -> None:
    """record_row writes every schema field, at the offsets the schema packs it (derived at import)."""
    from dexskill.sim.fast_path import record_offsets
    from dexskill.sim.step_schema import PACKED_FIELDS

    offsets, counts_start = record_offsets()
    assert set(kernels.RECORD_FLOAT_FIELDS) | {"tactile_counts"} == {spec.name for spec in STEP_FIELDS}
    for name, start in zip(kernels.RECORD_FLOAT_FIELDS, offsets, strict=True):
        assert PACKED_FIELDS[name].start == start
    assert PACKED_FIELDS["tactile_counts"].start == counts_start
