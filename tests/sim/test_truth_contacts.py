"""The pads' true contacts in a world's recording, and the episode's object, against independent paths.

The truth fields are checked against the object's surface (ray casts of
`ObjectGeometry`) and against MuJoCo's contact list (`World.object_contacts`);
the compiled and numpy paths are held equal in tests/sim/test_kernels.py.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import h5py
import mujoco
import numpy as np
import pytest

from dexskill.control import TRIPOD_PRESHAPE, ForceGrasp, GraspConfig
from dexskill.core.errors import ConfigError, StoreError
from dexskill.hands import Finger, human_hand
from dexskill.hands.human import UserProfile
from dexskill.hands.human_mjcf import GLOVE_CHAIN
from dexskill.sim import Episode, Recorder, World, WorldConfig, load_episode, load_object, object_from_dict
from dexskill.sim.ground_truth import ObjectContact, PadContact
from dexskill.sim.object_geometry import ObjectGeometry
from dexskill.sim.objects import ObjectSpec, Shape, object_toml
from dexskill.sim.random_objects import random_objects
from dexskill.sim.recording_file import SCHEMA_ATTR
from dexskill.sim.step_schema import FIELD_NAMES, TRUTH_FIELDS
from tests.cli.runner import run
from tests.sim.test_recorder import random_step

SHAPES = {
    "cylinder": {"name": "cyl", "shape": "cylinder", "radius": 0.03, "height": 0.1, "mass": 0.1},
    "box": {"name": "blk", "shape": "box", "size": [0.05, 0.05, 0.09], "mass": 0.1, "friction": 0.8},
}
LOADED_N = 0.3
"""Pads carrying less than this [N] are left out of the geometric checks (a glancing touch)."""


@dataclass(frozen=True)
class GraspRecording:
    """A tripod grasp closed, released and held, recorded; and the world's own view of its last steps."""

    spec: ObjectSpec
    episode: Episode
    t_s: list[float]
    pad_contacts: list[tuple[PadContact, ...]]
    object_contacts: list[list[ObjectContact]]


@pytest.fixture(scope="module", params=sorted(SHAPES))
def grasp(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> GraspRecording:
    spec = object_from_dict(SHAPES[request.param])
    world = World(spec, q_initial=TRIPOD_PRESHAPE, rng=np.random.default_rng(0))
    world.command_joints(TRIPOD_PRESHAPE)
    path = tmp_path_factory.mktemp("truth") / f"{request.param}.h5"
    seen: tuple[list[float], list[tuple[PadContact, ...]], list[list[ObjectContact]]] = ([], [], [])
    with Recorder(path, mode="w") as recorder:
        recorder.begin_episode("grasp", attrs=world.episode_attrs())
        world.attach_recorder(recorder)
        ForceGrasp(world, GraspConfig(timeout_s=1.0)).close()
        world.release_object()
        for _ in range(120):
            world.step()
            seen[0].append(world.time_s)
            seen[1].append(world.pad_contacts())
            seen[2].append(world.object_contacts())
        world.attach_recorder(None)
        recorder.end_episode()
    return GraspRecording(spec, load_episode(path), *seen)


def _pose(episode: Episode, i: int) -> tuple[np.ndarray, np.ndarray]:
    """The object's rotation (3, 3) and position (3,) in the world at step ``i``."""
    R = np.empty(9)
    mujoco.mju_quat2Mat(R, episode.object_quat[i])
    return R.reshape(3, 3), episode.object_pos[i]


def _surface_normal_and_depth(
    geometry: ObjectGeometry, R: np.ndarray, t: np.ndarray, point_w: np.ndarray, into_w: np.ndarray
) -> tuple[np.ndarray, float]:
    """The solid's outward surface normal (world) near ``point_w``, and how far along ``into_w`` it lies.

    Four rays along ``into_w``, from 5 mm before the point and 0.3 mm beside it either way in
    two directions, hit the surface; the cross product of the two chords is the surface's
    normal there, whichever way the rays came in. The depth is the central ray's entry less
    the 5 mm: the point's distance behind the surface along ``into_w`` [m].
    """
    d = R.T @ into_w
    u = np.cross(d, [1.0, 0.0, 0.0] if abs(d[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(d, u)
    p = R.T @ (point_w - t) - 0.005 * d
    origins = p + 0.0003 * np.array([u, -u, v, -v, np.zeros(3)])
    hits = origins + geometry.ray_distance(origins, np.tile(d, (5, 1)))[:, None] * d
    n = np.cross(hits[0] - hits[1], hits[2] - hits[3])
    n *= -np.sign(n @ d) / np.linalg.norm(n)
    return R @ n, float(np.linalg.norm(hits[4] - p)) - 0.005


def _angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip(a @ b / np.linalg.norm(a) / np.linalg.norm(b), -1.0, 1.0))))


def test_true_normals_are_unit_and_the_object_surfaces_inward_normal(grasp: GraspRecording) -> None:
    """Every loaded pad's normal is unit, points into the object and is its surface's, within 1 degree."""
    ep = grasp.episode
    geometry = ObjectGeometry.from_spec(grasp.spec)
    steps, pads = np.nonzero(ep.truth_force_n > LOADED_N)
    assert len(set(pads.tolist())) >= 3 and steps.size > 300  # thumb, index, middle, over the run
    worst_deg, depths = 0.0, []
    for i, p in zip(steps, pads, strict=True):
        normal = ep.truth_normal_world[i, p]
        assert np.linalg.norm(normal) == pytest.approx(1.0, abs=1e-12)
        R, t = _pose(ep, i)
        outward, depth = _surface_normal_and_depth(geometry, R, t, ep.truth_point_world[i, p], normal)
        worst_deg = max(worst_deg, _angle_deg(normal, -outward))
        depths.append(depth)
    assert worst_deg < 1.0  # measured: 0.04 degrees on the cylinder, 0.06 on the box
    # The point is where pad and object meet: within the contacts' penetration of the surface.
    assert np.max(np.abs(depths)) < 0.0005  # measured: under 0.08 mm


def test_unloaded_pads_read_nan_and_zero(grasp: GraspRecording) -> None:
    ep = grasp.episode
    assert ep.has_truth_contacts and np.all(ep.truth_force_n >= 0.0)
    empty = ep.truth_force_n == 0.0
    assert empty.any()  # the ring finger stays folded away
    assert np.isnan(ep.truth_point_world[empty]).all() and np.isnan(ep.truth_normal_world[empty]).all()
    assert (
        np.isfinite(ep.truth_point_world[~empty]).all() and np.isfinite(ep.truth_normal_world[~empty]).all()
    )


def test_true_forces_are_the_worlds_pad_contacts_and_mujocos_contact_list(grasp: GraspRecording) -> None:
    """The recorded rows are World.pad_contacts at the same step, and sum MuJoCo's contacts per pad."""
    ep = grasp.episode
    tail = ep.n_steps - len(grasp.t_s)
    assert ep.t_s[tail:].tolist() == grasp.t_s
    for k, (pads, contacts) in enumerate(zip(grasp.pad_contacts, grasp.object_contacts, strict=True)):
        i = tail + k
        for p, pad in enumerate(pads):
            assert ep.truth_force_n[i, p] == pad.normal_force_n
            if pad.point_world is None:
                assert np.isnan(ep.truth_point_world[i, p]).all()
            else:
                np.testing.assert_array_equal(ep.truth_point_world[i, p], pad.point_world)
            on_pad = [c for c in contacts if c.pad == p and c.normal_force_n > 0]
            total = sum(c.normal_force_n for c in on_pad)
            assert ep.truth_force_n[i, p] == pytest.approx(total, rel=1e-9, abs=1e-12)
            if total > LOADED_N:
                weighted = sum((c.normal_force_n * c.normal for c in on_pad), np.zeros(3))
                assert _angle_deg(ep.truth_normal_world[i, p], weighted) < 0.01


def test_a_human_hands_true_contacts_are_mujocos(tmp_path: Path) -> None:
    """The operator's own hand (12 mm WTS-FT tips too): the rows sum and point as MuJoCo's contacts."""
    hand = human_hand(UserProfile("u", hand_length_m=0.17))
    world = World(load_object("bottle"), config=WorldConfig(control_period_s=0.01, hand=hand))
    assert world.episode_attrs()["hand"] == "human" and "hand_json" in world.episode_attrs()
    world.hold_object(True)
    q = np.zeros(16)
    for f in Finger:  # each finger closed on the bottle as the glove's tripod aims it
        q[4 * f.value + 1 : 4 * f.value + 4] = hand.grasp_theta_rad[
            ["index", "others", "thumb"].index(GLOVE_CHAIN[f].value)
        ]
    world.command_joints(q)
    checked = 0
    with Recorder(tmp_path / "human.h5") as recorder:
        recorder.begin_episode("human", attrs=world.episode_attrs())
        world.attach_recorder(recorder)
        for _ in range(60):
            world.step()
            contacts = world.object_contacts()
            row = world.step_record()
            for p in range(4):
                on_pad = [c for c in contacts if c.pad == p and c.normal_force_n > 0]
                total = sum(c.normal_force_n for c in on_pad)
                assert row.truth_force_n[p] == pytest.approx(total, rel=1e-9, abs=1e-12)
                if total > LOADED_N:
                    weighted = sum((c.normal_force_n * c.normal for c in on_pad), np.zeros(3))
                    assert _angle_deg(row.truth_normal_world[p], weighted) < 0.01
                    checked += 1
    assert checked > 60
    ep = load_episode(tmp_path / "human.h5")
    assert ep.has_truth_contacts and ep.attrs["hand"] == "human"
    np.testing.assert_array_equal(ep.truth_force_n[-1], row.truth_force_n)


def test_a_hand_alone_records_no_contacts_and_names_only_the_hand(tmp_path: Path) -> None:
    world = World(config=WorldConfig(compiled=False))
    assert world.episode_attrs() == {"hand": "allegro"}  # the Allegro, WorldConfig's default hand
    with Recorder(tmp_path / "hand.h5") as recorder:
        recorder.begin_episode("hand", attrs=world.episode_attrs())
        world.attach_recorder(recorder)
        world.step(5)
    ep = load_episode(tmp_path / "hand.h5")
    assert ep.has_truth_contacts and np.array_equal(ep.truth_force_n, np.zeros((5, 4)))
    assert np.isnan(ep.truth_point_world).all() and np.isnan(ep.truth_normal_world).all()
    assert ep.object_spec() is None


@pytest.mark.slow
def test_sim_grasp_records_the_true_contacts_and_the_object(tmp_path: Path) -> None:
    """`dexskill sim grasp --record`: true contacts that meet the object, and the object to rebuild."""
    h5 = tmp_path / "run.h5"
    result = run("sim", "grasp", "--object", "flat-jar", "--hold", "0.3", "--json", "--record", str(h5))
    assert result.returncode in (0, 1), result.stderr
    assert json.loads(result.stdout)["object"] == "flat-jar"
    ep = load_episode(h5)
    shipped = load_object("flat-jar")
    assert ep.attrs["hand"] == "allegro" and ep.attrs["mu"] == shipped.friction
    spec = ep.object_spec()
    assert spec is not None and object_toml(spec) == object_toml(shipped)
    assert ep.has_truth_contacts
    steps, pads = np.nonzero(ep.truth_force_n > LOADED_N)
    assert steps.size > 300
    normals = ep.truth_normal_world[steps, pads]
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-12)
    # Each normal enters the solid where the point lies (within the penetration): it points inwards.
    geometry = ObjectGeometry.from_spec(spec)
    for i, p, normal in zip(steps[::20], pads[::20], normals[::20], strict=True):
        R, t = _pose(ep, i)
        start = R.T @ (ep.truth_point_world[i, p] - t) - 0.005 * (R.T @ normal)
        entry = geometry.ray_distance(start[None], (R.T @ normal)[None])[0]
        assert entry == pytest.approx(0.005, abs=0.002)


def _record_attrs(path: Path, name: str, attrs: dict[str, str | float | int | bool]) -> Episode:
    with Recorder(path) as recorder:
        recorder.begin_episode(name, attrs=attrs)
        recorder.append(random_step(np.random.default_rng(1), 0.0))
    return load_episode(path, name)


def test_object_spec_round_trips_a_shipped_object_and_random_ones(tmp_path: Path) -> None:
    family = random_objects(12, 3, mesh_dir=tmp_path / "meshes")
    picked = [load_object("bottle"), *{spec.shape: spec for spec in family}.values()]
    assert Shape.MESH in {spec.shape for spec in picked} and len(picked) >= 5
    for k, spec in enumerate(picked):
        attrs = World(spec).episode_attrs()
        assert attrs["object"] == spec.name and attrs["mu"] == spec.friction
        episode = _record_attrs(tmp_path / "objects.h5", f"ep{k}", attrs)
        rebuilt = episode.object_spec()
        assert rebuilt is not None and f"episode 'ep{k}'" in rebuilt.where
        assert object_toml(rebuilt) == object_toml(spec), spec.name
        original, again = ObjectGeometry.from_spec(spec), ObjectGeometry.from_spec(rebuilt)
        np.testing.assert_array_equal(again.extents_m, original.extents_m)
        assert again.volume_m3 == original.volume_m3 and rebuilt.mass_kg == spec.mass_kg


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("shape = = 1", "malformed TOML"),
        ('name = "x"\nshape = "sphere"\nradius = 0.03\nmass = -0.1\n', "mass"),
        ('name = "x"\nshape = "torus"\nmass = 0.1\n', "shape"),
    ],
)
def test_a_damaged_object_toml_names_the_episode(tmp_path: Path, text: str, message: str) -> None:
    episode = _record_attrs(tmp_path / "bad.h5", "grasp-x", {"object_toml": text})
    with pytest.raises(ConfigError, match=rf"episode 'grasp-x': attribute object_toml: .*{message}"):
        episode.object_spec()


def _as_schema_1(path: Path) -> None:
    """Turn a recording into what recording/1 wrote: no truth datasets, the old mark."""
    with h5py.File(path, "a") as f:
        f.attrs[SCHEMA_ATTR] = "recording/1"
        for group in f.values():
            for name in TRUTH_FIELDS:
                del group[name]


def test_a_schema_1_recording_loads_without_truth_and_takes_new_episodes(tmp_path: Path) -> None:
    path = tmp_path / "old.h5"
    steps = [random_step(np.random.default_rng(5), 0.003 * k) for k in range(7)]
    with Recorder(path) as recorder:
        recorder.begin_episode("old", attrs={"object": "bottle"})
        for step in steps:
            recorder.append(step)
    _as_schema_1(path)
    old = load_episode(path)
    assert not old.has_truth_contacts and old.object_spec() is None
    for name in TRUTH_FIELDS:
        assert (
            getattr(old, name).shape == (7, *getattr(steps[0], name).shape)
            and np.isnan(getattr(old, name)).all()
        )
    for name in set(FIELD_NAMES) - set(TRUTH_FIELDS):
        np.testing.assert_array_equal(getattr(old, name), [getattr(s, name) for s in steps], err_msg=name)
    assert np.isnan(old.step(3).truth_force_n).all()  # replay still builds its StepRecord
    with Recorder(path) as recorder:  # mode "a": a new episode, with every field
        recorder.begin_episode("new")
        recorder.append(steps[0])
    new = load_episode(path, "new")
    assert new.has_truth_contacts and new.truth_force_n[0].tolist() == steps[0].truth_force_n.tolist()
    assert not load_episode(path, "old").has_truth_contacts
    with h5py.File(path, "r") as f:
        assert f.attrs[SCHEMA_ATTR] == "recording/1"


def test_a_schema_2_episode_without_a_truth_dataset_is_damaged(tmp_path: Path) -> None:
    path = tmp_path / "run.h5"
    with Recorder(path) as recorder:
        recorder.begin_episode("ep")
        recorder.append(random_step(np.random.default_rng(6), 0.0))
    with h5py.File(path, "a") as f:
        del f["ep/truth_normal_world"]
    with pytest.raises(StoreError, match=r"episode 'ep' in .* has no dataset 'truth_normal_world'"):
        load_episode(path)
