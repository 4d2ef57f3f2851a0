"""Fuzz the object loader, a mesh file beside it, and the MuJoCo world built from what it accepts."""

from __future__ import annotations

import itertools
import tomllib
from importlib import resources
from pathlib import Path

import pytest
from hypothesis import strategies as st

from dexskill.sim import World, load_object, shipped_objects
from tests.fuzz.harness import fuzz
from tests.fuzz.mutations import encoded, mutated_tree, toml_document

pytestmark = pytest.mark.fuzz

_FOLDER = resources.files("dexskill.data") / "objects"
SHIPPED = {
    name: tomllib.loads((_FOLDER / f"{name}.toml").read_text(encoding="utf-8")) for name in shipped_objects()
}
MESH_OBJECT = {"name": "cube-mesh", "shape": "mesh", "file": "part.stl", "mass": 0.1, "friction": 1.0}
PRIMITIVES = {
    "cylinder": {"name": "can", "shape": "cylinder", "radius": 0.03, "height": 0.1, "mass": 0.2},
    "box": {"name": "brick", "shape": "box", "size": [0.05, 0.04, 0.1], "mass": 0.2},
    "sphere": {"name": "ball", "shape": "sphere", "radius": 0.03, "mass": 0.1},
    "ellipsoid": {"name": "egg", "shape": "ellipsoid", "size": [0.05, 0.04, 0.07], "mass": 0.1},
}
BASES = {**SHIPPED, **PRIMITIVES, "mesh": MESH_OBJECT}
VOCABULARY = (
    "name",
    "shape",
    "mass",
    "friction",
    "com_offset",
    "radius",
    "height",
    "sides",
    "size",
    "profile",
    "file",
)


def cube_stl(edge_m: float = 0.04) -> str:
    """An ASCII STL of a cube (12 outward-wound triangles)."""
    h = edge_m / 2
    corners = list(itertools.product((-h, h), repeat=3))
    faces = []
    for axis in range(3):
        for sign in (-h, h):
            quad = [c for c in corners if c[axis] == sign]
            a, b, d, c = quad  # product order: the two free axes count in binary
            faces += [(a, b, c), (a, c, d)] if (sign > 0) == (axis == 1) else [(a, c, b), (a, d, c)]
    lines = ["solid cube"]
    for tri in faces:
        lines += [
            "facet normal 0 0 0",
            "outer loop",
            *(f"vertex {x} {y} {z}" for x, y, z in tri),
            "endloop",
            "endfacet",
        ]
    return "\n".join([*lines, "endsolid cube"]) + "\n"


def object_files() -> st.SearchStrategy[tuple[bytes, bytes]]:
    """(object TOML, mesh file) bytes: a valid object mutated, and a cube STL, sometimes mutated."""
    trees = st.sampled_from(sorted(BASES)).flatmap(lambda name: mutated_tree(BASES[name], VOCABULARY))
    tomls = trees.flatmap(lambda tree: encoded(toml_document(tree)))
    meshes = st.one_of(st.just(cube_stl().encode()), encoded(cube_stl()), encoded(cube_stl(1e-4)))
    return st.tuples(tomls, meshes)


def describe(case: tuple[bytes, bytes]) -> str:
    toml, mesh = case
    return repr(toml) if mesh == cube_stl().encode() else f"{toml!r} with part.stl = {mesh!r}"


def test_object_loader_and_world_end_in_a_result_or_one_error_line(tmp_path: Path) -> None:
    path = tmp_path / "object.toml"
    # The first world of a fresh checkout compiles the numba kernels (seconds, more on a
    # loaded machine): done here, outside the per-input timer, so it cannot count as a hang.
    # A mesh object compiles its own (5 s of CPU, 32 s of wall time at load 8 on 2 cores,
    # which counted the valid cube as a hang).
    World(load_object("bottle")).step(5)
    (tmp_path / "part.stl").write_text(cube_stl())
    path.write_text(toml_document(MESH_OBJECT))
    World(load_object(path)).step(5)

    def build(case: tuple[bytes, bytes]) -> None:
        toml, mesh = case
        path.write_bytes(toml)
        (tmp_path / "part.stl").write_bytes(mesh)
        world = World(load_object(path))
        world.step(5)

    fuzz("object + world", object_files(), build, describe=describe)
