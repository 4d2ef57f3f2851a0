"""Extraction from world recordings: a recorded Allegro grasp, and recordings it must refuse."""

from __future__ import annotations

import pathlib

import h5py
import numpy as np
import pytest

from dexskill.core.errors import StoreError
from dexskill.sim import load_object
from dexskill.skills.extract import extract
from dexskill.skills.model import ContactState
from tests.cli.runner import run


@pytest.fixture(scope="module")
def grasp_recording(tmp_path_factory: pytest.TempPathFactory) -> pathlib.Path:
    h5 = tmp_path_factory.mktemp("grasp") / "grasp.h5"
    result = run("sim", "grasp", "--object", "bottle", "--hold", "1.0", "--json", "--record", str(h5))
    assert result.returncode == 0, result.stderr
    return h5


def test_a_recorded_grasp_gives_a_held_tripod(grasp_recording: pathlib.Path) -> None:
    skill = extract(grasp_recording, name="grasp")
    assert skill.provenance["object"] == "bottle"
    assert skill.provenance["hand"] == "allegro"
    last = skill.phases[-1]
    fingers = {skill.contacts[pc.index].finger: pc.state for pc in last.contacts}
    assert {"index", "middle", "thumb"} <= set(fingers)
    assert all(state is ContactState.FIXED for state in fingers.values())
    # Every contact of every phase has its geometry, and the normals are unit.
    for i, t in enumerate(skill.t_s):
        for pc in skill.phase_at(float(t)).contacts:
            assert np.all(np.isfinite(skill.points_obj[i, pc.index]))
            assert np.linalg.norm(skill.normals_obj[i, pc.index]) == pytest.approx(1.0, abs=1e-9)
    # Held still, the only external wrench is the bottle's weight.
    spec = load_object("bottle")
    held = skill.t_s > last.t0_s + 0.2
    weight = np.linalg.norm(skill.wrench_obj[held, :3], axis=1)
    assert np.allclose(weight, spec.mass_kg * 9.81, rtol=0.02)
    solved = held & np.isfinite(skill.total_normal_n)
    assert solved.sum() > 0.9 * held.sum()
    for i in np.flatnonzero(solved)[::10]:
        c = skill.c[i][skill.active[i]].reshape(-1)
        assert np.max(np.abs(skill.wrench_matrix(i) @ c + skill.wrench_obj[i])) < 1e-6


def test_the_bottle_is_touched_on_its_surface(grasp_recording: pathlib.Path) -> None:
    skill = extract(grasp_recording)
    spec = load_object("bottle")
    assert spec.shape.value in ("cylinder", "revolution")
    # The bottle's axis is its z: a touching point lies at most its largest radius from it.
    points = skill.points_obj[skill.active]
    radius = np.linalg.norm(points[:, :2], axis=1)
    assert np.all(radius < 0.05)
    assert np.all(radius > 0.01)


def test_recordings_without_what_extraction_needs_are_refused(
    grasp_recording: pathlib.Path, tmp_path: pathlib.Path
) -> None:
    damaged = tmp_path / "no_object.h5"
    damaged.write_bytes(grasp_recording.read_bytes())
    with h5py.File(damaged, "a") as file:
        for group in file.values():
            if isinstance(group, h5py.Group) and "object_toml" in group.attrs:
                del group.attrs["object_toml"]
    with pytest.raises(StoreError, match="object description"):
        extract(damaged)
    free = tmp_path / "free.h5"
    user = tmp_path / "dan.toml"
    user.write_text('name = "dan"\nhand_length_m = 0.19\n')
    result = run(
        "acquire", "--user", str(user), "--source", "emulator", "--task", "free-motion", "--record", str(free)
    )
    assert result.returncode == 0, result.stderr
    with pytest.raises(StoreError, match="no object pose"):
        extract(free)
    missing = tmp_path / "missing.h5"
    with pytest.raises(StoreError):
        extract(missing)
