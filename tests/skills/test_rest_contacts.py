"""A skill's rest contacts (the palm, a support): c(t) solved over them with the fingertips."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from dexskill.grasp import Method
from dexskill.skills import SkillStore
from dexskill.skills.extract import ExtractionSettings, extract_demonstration
from dexskill.skills.model import Skill
from dexskill.skills.phases import ContactState, RestSource, Role, tangent_frames
from tests.skills.synthetic import G, resting_roller_demo

MASS_KG = 0.1
MU = 0.6


def _contact_forces(
    skill: Skill, i: int
) -> list[tuple[np.ndarray, np.ndarray, np.ndarray, float, np.ndarray]]:
    """Each touching contact at sample i: its point, its force on the object (from c and the
    contact's own frame, not through W), its normal and μ."""
    out = []
    for j in np.flatnonzero(skill.active[i]):
        n, (t1, t2) = skill.normals_obj[i, j], skill.tangents_obj[i, j]
        c = skill.c[i, j]
        out.append((skill.points_obj[i, j], c[0] * n + c[1] * t1 + c[2] * t2, n, skill.contacts[j].mu, c))
    for j in np.flatnonzero(skill.rest_active[i]):
        n = skill.rest_normals_obj[i, j]
        t1, t2 = tangent_frames(n)  # the rest contact's tangents as the model defines them
        c = skill.rest_c[i, j]
        out.append((skill.rest_points_obj[i, j], c[0] * n + c[1] * t1 + c[2] * t2, n, skill.rests[j].mu, c))
    return out


@pytest.fixture(scope="module", params=[Method.LP, Method.SOCP])
def method(request: pytest.FixtureRequest) -> Method:
    return Method(request.param)


@pytest.fixture(scope="module")
def resting(method: Method) -> Skill:
    demo = resting_roller_demo(mass_kg=MASS_KG, mu=MU)
    return extract_demonstration(demo, name="rest", settings=ExtractionSettings(method=method))


def test_the_palm_is_a_supporting_rest_contact_of_the_skill(resting: Skill) -> None:
    assert [r.source for r in resting.rests] == [RestSource.PALM]
    assert resting.rests[0].role is Role.SUPPORTING
    assert resting.rest_active.all()
    np.testing.assert_allclose(
        resting.rest_normals_obj[:, 0], np.tile([1.0, 0.0, 0.0], (len(resting.t_s), 1))
    )
    # The palm makes no phases: the fingertips' contact set alone does.
    assert len(resting.phases) == 1


def test_c_of_a_roller_on_the_palm_balances_the_weight_inside_every_cone(
    resting: Skill, method: Method
) -> None:
    assert np.all(np.isfinite(resting.c[:, :, 0])) and np.all(np.isfinite(resting.rest_c[:, 0, 0]))
    weight = np.array([-MASS_KG * G, 0.0, 0.0])
    for i in range(0, len(resting.t_s), 7):
        contacts = _contact_forces(resting, i)
        force = sum(f for _, f, _, _, _ in contacts) + weight
        moment = sum(np.cross(p, f) for p, f, _, _, _ in contacts)
        # The sum of the contacts' forces and moments against the weight: W c + f = 0, summed directly.
        np.testing.assert_allclose(force, 0.0, atol=1e-6)
        np.testing.assert_allclose(moment, 0.0, atol=1e-7)
        for _, f, n, mu, c in contacts:
            normal = float(f @ n)
            tangential = f - normal * n
            assert normal >= -1e-9
            if method is Method.SOCP:
                assert float(np.linalg.norm(tangential)) <= mu * normal + 1e-7
            else:  # the paper's friction box: each tangent within μ c_n
                assert np.all(np.abs(c[1:]) <= mu * normal + 1e-7)
    # The palm carries the weight and the pads' push; the pads need no more than f0.
    np.testing.assert_allclose(resting.c[:, :, 0], resting.f0_n, atol=1e-6)


def test_the_pads_alone_cannot_hold_a_roller_they_press_onto_the_palm(resting: Skill) -> None:
    alone = resting.without_rests()
    assert alone.rests == ()
    assert np.all(np.isnan(alone.c[:, :, 0]))


def test_a_palm_that_slides_pushes_kinetic_friction_against_the_slip() -> None:
    # Pads nearly level (80° from the top): at 40° no forces balance the slide's friction, whose
    # moment about the roller's axis the pads' friction must take (it needs μ²(1 + cos θ) < 1 − cos θ).
    demo = resting_roller_demo(mass_kg=MASS_KG, mu=MU, palm_slip_m_s=0.02, pad_angle_deg=80.0)
    skill = extract_demonstration(demo, name="slide", settings=ExtractionSettings(method=Method.SOCP))
    middle = slice(len(skill.t_s) // 4, 3 * len(skill.t_s) // 4)
    codes = skill.rest_state_codes[middle, 0]
    assert np.all(codes == ContactState.SLIDING.code)
    np.testing.assert_allclose(
        skill.rest_slip_obj[middle, 0], np.tile([0.0, 1.0, 0.0], (codes.size, 1)), atol=1e-6
    )
    for i in range(middle.start, middle.stop, 11):
        _, f, n, mu, _ = _contact_forces(skill, i)[-1]
        normal = float(f @ n)
        # On the cone's edge, against the slip (+y): the palm's friction on the object is μ c_n along −y.
        np.testing.assert_allclose(f - normal * n, [0.0, -mu * normal, 0.0], atol=1e-5 * max(1.0, normal))


def test_rest_contacts_round_trip_through_the_parts_and_old_parts_load(resting: Skill) -> None:
    meta, arrays = resting.to_parts()
    again = Skill.from_parts(meta, arrays, name="rest")
    assert again.rests == resting.rests
    for key in ("rest_points_obj", "rest_normals_obj", "rest_state_codes", "rest_slip_obj", "rest_c"):
        np.testing.assert_array_equal(getattr(again, key), getattr(resting, key))
    meta2, arrays2 = again.to_parts()
    assert meta2 == meta and arrays2.keys() == arrays.keys()
    # Parts written before rest contacts existed: no "rests", no rest arrays; they load without any.
    old_meta = {key: value for key, value in meta.items() if key != "rests"}
    old_arrays = {key: value for key, value in arrays.items() if not key.startswith("rest_")}
    old = Skill.from_parts(old_meta, old_arrays, name="old")
    assert old.rests == () and old.rest_c is not None and old.rest_c.shape == (len(old.t_s), 0, 3)
    assert old.to_parts()[1].keys() == old_arrays.keys()


def test_resample_keeps_the_rest_contacts_and_balances_again(resting: Skill) -> None:
    fine = resting.resample(0.005)
    assert fine.rests == resting.rests and fine.rest_active.all()
    assert np.all(np.isfinite(fine.rest_c[:, 0, 0]))
    np.testing.assert_allclose(
        fine.rest_c[:, 0, 0], np.interp(fine.t_s, resting.t_s, resting.rest_c[:, 0, 0]), rtol=1e-6
    )


def test_a_skill_file_with_rest_contacts_round_trips_byte_identical(tmp_path: Path, resting: Skill) -> None:
    meta, arrays = resting.to_parts()
    with SkillStore(tmp_path / "a.sqlite") as store:
        store.put("rest", meta, arrays, {"task": "rest"})
        first = store.export("rest", tmp_path / "rest.skill.h5")
    with SkillStore(tmp_path / "b.sqlite") as store:
        imported = store.import_file(first)
        again = store.export(imported.ref, tmp_path / "again.skill.h5")
        stored = store.get(imported.ref)
    assert again.read_bytes() == first.read_bytes()
    back = Skill.from_parts(stored.meta, stored.arrays, name="rest")
    assert back.rests == resting.rests
    np.testing.assert_array_equal(back.rest_c, resting.rest_c)


@pytest.mark.parametrize("key", ["state_codes", "rest_state_codes"])
def test_parts_with_an_unknown_contact_state_code_are_refused_naming_the_array(
    resting: Skill, key: str
) -> None:
    from dexskill.core.errors import StoreError

    meta, arrays = resting.to_parts()
    arrays = {**arrays, key: np.full_like(arrays[key], 99)}
    with pytest.raises(StoreError, match=rf"skill {key}: contact state codes must be 0…3, got 99"):
        Skill.from_parts(meta, arrays, name="bad")
