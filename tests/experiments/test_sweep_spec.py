"""Sweep specifications: the grid's order, variations, sampling, keys, every shipped spec, and bad input."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from dexskill.cli.rotate import _regulation
from dexskill.control import Direction
from dexskill.control.support import SupportMode
from dexskill.core.errors import ConfigError
from dexskill.data import shipped
from dexskill.experiments import RotationOptions
from dexskill.experiments.sweep_spec import AXES, load_sweep_spec
from tests.experiments.sweep_helpers import write_spec

EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "sweeps"


def test_the_grid_is_the_product_in_axis_order_the_last_axis_fastest(tmp_path: Path) -> None:
    spec = load_sweep_spec(
        write_spec(
            tmp_path, 'object = ["bottle", "flat-jar"]\nfriction_scale = [0.7, 1.0, 1.5]\nseed = [0, 1]'
        )
    )
    episodes = spec.episodes()
    assert len(episodes) == spec.grid_size() == 12
    rows = [(e.object.label, e.friction_scale, e.seed) for e in episodes]
    expected = [(o, f, s) for o in ("bottle", "flat-jar") for f in (0.7, 1.0, 1.5) for s in (0, 1)]
    assert rows == expected
    assert [e.index for e in episodes] == list(range(12))
    assert len({e.key for e in episodes}) == 12


def test_variations_replace_the_product_of_the_axes_they_name(tmp_path: Path) -> None:
    spec = load_sweep_spec(EXAMPLES / "friction-mass.toml")
    rows = [(e.object.label, e.friction_scale, e.mass_scale) for e in spec.episodes()]
    variations = [(1.0, 1.0), (0.7, 1.0), (1.5, 1.0), (1.0, 0.5), (1.0, 2.0)]
    assert rows == [(o, f, m) for o in ("bottle", "curvy-bottle", "flat-jar") for f, m in variations]
    assert all(e.protocol_name == "paper" and len(e.protocol) == 2 for e in spec.episodes())


def test_sampling_keeps_the_grid_order_and_is_the_same_every_time(tmp_path: Path) -> None:
    axes = 'object = ["bottle"]\nfriction_scale = [0.6, 0.8, 1.0, 1.2]\nseed = [0, 1, 2, 3, 4]'
    full = {e.key: e.index for e in load_sweep_spec(write_spec(tmp_path, axes)).episodes()}
    sampled = load_sweep_spec(write_spec(tmp_path, axes, head="sample = 7\nsample_seed = 3", name="s.toml"))
    first, second = sampled.episodes(), sampled.episodes()
    assert [e.key for e in first] == [e.key for e in second]
    assert len(first) == 7 and {e.key for e in first} <= set(full)
    grid_places = [full[e.key] for e in first]
    assert grid_places == sorted(grid_places) and len(set(grid_places)) == 7


def test_the_key_follows_the_parameters_and_the_object_file_not_the_place(tmp_path: Path) -> None:
    obj = tmp_path / "can.toml"
    obj.write_text('name = "can"\nshape = "cylinder"\nradius = 0.03\nheight = 0.11\nmass = 0.12\n')
    one = load_sweep_spec(write_spec(tmp_path, 'object = ["can.toml"]\nseed = [0, 1]')).episodes()
    again = load_sweep_spec(
        write_spec(tmp_path, 'object = ["can.toml"]\nseed = [1]', name="b.toml")
    ).episodes()
    assert again[0].key == one[1].key and again[0].index != one[1].index  # the same episode elsewhere
    obj.write_text('name = "can"\nshape = "cylinder"\nradius = 0.03\nheight = 0.11\nmass = 0.13\n')
    heavier = load_sweep_spec(write_spec(tmp_path, 'object = ["can.toml"]\nseed = [1]', name="c.toml"))
    assert heavier.episodes()[0].key != one[1].key


def test_random_objects_expand_in_order_and_are_drawn_from_seed_and_index(tmp_path: Path) -> None:
    spec = load_sweep_spec(write_spec(tmp_path, 'object = ["random:3:7", "bottle"]'))
    labels = [e.object.label for e in spec.episodes()]
    assert labels == ["random-7-0", "random-7-1", "random-7-2", "bottle"]
    a, b = spec.episodes()[1].object.load(), spec.episodes()[1].object.load()
    assert a.name == "random-7-1" and a.mass_kg == b.mass_kg and a.shape == b.shape


def test_an_episode_runs_with_the_options_dexskill_rotate_builds(tmp_path: Path) -> None:
    axes = (
        'object = ["bottle"]\nforce_n = [4.0]\nthumb_force = ["statics", 6.0]\nmass_scale = [2.0]\nseed = [3]'
    )
    statics, fixed = load_sweep_spec(write_spec(tmp_path, axes, head="timeout_s = 300")).episodes()
    for episode, thumb in ((statics, "statics"), (fixed, "6.0")):
        rotate = RotationOptions(protocol=episode.protocol, seed=3, mass_scale=2.0).with_regulation(
            _regulation(4.0, thumb)
        )
        assert episode.options(wall_limit_s=300.0) == rotate
    tuned = load_sweep_spec(
        write_spec(
            tmp_path,
            'object = ["bottle"]\nlambda_m_per_n = 0.002\nzeta_m = 0.0005\nsupport = "hold"',
            name="t.toml",
        )
    ).episodes()[0]
    controller = tuned.options(wall_limit_s=300.0).controller
    assert (controller.lambda_m_per_n, controller.zeta_m, controller.support) == (
        0.002,
        0.0005,
        SupportMode.HOLD,
    )
    assert dataclasses.replace(controller, lambda_m_per_n=0.001, zeta_m=0.001, support=SupportMode.FORCE) == (
        RotationOptions().controller
    )


def test_every_shipped_spec_loads() -> None:
    files = sorted(EXAMPLES.glob("*.toml"))
    assert {f.stem for f in files} >= {"friction-mass", "random-objects", "smoke"}
    for path in files:
        spec = load_sweep_spec(path)
        assert spec.episodes(), path
        assert all(
            p.direction in (Direction.CW, Direction.CCW, Direction.STOP)
            for e in spec.episodes()
            for p in e.protocol
        )
    assert load_sweep_spec(EXAMPLES / "smoke.toml").grid_size() == 40
    assert len(load_sweep_spec(EXAMPLES / "random-objects.toml").objects) == 60
    assert set(shipped("objects", ".toml")) >= {"bottle", "curvy-bottle", "flat-jar"}


@pytest.mark.parametrize(
    ("axes", "extra", "needle"),
    [
        ('objects = ["bottle"]', "", "unknown key 'objects'; allowed: force_n, friction_scale"),
        ('object = ["bottle"]\nfriction_scale = [0.05]', "", "axes.friction_scale[0]: must be >= 0.1"),
        ('object = ["bottle"]\nforce_n = [12.0]', "", "axes.force_n[0]: must be <= 10 N"),
        (
            'object = ["bottle"]\nthumb_force = ["half"]',
            "",
            "axes.thumb_force[0]: expected 'statics' or a force",
        ),
        (
            'object = ["bottle"]\nsupport = ["push"]',
            "",
            "axes.support[0]: unknown value 'push'; allowed: 'force'",
        ),
        ('object = ["random:3"]', "", "write random objects as 'random:N:seed'"),
        ('object = ["random:x:1"]', "", "must be integers"),
        ('object = ["no-such-thing"]', "", "no such file, nor a shipped object"),
        ('object = ["bottle", "bottle"]', "", "the object 'bottle' is named twice"),
        (
            'object = ["bottle"]\nprotocol = ["fast"]',
            "",
            "'fast' is no protocol of [protocols] nor a file; allowed: paper",
        ),
        ('object = ["bottle"]\nseed = []', "", "axes.seed: needs at least one value"),
        ('object = ["bottle"]\nseed = [-1]', "", "axes.seed[0]: must be >= 0"),
        (
            'object = ["bottle"]\nmass_scale = [1.0, 2.0]',
            "[[variation]]\nmass_scale = 0.5\n",
            "axes.mass_scale lists 2 values",
        ),
        ('object = ["bottle"]', "[[variation]]\nweight = 0.5\n", "variation 1: unknown key 'weight'"),
    ],
)
def test_a_bad_spec_names_the_field_and_what_is_allowed(
    tmp_path: Path, axes: str, extra: str, needle: str
) -> None:
    path = write_spec(tmp_path, axes, extra=extra)
    with pytest.raises(ConfigError) as info:
        load_sweep_spec(path)
    message = str(info.value)
    assert needle in message and str(path) in message and "\n" not in message


def test_a_sample_larger_than_the_grid_and_a_missing_object_axis_are_refused(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"sweep.sample \(5\) exceeds the grid's 2 episodes"):
        load_sweep_spec(write_spec(tmp_path, 'object = ["bottle"]\nseed = [0, 1]', head="sample = 5"))
    with pytest.raises(ConfigError, match=r"\[axes\] needs 'object'"):
        load_sweep_spec(write_spec(tmp_path, "seed = [0]", name="n.toml"))
    assert AXES[0] == "object" and AXES[-1] == "seed"


def test_a_grid_past_the_limits_is_refused_before_any_episode(tmp_path: Path) -> None:
    many = ", ".join(str(i) for i in range(1001))
    # 1,001 × 1,001 seeds and F_d values: past the grid's limit, and past the episodes' without a sample.
    forces = ", ".join(str(1 + i / 1000) for i in range(1001))
    big = f'object = ["bottle"]\nseed = [{many}]\nforce_n = [{forces}]'
    with pytest.raises(ConfigError, match=r"the grid holds 1002001 episodes, at most 1000000"):
        load_sweep_spec(write_spec(tmp_path, big))
    wide = f'object = ["bottle"]\nseed = [{", ".join(str(i) for i in range(100_001))}]'
    with pytest.raises(ConfigError, match=r"runs 100001 episodes, at most 100000"):
        load_sweep_spec(write_spec(tmp_path, wide, name="wide.toml"))
    assert load_sweep_spec(write_spec(tmp_path, wide, head="sample = 10", name="s.toml")).sample == 10
