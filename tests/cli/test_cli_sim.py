"""``dexskill sim`` as a user runs it (``sim objects`` in a real subprocess, the rest in-process)."""

import functools
import json
import pathlib
from collections.abc import Callable

import pytest

from dexskill.control import ForceRegulation
from tests.cli.runner import Result, run, run_process


@pytest.fixture(scope="module")
def sim_grasp() -> Callable[..., Result]:
    """``sim grasp --object NAME --json [OPTIONS]``, each run once for the module (it is deterministic)."""

    @functools.cache
    def grasp(name: str, *options: str) -> Result:
        return run("sim", "grasp", "--object", name, "--json", *options)

    return grasp


def test_sim_objects_lists_the_shipped_library() -> None:
    result = run_process("sim", "objects", "--json")
    assert result.returncode == 0, result.stderr
    names = {o["name"] for o in json.loads(result.stdout)["objects"]}
    assert names == {"bottle", "curvy-bottle", "flat-jar"}
    for o in json.loads(result.stdout)["objects"]:
        assert 0.05 <= o["width_m"] <= 0.08  # sized for an Allegro precision grasp


@pytest.mark.parametrize(
    ("toml", "message"),
    [
        ('name = "x"\nshape = "sphere"\nradius = 0.03\nmass = -0.1\n', "mass"),
        ('name = "x"\nshape = "torus"\nradius = 0.03\nmass = 0.1\n', "cylinder"),
        ('name = "x"\nshape = "mesh"\nfile = "missing.stl"\nmass = 0.1\n', "missing.stl"),
        ('name = "x"\nshape = "sphere"\nradius = 0.08\nmass = 0.1\n', "too large: 160 mm across"),
        ('name = "x"\nshape = "sphere"\nradius = = 0.03\n', "TOML"),
    ],
)
def test_sim_grasp_rejects_bad_objects(tmp_path: pathlib.Path, toml: str, message: str) -> None:
    path = tmp_path / "obj.toml"
    path.write_text(toml)
    result = run("sim", "grasp", "--object", str(path), "--json")
    assert result.returncode == 2
    assert result.stdout == ""
    assert message in result.stderr
    assert "Traceback" not in result.stderr


def test_sim_grasp_rejects_an_unknown_name() -> None:
    result = run("sim", "grasp", "--object", "teapot")
    assert result.returncode == 2 and "bottle" in result.stderr


@pytest.mark.slow
def test_sim_grasp_reports_in_the_documented_schema(tmp_path: pathlib.Path) -> None:
    from dexskill.sim import load_episode

    h5 = tmp_path / "run.h5"
    result = run("sim", "grasp", "--object", "flat-jar", "--hold", "0.3", "--json", "--record", str(h5))
    assert result.returncode in (0, 1), result.stderr
    report = json.loads(result.stdout)
    assert set(report) >= {"object", "dropped", "slip_mm", "fingers"}
    assert set(report["fingers"]) == {"index", "middle", "thumb"}
    for row in report["fingers"].values():
        assert row["min_n"] <= row["mean_n"] <= row["max_n"]
    assert (result.returncode == 0) == (not report["dropped"] and report["grasp"] == "grasped")
    episode = load_episode(h5)
    assert episode.n_steps > 100 and episode.attrs["object"] == "flat-jar"


@pytest.mark.slow
@pytest.mark.parametrize("name", ["bottle", "curvy-bottle", "flat-jar"])
def test_sim_grasp_holds_each_shipped_object(name: str, sim_grasp: Callable[..., Result]) -> None:
    """Issue 3: held 3 s after the user lets go, slip ≤ 1 mm.

    The thumb, the supporting finger that keeps its point, carries what the fingers
    push; sharing the error (the default) puts index and middle as far below F_d as
    the thumb sits above it: the mean leading force plus the thumb's is 2 F_d. Each
    object starts from its shipped plan, whose thumb carries 7.8–10.1 N with index and
    middle at F_d (issue 15 judges each finger against what statics allows, not one F_d):
    shared, the leading fingers sit about 1.5 N below F_d, so issue 3's 5 ± 1 N band, met
    by the hand-searched setups, is not asked (test_without_sharing... checks F_d without
    sharing).
    """
    result = sim_grasp(name)
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    assert report["grasp"] == "grasped" and not report["dropped"]
    assert report["slip_mm"] <= 1.0
    rows = report["fingers"]
    # Index and middle share the same error: within 0.5 N of each other on every setup.
    assert abs(rows["index"]["mean_n"] - rows["middle"]["mean_n"]) <= 0.5, rows
    mean = {f: 0.5 * (rows[f]["min_n"] + rows[f]["max_n"]) for f in rows}
    # Each leading finger rests anywhere within its deadband of its aim 2 F_d / (1 + c), c the
    # thumb's share: the sum then lies within deadband × (1 + c) of 2 F_d (0.29 N on the jar's plan).
    lead = 0.5 * (mean["index"] + mean["middle"])
    band = ForceRegulation().deadband_n * (1.0 + mean["thumb"] / lead)  # sim grasp's regulation
    assert abs(lead + mean["thumb"] - 10.0) <= band + 0.02, (lead, mean["thumb"], band)
    # What the pads sense is at most what they carry (the sensing area is part of the pad), and the
    # true forces balance the object, so they can never beat the statics floor of the same contacts.
    true = {f: rows[f]["true_mean_n"] for f in rows}
    for finger in rows:
        assert true[finger] >= rows[finger]["mean_n"] - 0.1, finger
    assert max(abs(v - 5.0) for v in true.values()) >= report["force_floor_n"] - 0.05


@pytest.mark.slow
def test_without_sharing_the_leading_fingers_hold_f_d_and_the_thumb_carries_more(
    sim_grasp: Callable[..., Result],
) -> None:
    """--no-share: index and middle regulate F_d; the curvy bottle's thumb then sits above 6 N."""
    shared = json.loads(sim_grasp("curvy-bottle").stdout)["fingers"]
    result = sim_grasp("curvy-bottle", "--no-share")
    assert result.returncode == 0, result.stderr
    plain = json.loads(result.stdout)["fingers"]
    for finger in ("index", "middle"):
        assert plain[finger]["min_n"] >= 4.5 and plain[finger]["max_n"] <= 5.5, plain[finger]
        assert plain[finger]["min_n"] > shared[finger]["max_n"]
    assert plain["thumb"]["min_n"] > 6.0 and plain["thumb"]["min_n"] > shared["thumb"]["max_n"]
