"""The random object family: its ranges, its determinism, and its TOML files as a user loads them."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from dexskill.core.errors import ConfigError
from dexskill.sim import World, load_object
from dexskill.sim.object_geometry import ObjectGeometry
from dexskill.sim.objects import Shape
from dexskill.sim.random_objects import SHAPES, object_toml, random_object, random_objects

FAMILY = random_objects(60, 0)


def test_sixty_objects_cover_every_shape_within_the_ranges() -> None:
    assert {spec.shape for spec in FAMILY} == set(SHAPES)
    for spec in FAMILY:
        geometry = ObjectGeometry.from_spec(spec)
        # A mesh's hull points lie at 85-100 % of the drawn width; every other shape spans it.
        low = 0.045 * (0.85 if spec.shape is Shape.MESH else 1.0)
        assert low - 1e-9 <= geometry.max_width_m <= 0.075 + 1e-9, spec.name
        assert 0.05 <= spec.mass_kg <= 0.3 and 0.5 <= spec.friction <= 1.2
        assert np.linalg.norm(spec.com_offset) <= 0.010 + 1e-12
        assert np.all(np.abs(spec.com_offset) <= 0.5 * geometry.extents_m), spec.name


def test_object_i_depends_on_the_seed_and_its_index_only() -> None:
    again = random_objects(5, 0)
    assert [object_toml(s) for s in again] == [object_toml(s) for s in FAMILY[:5]]
    other = random_objects(5, 1)
    assert [object_toml(s) for s in other] != [object_toml(s) for s in again]


def test_every_family_member_builds_a_world_that_steps() -> None:
    for spec in FAMILY[::6]:
        world = World(spec)
        world.step(5)
        assert np.all(np.isfinite(world.object_pose()[0]))


def test_written_files_load_back_as_the_same_solids(tmp_path: Path) -> None:
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "dexskill",
            "sim",
            "random-objects",
            "--n",
            "8",
            "--seed",
            "3",
            "--out",
            str(tmp_path),
        ],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    files = sorted(tmp_path.glob("*.toml"))
    assert len(files) == 8
    for spec, path in zip(
        random_objects(8, 3), sorted(files, key=lambda p: int(p.stem.rsplit("-", 1)[1])), strict=True
    ):
        loaded = load_object(path)
        assert loaded.shape is spec.shape and loaded.mass_kg == spec.mass_kg
        a, b = ObjectGeometry.from_spec(loaded), ObjectGeometry.from_spec(spec)
        assert a.volume_m3 == pytest.approx(b.volume_m3, rel=1e-12)
        np.testing.assert_allclose(a.extents_m, b.extents_m, rtol=1e-12)


def test_a_shape_outside_the_family_is_refused() -> None:
    with pytest.raises(ConfigError, match="not in the family"):
        random_object(np.random.default_rng(0), shape=Shape.SPHERE)


def test_bad_count_is_one_line_naming_it() -> None:
    with pytest.raises(ConfigError, match="count"):
        random_objects(0, 0)
