"""The human finger chain: FK/IK round trips, the natural-look rule, user profiles."""

from pathlib import Path

import numpy as np
import pytest

from dexskill.core.errors import ConfigError
from dexskill.hands.human import (
    DIP_PIP_COUPLING,
    LOWER_LIMITS_RAD,
    UPPER_LIMITS_RAD,
    FingerChain,
    GloveFinger,
    UserProfile,
    default_user,
    load_user,
)
from dexskill.hands.ik_status import IKStatus

CHAIN = FingerChain(np.array([0.045, 0.026, 0.018]))


def test_fk_of_a_straight_and_a_bent_finger() -> None:
    assert np.allclose(CHAIN.fk(np.zeros(3)), [0.089, 0.0])
    # MCP at 90°: the whole finger points palmar (+y).
    assert np.allclose(CHAIN.fk(np.array([np.pi / 2, 0, 0])), [0.0, 0.089], atol=1e-12)
    joints = CHAIN.joints(np.array([0.3, 0.5, 0.2]))
    assert joints.shape == (4, 2)
    assert np.allclose(np.linalg.norm(np.diff(joints, axis=0), axis=1), CHAIN.lengths_m)
    assert np.allclose(joints[-1], CHAIN.fk(np.array([0.3, 0.5, 0.2])))


def test_ik_inverts_fk_over_the_range_of_motion() -> None:
    rng = np.random.default_rng(0)
    lo, hi = LOWER_LIMITS_RAD + 0.01, UPPER_LIMITS_RAD - 0.01
    theta = rng.uniform(lo, hi, (300, 3))
    theta[:, 2] = np.abs(theta[:, 2])  # the IK returns the flexed-DIP branch
    for th in theta:
        solution = CHAIN.ik(CHAIN.fk(th), th[0])
        assert solution.status is IKStatus.REACHABLE
        assert np.allclose(solution.theta_rad, th, atol=1e-9)


def test_ik_reports_an_unreachable_tip() -> None:
    solution = CHAIN.ik(np.array([0.2, 0.0]), 0.0)
    assert not solution
    assert solution.status is IKStatus.OUT_OF_REACH


def test_natural_ik_keeps_the_tip_and_prefers_the_dip_pip_coupling() -> None:
    rng = np.random.default_rng(1)
    for _ in range(30):
        true = np.deg2rad([rng.uniform(0, 70), rng.uniform(10, 90), 0.0])
        true[2] = DIP_PIP_COUPLING * true[1]
        tip = CHAIN.fk(true)
        solution = CHAIN.natural_ik(tip, true[0] + np.deg2rad(rng.normal(0, 8)))
        assert solution
        assert np.linalg.norm(CHAIN.fk(solution.theta_rad) - tip) < 1e-9
        # The true posture lies exactly on the coupling, so the rule finds it despite a rough θ1.
        assert np.allclose(solution.theta_rad, true, atol=np.deg2rad(0.5))


def test_user_profile_from_toml_and_defaults(tmp_path: Path) -> None:
    path = tmp_path / "alice.toml"
    path.write_text(
        'name = "alice"\nhand_length_m = 0.17\n[fingers.thumb]\nphalanges_m = [0.04, 0.03, 0.02]\n'
    )
    user = load_user(path)
    assert user.name == "alice"
    assert np.allclose(user.chain(GloveFinger.THUMB).lengths_m, [0.04, 0.03, 0.02])
    assert np.isclose(user.chain(GloveFinger.INDEX).lengths_m[0], 0.245 * 0.17)
    again = UserProfile.from_dict(__import__("tomllib").loads(user.to_toml()))
    assert np.allclose(again.chain(GloveFinger.OTHERS).lengths_m, user.chain(GloveFinger.OTHERS).lengths_m)
    assert default_user().hand_length_m == pytest.approx(0.19)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("hand_length_m = 0.18\n", "missing key 'name'"),
        ('name = "x"\nhand_length_m = 1.8\n', r"hand_length_m: must be <= 0\.26 m, got 1\.8"),
        ('name = "x"\nhand_length_m = 0.05\n', r"hand_length_m: must be >= 0\.12 m"),
        ('name = "../x"\n', r"name: user name '\.\./x' is not allowed"),
        ('name = "a/b"\n', r"user name 'a/b' is not allowed: use 1-64 letters"),
        ("name = 3\n", "name must be a string"),
        (
            'name = "x"\n[fingers.index]\nphalanges_m = [0.04, 0.03]\n',
            r"fingers\.index\.phalanges_m: expected 3",
        ),
        ('name = "x"\n[fingers.index]\nphalanges_m = [0.04, 0.03, 1e-9]\n', r"0\.001…0\.2 m"),
        ('name = "x"\n[fingers.pinky]\nphalanges_m = [0.04, 0.03, 0.02]\n', "allowed: index, others, thumb"),
        ('name = "x"\n[fingers.index]\nphalanges_m = [45, 26, 18]\n', "metres"),
        ('name = "x"\ncolour = "red"\n', "colour"),
    ],
)
def test_bad_profiles_say_what_is_wrong(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=message):
        load_user(path)


def test_the_shipped_profile_is_found_by_bare_name_and_a_local_file_wins(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    for name in ("default-user", "default-user.toml"):
        profile = load_user(name)
        assert (profile.name, profile.hand_length_m) == (default_user().name, default_user().hand_length_m)
    (tmp_path / "default-user.toml").write_text('name = "mine"\nhand_length_m = 0.17\n')
    assert load_user("default-user.toml").name == "mine"
    with pytest.raises(ConfigError, match=r"^me\.toml: no such file, nor a shipped user profile"):
        load_user("me.toml")
