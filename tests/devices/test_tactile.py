"""The WTS-FT frame: quantisation, saturation, barycentre, thresholds, corrupt frames."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from dexskill.core.errors import ConfigError, SafetyStop
from dexskill.devices.tactile import (
    COLUMNS,
    DEFAULT_THRESHOLD_N,
    FULL_SCALE_COUNTS,
    FULL_SCALE_FORCE_N,
    NEWTONS_PER_COUNT,
    PAD_LENGTH_M,
    PAD_WIDTH_M,
    ROWS,
    TEXEL_PITCH_M,
    TactileContact,
    TactileFrame,
    texel_centres_pad,
)

HALF_COUNT_N = NEWTONS_PER_COUNT / 2
# Largest force that still quantises below full scale.
BELOW_SATURATION_N = (FULL_SCALE_COUNTS - 0.5) * NEWTONS_PER_COUNT * (1 - 1e-9)

below_saturation_forces = arrays(
    np.float64,
    (ROWS, COLUMNS),
    elements=st.floats(0.0, BELOW_SATURATION_N, allow_nan=False, allow_subnormal=False),
)


def lit(cells: dict[tuple[int, int], float]) -> np.ndarray:
    """Texel forces [N] (ROWS, COLUMNS), zero except the given (row, column) cells."""
    forces = np.zeros((ROWS, COLUMNS))
    for (row, column), force in cells.items():
        forces[row, column] = force
    return forces


# --------------------------------------------------------------------- constants and geometry


def test_constants_match_the_wts_ft_datasheet() -> None:
    assert (ROWS, COLUMNS) == (8, 4)
    assert FULL_SCALE_COUNTS == 4095
    measured = [TEXEL_PITCH_M, PAD_WIDTH_M, PAD_LENGTH_M, FULL_SCALE_FORCE_N, NEWTONS_PER_COUNT * 4095]
    np.testing.assert_allclose(measured, [3.8e-3, 15.2e-3, 30.4e-3, 1.23, 1.23], rtol=1e-12)
    # The default threshold is about 33 counts.
    np.testing.assert_allclose(DEFAULT_THRESHOLD_N / NEWTONS_PER_COUNT, 33.3, atol=0.1)


def test_texel_centres_are_a_3_8_mm_grid_centred_on_the_pad() -> None:
    centres = texel_centres_pad()
    assert centres.shape == (ROWS, COLUMNS, 3)
    np.testing.assert_allclose(np.diff(centres[..., 0], axis=1), TEXEL_PITCH_M)  # across columns
    np.testing.assert_allclose(np.diff(centres[..., 1], axis=0), TEXEL_PITCH_M)  # along rows
    np.testing.assert_allclose(np.diff(centres[..., 0], axis=0), 0.0)
    np.testing.assert_allclose(np.diff(centres[..., 1], axis=1), 0.0)
    assert centres[..., 0].min() == pytest.approx(-5.7e-3)
    assert centres[..., 0].max() == pytest.approx(5.7e-3)
    assert centres[..., 1].min() == pytest.approx(-13.3e-3)
    assert centres[..., 1].max() == pytest.approx(13.3e-3)
    np.testing.assert_array_equal(centres[..., 2], 0.0)
    # Row 0 is proximal (−y), column 0 lies at −x.
    assert centres[0, 0, 0] < 0 and centres[0, 0, 1] < 0
    assert centres[ROWS - 1, COLUMNS - 1, 0] > 0 and centres[ROWS - 1, COLUMNS - 1, 1] > 0
    np.testing.assert_allclose(centres.reshape(-1, 3).mean(axis=0), 0.0, atol=1e-15)


def test_texel_centres_are_a_fresh_array_each_call() -> None:
    first = texel_centres_pad()
    first[0, 0, 0] = 1.0
    assert texel_centres_pad()[0, 0, 0] == pytest.approx(-5.7e-3)


# --------------------------------------------------------------------- quantisation and saturation


@settings(max_examples=200, deadline=None)
@given(below_saturation_forces)
def test_from_forces_round_trips_within_half_a_count(forces: np.ndarray) -> None:
    frame = TactileFrame.from_forces(forces)
    assert frame.counts.dtype == np.uint16
    assert np.all(np.abs(frame.forces_n - forces) <= HALF_COUNT_N * (1 + 1e-9))
    assert not frame.saturated


@settings(max_examples=200, deadline=None)
@given(below_saturation_forces)
def test_total_force_is_the_sum_of_the_quantised_texels(forces: np.ndarray) -> None:
    frame = TactileFrame.from_forces(forces)
    assert frame.total_force_n == pytest.approx(int(frame.counts.sum()) * NEWTONS_PER_COUNT, rel=1e-12)
    assert abs(frame.total_force_n - forces.sum()) <= ROWS * COLUMNS * HALF_COUNT_N * (1 + 1e-9)


def test_counts_are_forces_divided_by_the_count_size() -> None:
    frame = TactileFrame.from_forces(lit({(0, 0): 100 * NEWTONS_PER_COUNT, (7, 3): 0.6}))
    assert frame.counts[0, 0] == 100
    assert frame.counts[7, 3] == round(0.6 / NEWTONS_PER_COUNT)
    np.testing.assert_allclose(frame.forces_n, frame.counts * NEWTONS_PER_COUNT)


def test_a_texel_above_full_scale_reads_4095_and_is_saturated() -> None:
    frame = TactileFrame.from_forces(lit({(3, 1): 1.5, (5, 2): 0.5}))
    assert frame.counts[3, 1] == FULL_SCALE_COUNTS
    assert frame.forces_n[3, 1] == pytest.approx(FULL_SCALE_FORCE_N)
    assert frame.saturated
    expected_mask = np.zeros((ROWS, COLUMNS), dtype=bool)
    expected_mask[3, 1] = True
    np.testing.assert_array_equal(frame.saturated_mask, expected_mask)
    contact = frame.contact()
    assert contact is not None and contact.saturated


def test_exactly_full_scale_force_reads_4095() -> None:
    assert TactileFrame.from_forces(lit({(0, 0): FULL_SCALE_FORCE_N})).counts[0, 0] == FULL_SCALE_COUNTS


def test_unsaturated_contact_is_not_flagged() -> None:
    frame = TactileFrame.from_forces(lit({(3, 1): 1.0}))
    assert not frame.saturated
    contact = frame.contact()
    assert contact is not None and not contact.saturated


def test_zeros_frame_has_no_force_and_no_contact() -> None:
    frame = TactileFrame.zeros(timestamp_s=2.5)
    assert frame.total_force_n == 0.0
    assert frame.contact() is None
    assert not frame.saturated
    assert frame.timestamp_s == 2.5


# --------------------------------------------------------------------- barycentre


@pytest.mark.parametrize("row", range(ROWS))
@pytest.mark.parametrize("column", range(COLUMNS))
def test_a_single_lit_texel_puts_the_contact_at_its_centre(row: int, column: int) -> None:
    frame = TactileFrame.from_forces(lit({(row, column): 0.4}))
    contact = frame.contact()
    assert contact is not None
    np.testing.assert_allclose(contact.point_pad, texel_centres_pad()[row, column], atol=1e-15)
    assert contact.n_texels == 1
    assert contact.force_n == pytest.approx(frame.forces_n[row, column])


@pytest.mark.parametrize("top", range(ROWS - 1))
@pytest.mark.parametrize("left", range(COLUMNS - 1))
def test_a_symmetric_2x2_patch_has_its_contact_at_the_mean_of_the_four_centres(top: int, left: int) -> None:
    cells = [(top, left), (top, left + 1), (top + 1, left), (top + 1, left + 1)]
    frame = TactileFrame.from_forces(lit(dict.fromkeys(cells, 0.3)))
    contact = frame.contact()
    assert contact is not None
    centres = texel_centres_pad()
    np.testing.assert_allclose(
        contact.point_pad, np.mean([centres[r, c] for r, c in cells], axis=0), atol=1e-15
    )
    # The corner between the four texels, from the pitch alone.
    np.testing.assert_allclose(
        contact.point_pad, [(left - 1) * TEXEL_PITCH_M, (top - 3) * TEXEL_PITCH_M, 0.0], atol=1e-15
    )
    assert contact.n_texels == 4
    assert contact.force_n == pytest.approx(4 * frame.forces_n[top, left])


def _barycentre_by_loops(frame: TactileFrame, threshold_n: float) -> tuple[list[float], float, int]:
    """Independent path: explicit loops over texels, centres computed from the pitch."""
    total = 0.0
    moment = [0.0, 0.0, 0.0]
    n = 0
    for row in range(ROWS):
        for column in range(COLUMNS):
            force = float(frame.counts[row, column]) * FULL_SCALE_FORCE_N / FULL_SCALE_COUNTS
            if force <= threshold_n:
                continue
            x = (column - 1.5) * 0.0038
            y = (row - 3.5) * 0.0038
            moment[0] += force * x
            moment[1] += force * y
            total += force
            n += 1
    return [m / total for m in moment], total, n


@pytest.mark.parametrize("seed", range(20))
def test_force_weighted_barycentre_matches_an_explicit_loop(seed: int) -> None:
    rng = np.random.default_rng(seed)
    forces = rng.uniform(0.0, 1.0, size=(ROWS, COLUMNS)) * (rng.random((ROWS, COLUMNS)) < 0.4)
    frame = TactileFrame.from_forces(forces)
    threshold_n = 0.05
    if not np.any(frame.forces_n > threshold_n):
        assert frame.contact(threshold_n=threshold_n) is None
        return
    contact = frame.contact(threshold_n=threshold_n)
    assert contact is not None
    point, force, n = _barycentre_by_loops(frame, threshold_n)
    np.testing.assert_allclose(contact.point_pad, point, rtol=1e-12, atol=1e-15)
    assert contact.force_n == pytest.approx(force, rel=1e-12)
    assert contact.n_texels == n


def test_the_barycentre_moves_towards_the_stronger_texel() -> None:
    frame = TactileFrame.from_forces(lit({(2, 0): 0.9, (2, 3): 0.3}))
    contact = frame.contact()
    assert contact is not None
    centres = texel_centres_pad()
    # Weights 3 : 1 put the point a quarter of the way from the strong texel.
    expected_x = (3 * centres[2, 0, 0] + centres[2, 3, 0]) / 4
    assert contact.point_pad[0] == pytest.approx(expected_x, rel=1e-3)
    assert contact.point_pad[1] == pytest.approx(centres[2, 0, 1])


# --------------------------------------------------------------------- threshold


def test_texels_below_the_threshold_are_ignored() -> None:
    weak = 0.5 * DEFAULT_THRESHOLD_N
    frame = TactileFrame.from_forces(lit({(6, 3): 0.8, (0, 0): weak, (1, 0): weak, (7, 0): weak}))
    contact = frame.contact()
    assert contact is not None
    np.testing.assert_allclose(contact.point_pad, texel_centres_pad()[6, 3], atol=1e-15)
    assert contact.force_n == pytest.approx(frame.forces_n[6, 3])
    assert contact.n_texels == 1
    # total_force_n is the raw sum, weak texels included.
    assert frame.total_force_n == pytest.approx(frame.forces_n.sum())
    assert frame.total_force_n > contact.force_n


def test_a_frame_with_nothing_above_the_threshold_has_no_contact() -> None:
    frame = TactileFrame.from_forces(np.full((ROWS, COLUMNS), 0.5 * DEFAULT_THRESHOLD_N))
    assert frame.total_force_n > 0
    assert frame.contact() is None
    assert frame.contact(threshold_n=0.1 * DEFAULT_THRESHOLD_N) is not None


def test_a_higher_threshold_drops_more_texels() -> None:
    frame = TactileFrame.from_forces(lit({(0, 0): 0.1, (0, 1): 0.2, (0, 2): 0.3}))
    counts = [frame.contact(threshold_n=t) for t in (0.0, 0.15, 0.25, 0.35)]
    assert [c.n_texels if c else 0 for c in counts] == [3, 2, 1, 0]


def test_negative_threshold_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match="threshold_n"):
        TactileFrame.zeros().contact(threshold_n=-0.01)


# --------------------------------------------------------------------- point_in


def test_point_in_applies_rotation_then_translation() -> None:
    frame = TactileFrame.from_forces(lit({(7, 3): 0.5}))
    contact = frame.contact()
    assert contact is not None
    px, py, _ = contact.point_pad  # (+5.7 mm, +13.3 mm, 0)
    angle = np.pi / 2
    T_palm_pad = np.eye(4)
    T_palm_pad[:3, :3] = [[np.cos(angle), -np.sin(angle), 0], [np.sin(angle), np.cos(angle), 0], [0, 0, 1]]
    T_palm_pad[:3, 3] = [0.01, 0.02, 0.03]
    # A quarter turn about z sends (x, y) to (−y, x).
    np.testing.assert_allclose(contact.point_in(T_palm_pad), [0.01 - py, 0.02 + px, 0.03], atol=1e-15)
    np.testing.assert_allclose(contact.point_in(np.eye(4)), contact.point_pad)


def test_point_in_about_x_moves_pad_y_onto_palm_z() -> None:
    contact = TactileContact(point_pad=np.array([0.0, 0.01, 0.0]), force_n=1.0, n_texels=1, saturated=False)
    T = np.eye(4)
    T[:3, :3] = [[1, 0, 0], [0, 0, -1], [0, 1, 0]]  # +90° about x
    np.testing.assert_allclose(contact.point_in(T), [0.0, 0.0, 0.01], atol=1e-15)


def test_point_in_rejects_a_non_4x4_transform() -> None:
    contact = TactileContact(point_pad=np.zeros(3), force_n=1.0, n_texels=1, saturated=False)
    with pytest.raises(ConfigError, match="4x4"):
        contact.point_in(np.eye(3))


# --------------------------------------------------------------------- noise


def test_seeded_noise_is_reproducible_and_seed_dependent() -> None:
    forces = np.full((ROWS, COLUMNS), 0.5)
    a = TactileFrame.from_forces(forces, noise_std_n=0.01, rng=np.random.default_rng(7))
    b = TactileFrame.from_forces(forces, noise_std_n=0.01, rng=np.random.default_rng(7))
    c = TactileFrame.from_forces(forces, noise_std_n=0.01, rng=np.random.default_rng(8))
    np.testing.assert_array_equal(a.counts, b.counts)
    assert not np.array_equal(a.counts, c.counts)
    assert not np.array_equal(a.counts, TactileFrame.from_forces(forces).counts)


def test_noise_has_the_requested_spread() -> None:
    rng = np.random.default_rng(0)
    std_n = 0.02
    samples = np.stack(
        [
            TactileFrame.from_forces(np.full((ROWS, COLUMNS), 0.6), noise_std_n=std_n, rng=rng).forces_n
            for _ in range(200)
        ]
    )
    assert samples.mean() == pytest.approx(0.6, abs=0.002)
    assert samples.std() == pytest.approx(std_n, rel=0.05)


def test_noise_needs_an_rng() -> None:
    with pytest.raises(ConfigError, match="rng"):
        TactileFrame.from_forces(np.zeros((ROWS, COLUMNS)), noise_std_n=0.01)


def test_negative_noise_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match="noise_std_n"):
        TactileFrame.from_forces(np.zeros((ROWS, COLUMNS)), noise_std_n=-0.01, rng=np.random.default_rng(0))


def test_zero_noise_needs_no_rng() -> None:
    assert TactileFrame.from_forces(np.zeros((ROWS, COLUMNS)), noise_std_n=0.0).total_force_n == 0.0


# --------------------------------------------------------------------- corrupt frames


def _counts_with(value: float) -> np.ndarray:
    counts = np.zeros((ROWS, COLUMNS))
    counts[2, 2] = value
    return counts


@pytest.mark.parametrize(
    ("counts", "message"),
    [
        (_counts_with(np.nan), "NaN or infinite"),
        (_counts_with(np.inf), "NaN or infinite"),
        (_counts_with(-np.inf), "NaN or infinite"),
        (_counts_with(-1), "0…4095"),
        (_counts_with(4096), "0…4095"),
        (_counts_with(70000), "0…4095"),
        (_counts_with(12.5), "whole numbers"),
        (np.zeros((COLUMNS, ROWS)), "shape"),
        (np.zeros((ROWS, COLUMNS, 1)), "shape"),
        (np.zeros(ROWS * COLUMNS), "shape"),
        (np.zeros((ROWS, COLUMNS), dtype=bool), "numeric"),
        (np.full((ROWS, COLUMNS), "7"), "numeric"),
    ],
)
def test_corrupt_counts_raise_safety_stop(counts: np.ndarray, message: str) -> None:
    with pytest.raises(SafetyStop, match=message):
        TactileFrame(counts)


def test_negative_integer_counts_raise_safety_stop() -> None:
    counts = np.zeros((ROWS, COLUMNS), dtype=np.int32)
    counts[0, 0] = -5
    with pytest.raises(SafetyStop, match="0…4095"):
        TactileFrame(counts)


@pytest.mark.parametrize("timestamp_s", [np.nan, np.inf, -np.inf])
def test_non_finite_timestamp_raises_safety_stop(timestamp_s: float) -> None:
    with pytest.raises(SafetyStop, match="timestamp"):
        TactileFrame(np.zeros((ROWS, COLUMNS)), timestamp_s)
    with pytest.raises(SafetyStop, match="timestamp"):
        TactileFrame.from_forces(np.zeros((ROWS, COLUMNS)), timestamp_s)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_forces_raise_safety_stop(bad: float) -> None:
    with pytest.raises(SafetyStop, match="NaN or infinite"):
        TactileFrame.from_forces(lit({(1, 1): bad}))


def test_wrongly_shaped_forces_raise_safety_stop() -> None:
    with pytest.raises(SafetyStop, match="shape"):
        TactileFrame.from_forces(np.zeros((COLUMNS, ROWS)))


def test_whole_float_counts_are_accepted_and_stored_as_uint16() -> None:
    frame = TactileFrame(_counts_with(4095.0), timestamp_s=1)
    assert frame.counts.dtype == np.uint16
    assert frame.counts[2, 2] == 4095
    assert isinstance(frame.timestamp_s, float)


def test_frames_own_read_only_counts() -> None:
    source = np.zeros((ROWS, COLUMNS), dtype=np.uint16)
    frame = TactileFrame(source)
    source[0, 0] = 99
    assert frame.counts[0, 0] == 0
    with pytest.raises(ValueError, match="read-only"):
        frame.counts[0, 0] = 1
    with pytest.raises(ValueError, match="read-only"):
        frame.forces_n[0, 0] = 1.0


# --------------------------------------------------------------------- edge cases of the inputs


def test_nan_threshold_is_a_config_error() -> None:
    frame = TactileFrame.from_forces(lit({(0, 0): 0.5}))
    with pytest.raises(ConfigError):
        frame.contact(threshold_n=float("nan"))


@pytest.mark.parametrize("noise", [float("nan"), float("inf")])
def test_non_finite_noise_is_a_config_error(noise: float) -> None:
    with pytest.raises(ConfigError):
        TactileFrame.from_forces(np.zeros((ROWS, COLUMNS)), noise_std_n=noise, rng=np.random.default_rng(0))


def test_contacts_are_hashable_and_their_point_is_read_only() -> None:
    contact = TactileFrame.from_forces(lit({(0, 0): 0.5})).contact()
    assert contact is not None
    assert contact == contact and isinstance(hash(contact), int)
    with pytest.raises(ValueError, match="read-only"):
        contact.point_pad[0] = 9.0


def test_complex_counts_raise_safety_stop() -> None:
    with pytest.raises(SafetyStop):
        TactileFrame(np.full((ROWS, COLUMNS), 3 + 1j))


@pytest.mark.parametrize("stamp", ["now", None])
def test_non_numeric_timestamp_raises_safety_stop(stamp: object) -> None:
    with pytest.raises(SafetyStop, match="timestamp"):
        TactileFrame(np.zeros((ROWS, COLUMNS)), stamp)  # type: ignore[arg-type]


def test_negative_input_forces_raise_safety_stop() -> None:
    forces = np.zeros((ROWS, COLUMNS))
    forces[2, 2] = -0.1
    with pytest.raises(SafetyStop, match="≥ 0"):
        TactileFrame.from_forces(forces)


def test_huge_forces_saturate_without_overflow() -> None:
    forces = np.full((ROWS, COLUMNS), 1e308)
    frame = TactileFrame.from_forces(forces)
    assert np.all(frame.counts == FULL_SCALE_COUNTS) and frame.saturated
