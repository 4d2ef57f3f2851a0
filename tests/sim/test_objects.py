"""The object library: TOML loading, MuJoCo geometry, mass properties and ray casts.

Ray casts and mass properties are checked against MuJoCo itself (``mj_ray`` and
the compiler's own geom inertia), an independent path to the same solid.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import pytest
import trimesh

from dexskill.core.errors import ConfigError
from dexskill.sim.object_geometry import RING_SIDES, ObjectGeometry
from dexskill.sim.objects import ObjectSpec, Shape, load_object, object_from_dict, shipped_objects

CURVY_PROFILE = [[-0.05, 0.03], [-0.02, 0.036], [0.0, 0.026], [0.03, 0.034], [0.05, 0.02]]
PRIMITIVES: dict[str, dict[str, Any]] = {
    "cylinder": {"shape": "cylinder", "radius": 0.03, "height": 0.11},
    "box": {"shape": "box", "size": [0.05, 0.06, 0.10]},
    "prism": {"shape": "prism", "radius": 0.035, "height": 0.10, "sides": 6},
    "prism-odd": {"shape": "prism", "radius": 0.035, "height": 0.10, "sides": 5},
    "sphere": {"shape": "sphere", "radius": 0.035},
    "ellipsoid": {"shape": "ellipsoid", "size": [0.05, 0.07, 0.12]},
    "revolution": {"shape": "revolution", "profile": CURVY_PROFILE},
}
MESHES = ("icosphere", "box-mesh")


def _write_mesh(folder: Path, kind: str) -> Path:
    if kind == "icosphere":
        mesh = trimesh.creation.icosphere(subdivisions=2, radius=0.03)
    else:  # an off-centre box: loading must move its bounding-box centre to the origin
        mesh = trimesh.creation.box(extents=[0.04, 0.05, 0.09])
        mesh.apply_translation([0.01, -0.02, 0.03])
    path = folder / f"{kind}.stl"
    mesh.export(path)
    return path


def _spec(name: str, folder: Path, *, mass: float = 0.15) -> ObjectSpec:
    if name in MESHES:
        _write_mesh(folder, name)
        table: dict[str, Any] = {"shape": "mesh", "file": f"{name}.stl"}
    else:
        table = dict(PRIMITIVES[name])
    return object_from_dict({"name": name, "mass": mass, **table}, base_dir=folder)


def _compile(
    geom: ObjectGeometry, *, inertial: bool = True, **attrs: str
) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """A free body carrying the object, in an otherwise empty world."""
    xml = f"""
    <mujoco>
      <asset>{geom.mjcf_assets("obj")}</asset>
      <worldbody>
        <body name="obj">
          <freejoint/>
          {geom.mjcf_inertial() if inertial else ""}
          {geom.mjcf_geoms("obj", **attrs)}
        </body>
      </worldbody>
    </mujoco>"""
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return model, data


def _mj_ray(model: mujoco.MjModel, data: mujoco.MjData, points: np.ndarray, dirs: np.ndarray) -> np.ndarray:
    geomid = np.zeros(1, np.int32)
    out = np.array(
        [mujoco.mj_ray(model, data, p, v, None, 1, -1, geomid) for p, v in zip(points, dirs, strict=True)]
    )
    return np.where(out < 0, np.inf, out)


def _random_rays(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Origins on a sphere of radius 0.2 m, aimed at random points near the origin."""
    origins = rng.normal(size=(n, 3))
    origins *= 0.2 / np.linalg.norm(origins, axis=1, keepdims=True)
    dirs = rng.uniform(-0.05, 0.05, size=(n, 3)) - origins
    return origins, dirs / np.linalg.norm(dirs, axis=1, keepdims=True)


# --- shipped objects --------------------------------------------------------------------------


def test_shipped_names() -> None:
    assert shipped_objects() == ["bottle", "curvy-bottle", "flat-jar"]


@pytest.mark.parametrize("name", shipped_objects())
def test_shipped_object_compiles_with_its_mass_and_inertia(name: str) -> None:
    spec = load_object(name)
    assert spec.name == name
    geom = ObjectGeometry.from_spec(spec)
    model, _ = _compile(geom)
    body = model.body("obj").id
    assert model.body_mass[body] == pytest.approx(spec.mass_kg, rel=1e-12)
    np.testing.assert_allclose(
        np.sort(model.body_inertia[body]), np.linalg.eigvalsh(geom.inertia_com), rtol=1e-6
    )
    np.testing.assert_allclose(model.body_ipos[body], spec.com_offset, atol=1e-12)
    assert model.ngeom == max(1, len(geom.pieces))


@pytest.mark.parametrize("name", shipped_objects())
def test_shipped_object_fits_an_allegro_precision_grasp(name: str) -> None:
    """50-80 mm across, 0.10-0.14 m long, and a full body (no neck) for |z| <= 40 mm."""
    spec = load_object(name)
    geom = ObjectGeometry.from_spec(spec)
    assert 0.05 <= geom.max_width_m <= 0.08
    assert 0.10 <= geom.extents_m[2] <= 0.14
    assert geom.max_width_m == max(geom.extents_m[0], geom.extents_m[1])
    # Rays from 0.1 m out towards the axis, all around the middle: the body is >= 50 mm across.
    z = np.linspace(-0.04, 0.04, 9)
    angle = np.linspace(0, 2 * np.pi, 16, endpoint=False)
    zz, aa = np.meshgrid(z, angle)
    radial = np.column_stack([np.cos(aa.ravel()), np.sin(aa.ravel()), np.zeros(aa.size)])
    origins = 0.1 * radial + np.column_stack([np.zeros((zz.size, 2)), zz.ravel()])
    depth = 0.1 - geom.ray_distance(origins, -radial)
    assert np.all(depth >= 0.025)
    assert spec.friction == 1.0
    assert 0.1 <= spec.mass_kg <= 0.25
    # The stated centre of mass is the uniform solid's centroid, to the mm.
    np.testing.assert_allclose(spec.com_offset, geom.centroid_m, atol=1e-3)


# --- MuJoCo agreement ------------------------------------------------------------------------


@pytest.mark.parametrize("name", [*PRIMITIVES, *MESHES])
def test_ray_distance_agrees_with_mj_ray(name: str, tmp_path: Path) -> None:
    rng = np.random.default_rng(7)
    geom = ObjectGeometry.from_spec(_spec(name, tmp_path))
    model, data = _compile(geom)
    # A random pose, so that the object frame differs from the world frame.
    quat = rng.normal(size=4)
    data.qpos[:3] = rng.uniform(-0.1, 0.1, size=3)
    data.qpos[3:7] = quat / np.linalg.norm(quat)
    mujoco.mj_forward(model, data)
    p_world = data.xpos[1].copy()
    R_world_obj = data.xmat[1].reshape(3, 3).copy()
    origins, dirs = _random_rays(rng, 600)
    expected = _mj_ray(model, data, p_world + origins @ R_world_obj.T, dirs @ R_world_obj.T)
    got = geom.ray_distance(origins, dirs)
    hit = np.isfinite(expected)
    assert 100 < hit.sum() < 500  # both hits and misses are exercised
    np.testing.assert_array_equal(np.isfinite(got), hit)
    np.testing.assert_allclose(got[hit], expected[hit], rtol=0, atol=1e-9)


@pytest.mark.parametrize("name", ["cylinder", "box", "prism", "revolution"])
def test_axis_parallel_rays_agree_with_mj_ray(name: str, tmp_path: Path) -> None:
    """Rays parallel to faces and to the axis (zero denominators), some in the plane z = 0,
    where the test revolution has a profile point (a cap plane shared by two slices)."""
    geom = ObjectGeometry.from_spec(_spec(name, tmp_path))
    model, data = _compile(geom)
    # x and y avoid 0: MuJoCo's ray-triangle test can miss a ray through a polygon vertex or
    # along an edge exactly (the prism and the rings have a vertex on +x and +y).
    across = (-0.041, -0.027, -0.0135, 0.0065, 0.019, 0.0345)
    along_z = (-0.044, -0.02, 0.0, 0.022, 0.044)  # -0.02 and 0: shared cap planes
    origins, dirs = [], []
    for axis in range(3):
        first, second = (i for i in range(3) if i != axis)
        for a in across:
            for b in across if axis == 2 else along_z:
                for sign in (-1.0, 1.0):
                    point, direction = np.zeros(3), np.zeros(3)
                    point[[first, second, axis]] = a, b, -sign * 0.2
                    direction[axis] = sign
                    origins.append(point)
                    dirs.append(direction)
    o, v = np.array(origins), np.array(dirs)
    expected = _mj_ray(model, data, o, v)
    got = geom.ray_distance(o, v)
    hit = np.isfinite(expected)
    assert hit.sum() > 50
    np.testing.assert_array_equal(np.isfinite(got), hit)
    np.testing.assert_allclose(got[hit], expected[hit], rtol=0, atol=1e-9)


@pytest.mark.parametrize("name", [*PRIMITIVES, "icosphere"])
def test_mass_properties_agree_with_mujoco_geom_inertia(name: str, tmp_path: Path) -> None:
    """MuJoCo computes volume, centroid and inertia from the geoms themselves."""
    density = 1000.0
    geom = ObjectGeometry.from_spec(_spec(name, tmp_path))
    model, _ = _compile(geom, inertial=False, density=str(density))
    mass = density * geom.volume_m3
    assert model.body_mass[1] == pytest.approx(mass, rel=1e-6)
    np.testing.assert_allclose(model.body_ipos[1], geom.centroid_m, atol=1e-9)
    expected = np.linalg.eigvalsh(geom.inertia_com * mass / geom.spec.mass_kg)
    np.testing.assert_allclose(np.sort(model.body_inertia[1]), expected, rtol=1e-6)


# --- geometry ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("name", "volume"),
    [
        ("cylinder", np.pi * 0.03**2 * 0.11),
        ("box", 0.05 * 0.06 * 0.10),
        ("sphere", 4 / 3 * np.pi * 0.035**3),
        ("ellipsoid", 4 / 3 * np.pi * 0.025 * 0.035 * 0.06),
        ("prism", 3 * 0.035**2 * np.sin(np.pi / 3) * 0.10),
    ],
)
def test_volume_is_analytic(name: str, volume: float, tmp_path: Path) -> None:
    geom = ObjectGeometry.from_spec(_spec(name, tmp_path))
    rtol = 1e-6 if geom.pieces else 1e-12  # mesh vertices are stored in float32
    assert geom.volume_m3 == pytest.approx(volume, rel=rtol)


def test_revolution_volume_is_the_sum_of_polygonal_frusta(tmp_path: Path) -> None:
    geom = ObjectGeometry.from_spec(_spec("revolution", tmp_path))
    area = 0.5 * RING_SIDES * np.sin(2 * np.pi / RING_SIDES)  # of the unit-circumradius polygon
    profile = np.array(CURVY_PROFILE)
    z, r = profile[:, 0], profile[:, 1]
    frusta = area * np.diff(z) / 3 * (r[:-1] ** 2 + r[:-1] * r[1:] + r[1:] ** 2)
    # Radii and ring directions are rounded to 12 bits (2^-13 relative) for planar float32 faces.
    assert geom.volume_m3 == pytest.approx(frusta.sum(), rel=1e-3)
    assert len(geom.pieces) == len(profile) - 1
    assert geom.extents_m[2] == pytest.approx(z[-1] - z[0], abs=1e-8)  # float32 vertices
    assert geom.max_width_m == pytest.approx(2 * r.max(), rel=2**-12)


def test_primitive_inertia_is_analytic(tmp_path: Path) -> None:
    geom = ObjectGeometry.from_spec(_spec("cylinder", tmp_path, mass=0.2))
    r, h = 0.03, 0.11
    side = 0.2 * (3 * r**2 + h**2) / 12
    np.testing.assert_allclose(geom.inertia_com, np.diag([side, side, 0.2 * r**2 / 2]), rtol=1e-12)


def test_mesh_is_recentred_on_its_bounding_box(tmp_path: Path) -> None:
    geom = ObjectGeometry.from_spec(_spec("box-mesh", tmp_path))
    np.testing.assert_allclose(geom.extents_m, [0.04, 0.05, 0.09], atol=1e-8)
    vertices = np.vstack([p.vertices_m for p in geom.pieces])
    np.testing.assert_allclose(vertices.max(axis=0), [0.02, 0.025, 0.045], atol=1e-8)
    t = geom.ray_distance(np.array([[0.1, 0.0, 0.0]]), np.array([[-1.0, 0.0, 0.0]]))
    assert t[0] == pytest.approx(0.08, abs=1e-8)


def test_inward_wound_mesh_is_turned_outward(tmp_path: Path) -> None:
    mesh = trimesh.creation.icosphere(subdivisions=2, radius=0.03)
    expected = mesh.volume
    mesh.invert()
    mesh.export(tmp_path / "inverted.stl")
    spec = object_from_dict(
        {"name": "m", "shape": "mesh", "file": "inverted.stl", "mass": 0.1}, base_dir=tmp_path
    )
    geom = ObjectGeometry.from_spec(spec)
    assert geom.volume_m3 == pytest.approx(expected, rel=1e-6)
    assert np.all(np.linalg.eigvalsh(geom.inertia_com) > 0)


def test_odd_prism_is_centred_on_its_bounding_box(tmp_path: Path) -> None:
    geom = ObjectGeometry.from_spec(_spec("prism-odd", tmp_path))
    vertices = geom.pieces[0].vertices_m
    np.testing.assert_allclose(vertices.max(axis=0) + vertices.min(axis=0), 0.0, atol=1e-8)
    assert geom.extents_m[0] == pytest.approx(0.035 * (1 + np.cos(np.pi / 5)), rel=1e-6)


@pytest.mark.parametrize("name", ["sphere", "cylinder", "prism", "revolution"])
def test_ray_from_inside_returns_minus_the_distance_back_to_the_surface(name: str, tmp_path: Path) -> None:
    geom = ObjectGeometry.from_spec(_spec(name, tmp_path))
    origin = np.zeros((1, 3))
    outward = geom.ray_distance(np.array([[0.2, 0.0, 0.0]]), np.array([[-1.0, 0.0, 0.0]]))
    radius_x = 0.2 - outward[0]  # where the surface crosses +x
    inside = geom.ray_distance(origin, np.array([[-1.0, 0.0, 0.0]]))
    assert inside[0] == pytest.approx(-radius_x, abs=1e-12)
    assert radius_x > 0.02


def test_ray_distance_checks_shapes(tmp_path: Path) -> None:
    geom = ObjectGeometry.from_spec(_spec("box", tmp_path))
    with pytest.raises(ValueError, match=r"expected two \(n, 3\) arrays"):
        geom.ray_distance(np.zeros((4, 3)), np.zeros((3, 3)))


def test_mjcf_geoms_carry_the_extra_attributes(tmp_path: Path) -> None:
    geom = ObjectGeometry.from_spec(_spec("revolution", tmp_path))
    xml = geom.mjcf_geoms("jar", contype="2", friction="1 0.005 0.0001")
    lines = xml.splitlines()
    assert len(lines) == len(geom.pieces)
    assert all('contype="2"' in line and 'friction="1 0.005 0.0001"' in line for line in lines)
    assert 'name="jar_0"' in lines[0]
    model, _ = _compile(geom, contype="2", conaffinity="1", condim="4")
    assert set(model.geom_contype) == {2}
    assert set(model.geom_condim) == {4}
    with pytest.raises(ConfigError, match="'name' is set by the geometry"):
        geom.mjcf_geoms("jar", name="x")


def test_primitive_needs_no_assets(tmp_path: Path) -> None:
    geom = ObjectGeometry.from_spec(_spec("cylinder", tmp_path))
    assert geom.mjcf_assets("o") == ""
    assert geom.mjcf_geoms("o") == '<geom name="o_0" type="cylinder" size="0.03 0.055"/>'


def test_mjcf_inertial_scales_with_mass(tmp_path: Path) -> None:
    geom = ObjectGeometry.from_spec(_spec("box", tmp_path, mass=0.1))
    element = geom.mjcf_inertial(0.3, [0.0, 0.0, 0.01])
    assert 'pos="0.0 0.0 0.01"' in element and 'mass="0.3"' in element
    full = [float(v) for v in element.split('fullinertia="')[1].split('"')[0].split()]
    np.testing.assert_allclose(full[:3], 3 * np.diag(geom.inertia_com), rtol=1e-12)


# --- loading and errors -----------------------------------------------------------------------


def test_load_object_from_a_path_with_a_relative_mesh(tmp_path: Path) -> None:
    _write_mesh(tmp_path, "icosphere")
    toml = tmp_path / "ball.toml"
    toml.write_text('name = "ball"\nshape = "mesh"\nfile = "icosphere.stl"\nmass = 0.05\n')
    spec = load_object(toml)
    assert spec.shape is Shape.MESH
    assert spec.mesh_path == tmp_path / "icosphere.stl"
    assert spec.friction == 1.0
    np.testing.assert_array_equal(spec.com_offset, np.zeros(3))


def test_spec_fields_are_frozen() -> None:
    spec = object_from_dict({"name": "b", "shape": "box", "size": [0.1, 0.1, 0.1], "mass": 1.0})
    assert spec.size is not None
    with pytest.raises(ValueError, match="read-only"):
        spec.size[0] = 1.0


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"mass": -0.1}, r"^can\.toml: mass: must be >= 0\.001 kg, got -0\.1; allowed: 0\.001 to 10 kg$"),
        ({"friction": 0}, r"^can\.toml: friction: must be >= 0\.05, got 0; allowed: 0\.05 to 3$"),
        ({"radius": 0.0}, r"^can\.toml: radius: must be >= 0\.001 m, got 0; allowed: 0\.001 to 1 m$"),
        ({"shape": "cone"}, r"shape: unknown value 'cone'; allowed: 'cylinder', 'box', 'prism', 'sphere', "),
        (
            {"sides": 6},
            r"key 'sides' does not apply to shape 'cylinder' \(a cylinder takes: radius, height\)",
        ),
        ({"colour": "red"}, r"unknown key 'colour'"),
        ({"height": None}, r"missing key 'height'"),
        ({"name": None}, r"missing key 'name'"),
        ({"com_offset": [0.0, 0.0]}, r"com_offset: expected 3 numbers"),
    ],
)
def test_bad_object_tables(change: dict[str, Any], message: str) -> None:
    table: dict[str, Any] = {"name": "can", "shape": "cylinder", "radius": 0.03, "height": 0.1, "mass": 0.1}
    table.update(change)
    table = {k: v for k, v in table.items() if v is not None}
    with pytest.raises(ConfigError, match=message):
        object_from_dict(table, source="can.toml")


def test_unknown_shape_lists_every_shape() -> None:
    with pytest.raises(ConfigError) as info:
        object_from_dict({"name": "x", "shape": "cone", "mass": 1.0})
    assert all(f"'{shape.value}'" in str(info.value) for shape in Shape)


@pytest.mark.parametrize(
    ("table", "message"),
    [
        (
            {"shape": "prism", "radius": 0.03, "height": 0.1, "sides": 2},
            "sides: must be >= 3, got 2; allowed: an integer from 3 to 64",
        ),
        ({"shape": "prism", "radius": 0.03, "height": 0.1, "sides": 6.0}, "sides: expected an integer"),
        (
            {"shape": "box", "size": [0.1, -0.1, 0.1]},
            r"size\[1\]: must be >= 0\.001 m, got -0\.1; allowed: 0\.001 to 1 m",
        ),
        (
            {"shape": "revolution", "profile": [[0.0, 0.03]]},
            r"profile: got 1 \[z, radius\] pairs; allowed: 2 to 64 pairs",
        ),
        (
            {"shape": "revolution", "profile": [[0.0, 0.03], [0.05, 0.03], [0.05, 0.02]]},
            "profile: z must be strictly increasing; point 2 has z = 0.05 after z = 0.05",
        ),
        (
            {"shape": "revolution", "profile": [[0.0, 0.03], [0.05, 0.0]]},
            r"profile\[1\] radius: must be >= 0\.001 m, got 0; allowed: 0\.001 to 1 m",
        ),
        (
            {"shape": "revolution", "profile": [[0.0, 0.03], [1e-6, 0.03]]},
            "point 1 is 1e-06 m above point 0; allowed: steps in z of at least 0.0001 m",
        ),
        (
            {"shape": "revolution", "profile": [[0.0, 0.03, 1.0], [0.05, 0.03]]},
            r"profile\[0\]: expected 2 numbers",
        ),
    ],
)
def test_bad_shape_sizes(table: dict[str, Any], message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        object_from_dict({"name": "x", "mass": 0.1, **table})


def test_missing_mesh_file_names_the_resolved_path(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="mesh file not found") as info:
        object_from_dict({"name": "m", "shape": "mesh", "file": "part.stl", "mass": 0.1}, base_dir=tmp_path)
    assert str((tmp_path / "part.stl").resolve()) in str(info.value)


@pytest.mark.parametrize("faces", ["one-triangle", "open-box"])
def test_open_mesh_is_rejected(faces: str, tmp_path: Path) -> None:
    box = trimesh.creation.box(extents=[0.04, 0.05, 0.06])
    kept = box.faces[:1] if faces == "one-triangle" else box.faces[:-1]
    trimesh.Trimesh(vertices=box.vertices, faces=kept, process=False).export(tmp_path / "open.stl")
    with pytest.raises(ConfigError, match="not watertight"):
        object_from_dict({"name": "m", "shape": "mesh", "file": "open.stl", "mass": 0.1}, base_dir=tmp_path)


def test_flat_mesh_is_rejected(tmp_path: Path) -> None:
    """Closed (every edge shared by two triangles) but flat: its thickness is below the size bound."""
    vertices = np.array([[0, 0, 0], [0.05, 0, 0], [0, 0.05, 0], [0.05, 0.05, 0.0]])
    faces = np.array([[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]])
    trimesh.Trimesh(vertices=vertices, faces=faces, process=False).export(tmp_path / "flat.stl")
    with pytest.raises(ConfigError, match=r"the mesh is 0.05 x 0.05 x 0 m; allowed: 0.001 to 1 m"):
        object_from_dict({"name": "m", "shape": "mesh", "file": "flat.stl", "mass": 0.1}, base_dir=tmp_path)


def test_mesh_of_too_little_volume_is_rejected(tmp_path: Path) -> None:
    """A corner tetrahedron 1 mm along each axis: every extent allowed, 1/6 mm^3 of solid is not."""
    vertices = 1e-3 * np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.0]])
    faces = np.array([[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]])
    trimesh.Trimesh(vertices=vertices, faces=faces, process=False).export(tmp_path / "tiny.stl")
    with pytest.raises(
        ConfigError, match=r"encloses no volume \(1.67e-10 m\^3\); allowed: at least 1e-09 m\^3"
    ):
        object_from_dict({"name": "m", "shape": "mesh", "file": "tiny.stl", "mass": 0.1}, base_dir=tmp_path)


def test_malformed_toml(tmp_path: Path) -> None:
    path = tmp_path / "bad.toml"
    path.write_text('name = "x"\nshape = \n')
    with pytest.raises(ConfigError, match=r"bad\.toml: malformed TOML"):
        load_object(path)


def test_unknown_object_name_lists_the_shipped_ones() -> None:
    with pytest.raises(ConfigError, match="shipped: bottle, curvy-bottle, flat-jar"):
        load_object("teapot")


def test_spec_rejects_a_size_of_another_shape() -> None:
    with pytest.raises(ConfigError, match="'radius' does not apply to a box"):
        ObjectSpec(name="b", shape=Shape.BOX, mass_kg=1.0, size=np.full(3, 0.1), radius=0.1)
    with pytest.raises(ConfigError, match="a sphere needs 'radius'"):
        ObjectSpec(name="s", shape=Shape.SPHERE, mass_kg=1.0)
    with pytest.raises(ConfigError, match=r"mass: expected a number, got 'heavy'; allowed: 0\.001 to 10 kg"):
        ObjectSpec(name="s", shape=Shape.SPHERE, mass_kg="heavy", radius=0.1)  # type: ignore[arg-type]


def test_ray_distance_over_a_subset_of_pieces_composes() -> None:
    """Casting against all slices equals the minimum over casts against each slice alone."""
    geometry = ObjectGeometry.from_spec(load_object("curvy-bottle"))
    rng = np.random.default_rng(3)
    origins = rng.normal(size=(200, 3)) * 0.1
    targets = rng.normal(size=(200, 3)) * 0.02
    directions = targets - origins
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    full = geometry.ray_distance(origins, directions)
    per_piece = np.stack(
        [geometry.ray_distance(origins, directions, pieces=(i,)) for i in range(len(geometry.pieces))]
    )
    np.testing.assert_array_equal(full, per_piece.min(axis=0))
    assert np.isfinite(full).sum() > 50
    pair = geometry.ray_distance(origins, directions, pieces=(0, 1))
    np.testing.assert_array_equal(pair, per_piece[:2].min(axis=0))
    with pytest.raises(ValueError, match="pieces"):
        geometry.ray_distance(origins, directions, pieces=(len(geometry.pieces),))
