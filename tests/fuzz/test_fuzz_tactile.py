"""Fuzz the WTS-FT tactile frame: counts of any shape, dtype and value, as a driver might hand them over."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from dexskill.devices.tactile import COLUMNS, ROWS, TactileFrame
from tests.fuzz.harness import fuzz
from tests.fuzz.mutations import EXTREME_FLOATS, EXTREME_INTS, ODD_STRINGS

pytestmark = pytest.mark.fuzz

SHAPES = (
    (ROWS, COLUMNS),
    (COLUMNS, ROWS),
    (ROWS * COLUMNS,),
    (0,),
    (ROWS, COLUMNS, 1),
    (),
    (1, ROWS, COLUMNS),
)
DTYPES = (
    "uint16",
    "int64",
    "int8",
    "uint64",
    "float64",
    "float32",
    "float16",
    "bool",
    "complex128",
    "U4",
    "O",
)


@st.composite
def counts(draw: st.DrawFn) -> Any:
    """Counts as a driver might deliver them: arrays, nested lists, wire bytes, or not numbers at all."""
    kind = draw(st.sampled_from(("array", "wire", "list", "other")))
    if kind == "array":
        dtype = draw(st.sampled_from(DTYPES))
        shape = draw(st.sampled_from(SHAPES))
        if dtype == "O":
            return np.array(
                draw(st.lists(st.sampled_from((1, 2.5, "x", None)), min_size=32, max_size=32)), dtype=object
            ).reshape(ROWS, COLUMNS)
        return draw(hnp.arrays(dtype, shape))
    if kind == "wire":  # 32 little-endian 16-bit counts; any value above 4095 is corrupt
        data = draw(st.binary(min_size=64, max_size=64))
        return np.frombuffer(data, dtype="<u2").reshape(ROWS, COLUMNS)
    if kind == "list":
        cell = st.sampled_from(EXTREME_FLOATS) | st.sampled_from(EXTREME_INTS) | st.integers(0, 4095)
        return [[draw(cell) for _ in range(COLUMNS)] for _ in range(ROWS)]
    return draw(st.sampled_from((None, "frame", b"\x00" * 64, 3.0, {"counts": 1}, [[]])))


timestamps = st.one_of(
    st.floats(),
    st.sampled_from(EXTREME_FLOATS),
    st.sampled_from(EXTREME_INTS),
    st.sampled_from(ODD_STRINGS[:6]),
    st.none(),
    st.just(np.float32(1.5)),
)
thresholds = st.one_of(st.floats(), st.sampled_from((0.0, 0.01, -1.0, math.inf, math.nan, 2**70)))


def test_tactile_frame_ends_in_a_contact_or_one_error_line() -> None:
    def read(case: tuple[Any, Any, Any]) -> None:
        raw, timestamp, threshold = case
        frame = TactileFrame(raw, timestamp)
        frame.contact(threshold_n=threshold)
        frame.contact()

    fuzz("tactile frame", st.tuples(counts(), timestamps, thresholds), read)


def test_tactile_from_forces_ends_in_a_frame_or_one_error_line() -> None:
    forces = st.one_of(
        hnp.arrays("float64", st.sampled_from(SHAPES)),
        st.lists(
            st.lists(st.sampled_from(EXTREME_FLOATS), min_size=COLUMNS, max_size=COLUMNS),
            min_size=ROWS,
            max_size=ROWS,
        ),
    )
    noise = st.one_of(st.just(0.0), st.sampled_from(EXTREME_FLOATS))

    def quantise(case: tuple[Any, float, bool]) -> None:
        values, noise_std_n, with_rng = case
        rng = np.random.default_rng(0) if with_rng else None
        TactileFrame.from_forces(values, 0.0, noise_std_n=noise_std_n, rng=rng).contact()

    fuzz("tactile from forces", st.tuples(forces, noise, st.booleans()), quantise)
