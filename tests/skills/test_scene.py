"""The scene's object: which skills fit it, what the recogniser does with it, where a stored skill has it."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from dexskill.core.errors import ConfigError
from dexskill.sim import load_object
from dexskill.sim.objects import ObjectSpec, Shape, object_toml
from dexskill.skills.recognise import Recogniser
from dexskill.skills.scene import fits_scene, skill_objects, stored_object
from dexskill.skills.scripts.rotate import roller
from dexskill.skills.store import SkillStore
from tests.skills.motion_streams import keyframes, perform, trained
from tests.skills.sample import sample_arrays, sample_meta

BOTTLE = load_object("bottle")
ROLLER = roller()
FRAMES = keyframes(100)
MODEL = trained(FRAMES, seed=0)


def _box(x: float, y: float, z: float) -> ObjectSpec:
    return ObjectSpec(name="box", shape=Shape.BOX, mass_kg=0.1, size=np.array([x, y, z]))


def test_an_object_fits_its_own_skills_within_the_tolerance_and_not_beyond():
    assert fits_scene(BOTTLE, BOTTLE)
    for scale, fits in ((0.8, True), (1.2, True), (1.25, True), (0.7, False), (1.35, False)):
        bigger = dataclasses.replace(BOTTLE, profile=BOTTLE.profile * scale)
        assert fits_scene(BOTTLE, bigger) is fits, scale
    assert not fits_scene(BOTTLE, ROLLER)  # as wide, but 130 against 90 mm long
    assert fits_scene(_box(0.04, 0.06, 0.1), _box(0.1, 0.04, 0.06))  # the same box, turned
    assert fits_scene(None, ROLLER) and fits_scene(BOTTLE, None)
    with pytest.raises(ConfigError, match="tolerance"):
        fits_scene(BOTTLE, ROLLER, tolerance=0.0)


def _run(recogniser: Recogniser, t: np.ndarray, x: np.ndarray) -> list:
    recogniser.reset()
    return [recogniser.update(float(ti), xi) for ti, xi in zip(t, x, strict=True)]


def test_only_the_skills_that_fit_the_scene_are_candidates():
    """Two skills with one motion: the scene's object alone decides between them."""
    t, x = perform(FRAMES, np.random.default_rng(4))
    recogniser = Recogniser(
        {"lift-bottle": MODEL, "turn-roller": MODEL}, objects={"lift-bottle": BOTTLE, "turn-roller": ROLLER}
    )
    without = _run(recogniser, t, x)[-1]
    assert without.posterior[0] == pytest.approx(without.posterior[1], rel=1e-9)  # the glove alone
    recogniser.set_scene(ROLLER)
    assert recogniser.candidates == ("turn-roller",)
    final = _run(recogniser, t, x)[-1]
    assert final.top == "turn-roller" and final.posterior[0] == 0.0 and final.top_probability > 0.99
    recogniser.set_scene(_box(0.2, 0.2, 0.2))  # nothing known fits: unknown from the first sample
    estimates = _run(recogniser, t, x)
    assert all(e.unknown == 1.0 and e.top is None for e in estimates)
    assert estimates[-1].names == ("lift-bottle", "turn-roller")  # the log keeps its columns


def test_a_skill_learned_now_belongs_to_the_scene_and_a_removed_one_is_forgotten():
    recogniser = Recogniser({"lift-bottle": MODEL}, objects={"lift-bottle": BOTTLE})
    recogniser.set_scene(ROLLER)
    assert recogniser.candidates == ()
    recogniser.add("learned-1", MODEL)
    assert recogniser.candidates == ("learned-1",)
    recogniser.set_scene(BOTTLE)
    assert recogniser.candidates == ("lift-bottle",)
    recogniser.remove("lift-bottle")
    assert recogniser.candidates == ()


def test_a_stored_skill_gives_back_its_object_and_a_damaged_description_fits_everything(tmp_path: Path):
    meta = sample_meta()
    meta["provenance"] = {"object_toml": object_toml(ROLLER), "object": "roller"}
    with SkillStore(tmp_path / "s.db") as store:
        store.put("turn", meta, sample_arrays(), motion=MODEL.to_arrays())
        store.put(
            "named", {**meta, "provenance": {"object": "bottle"}}, sample_arrays(1), motion=MODEL.to_arrays()
        )
        store.put("none", {**meta, "provenance": {}}, sample_arrays(2), motion=MODEL.to_arrays())
        broken = {**meta, "provenance": {"object_toml": "shape = 'cylinder'\nradius = -1"}}
        store.put("broken", broken, sample_arrays(3), motion=MODEL.to_arrays())
        objects = skill_objects(store)
        assert set(objects) == {"turn", "named", "none", "broken"}
        turn = objects["turn"]
        assert turn is not None and np.allclose(turn.half_extents_m, ROLLER.half_extents_m)
        named = stored_object(store.info("named"))
        assert named is not None and np.allclose(named.half_extents_m, BOTTLE.half_extents_m)
        assert objects["none"] is None and objects["broken"] is None
