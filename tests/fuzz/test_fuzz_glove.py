"""Fuzz the glove's inputs: pattern and sample CSVs, the serial line protocol, user profiles, calibrations."""

from __future__ import annotations

import functools
import json
import tomllib
from importlib import resources
from pathlib import Path

import numpy as np
import pytest
from hypothesis import strategies as st

from dexskill.devices.glove import (
    CsvGloveSource,
    GloveFeedback,
    GloveSample,
    GloveStalled,
    SerialGloveSource,
    checksum,
    csv_header,
    format_feedback_line,
    format_sample_line,
    parse_feedback_line,
    parse_sample_line,
)
from dexskill.devices.glove_calibration import GloveCalibration
from dexskill.devices.glove_fit import fit_linear, fit_network
from dexskill.devices.glove_patterns import read_patterns_csv, table1_patterns
from dexskill.hands.human import GloveFinger, load_user
from tests.fuzz.harness import fuzz
from tests.fuzz.mutations import (
    CSV_TOKENS,
    csv_rows,
    csv_text,
    encoded,
    json_document,
    mutated_table,
    mutated_tree,
    position,
    toml_document,
    weighted,
)

pytestmark = pytest.mark.fuzz

_GLOVE = resources.files("dexskill.data") / "glove"
PATTERN_COMMENTS, PATTERN_ROWS = csv_rows((_GLOVE / "table1_index.csv").read_text(encoding="utf-8"))
USER = tomllib.loads((_GLOVE / "default-user.toml").read_text(encoding="utf-8"))
USER_WITH_FINGERS = {**USER, "fingers": {"index": {"phalanges_m": [0.044, 0.026, 0.018]}, "thumb": {}}}
USER_VOCABULARY = ("name", "hand_length_m", "fingers", "index", "others", "thumb", "phalanges_m")


def _samples() -> list[GloveSample]:
    angles_deg = np.linspace(0.0, 60.0, 10)
    return [GloveSample(0.01 * k, np.deg2rad(angles_deg + k)) for k in range(5)]


SAMPLE_LINES = [format_sample_line(k, s) for k, s in enumerate(_samples())]
FEEDBACK_LINE = format_feedback_line(7, GloveFeedback(0.0, np.linspace(-0.1, 0.1, 9)))
GLOVE_CSV_ROWS = [csv_header()] + [
    [f"{s.t_s:.6f}", *(f"{v:.4f}" for v in np.rad2deg(s.psi_rad))] for s in _samples()
]


def _bytes_of_table(rows: list[list[str]], comments: tuple[str, ...] | list[str]) -> st.SearchStrategy[bytes]:
    return mutated_table(rows).flatmap(lambda table: encoded(csv_text(table, comments)))


# ---------------------------------------------------------------- the training patterns CSV


def test_pattern_csv_loader_and_linear_fit_end_in_a_result_or_one_error_line(tmp_path: Path) -> None:
    path = tmp_path / "patterns.csv"

    def calibrate(data: bytes) -> None:
        path.write_bytes(data)
        patterns = read_patterns_csv(path, finger=GloveFinger.INDEX)
        fit_linear(patterns, offset=True).apply(patterns.psi_rad)

    fuzz("glove patterns csv", _bytes_of_table(PATTERN_ROWS, PATTERN_COMMENTS), calibrate)


# ---------------------------------------------------------------- the glove samples CSV


def test_glove_csv_source_ends_in_samples_or_one_error_line(tmp_path: Path) -> None:
    path = tmp_path / "glove.csv"

    def play(data: bytes) -> None:
        path.write_bytes(data)
        with CsvGloveSource(path) as source:
            for _ in source:
                pass

    fuzz("glove samples csv", _bytes_of_table(GLOVE_CSV_ROWS, ["# recorded by a test"]), play)


# ---------------------------------------------------------------- the serial line protocol


@st.composite
def mutated_line(draw: st.DrawFn, line: str) -> str:
    """A protocol line with fields deleted, repeated or replaced, the checksum dropped, broken or redone."""
    body, _, given = line.strip().partition("*")
    fields = body.split(",")
    for _ in range(draw(st.integers(0, 3))):
        op = draw(st.sampled_from(("replace", "delete", "repeat", "type", "insert")))
        i = position(draw, len(fields))
        if op == "replace":
            fields[i] = draw(st.sampled_from(CSV_TOKENS) | st.text(max_size=12) | st.floats().map(repr))
        elif op == "delete" and len(fields) > 1:
            del fields[i]
        elif op == "repeat":
            fields.insert(i, fields[i])
        elif op == "type":
            fields[0] = draw(st.sampled_from(("", "g", "F", "G", "GG", "é", "*")))
        else:
            fields.insert(i, draw(st.sampled_from(CSV_TOKENS)))
    body = ",".join(fields)
    tail = weighted(
        draw,
        [
            (3, st.just(f"*{checksum(body)}" if body.isascii() else f"*{given}")),  # past the checksum check
            (1, st.just(f"*{given}")),
            (1, st.just("")),
            (1, st.sampled_from(("*", "*zz", "*0", "**", "*1234", "*" + given.lower()))),
        ],
    )
    end = draw(st.sampled_from(("\r\n", "\n", "", "\r", "\r\r\n")))
    return body + tail + end


def test_sample_line_parser_ends_in_a_sample_or_one_error_line() -> None:
    lines = st.sampled_from(SAMPLE_LINES).flatmap(mutated_line)
    fuzz("glove sample line", lines, parse_sample_line)


def test_feedback_line_parser_ends_in_torques_or_one_error_line() -> None:
    fuzz("glove feedback line", mutated_line(FEEDBACK_LINE), parse_feedback_line)


class _Port:
    """A stand-in for ``serial.Serial`` that holds a fixed byte stream."""

    port = "fuzz"

    def __init__(self, data: bytes) -> None:
        self._data = data

    @property
    def in_waiting(self) -> int:
        return len(self._data)

    def read(self, n: int) -> bytes:
        chunk, self._data = self._data[:n], self._data[n:]
        return chunk

    def write(self, data: bytes) -> int:
        return len(data)

    def close(self) -> None:
        pass


@st.composite
def serial_streams(draw: st.DrawFn) -> bytes:
    """Lines of the protocol, some mutated, some not ASCII, with random bytes between them."""
    parts = []
    for _ in range(draw(st.integers(0, 8))):
        kind = weighted(draw, [(3, st.just("line")), (3, st.just("mutated")), (1, st.just("bytes"))])
        if kind == "line":
            parts.append(draw(st.sampled_from(SAMPLE_LINES)).encode("ascii"))
        elif kind == "mutated":
            text = draw(st.sampled_from(SAMPLE_LINES).flatmap(mutated_line))
            parts.append(text.encode("utf-8") if draw(st.booleans()) else text.encode("latin-1", "replace"))
        else:
            parts.append(draw(st.binary(max_size=64)))
    return b"".join(parts)


def test_serial_source_ends_in_samples_or_one_error_line() -> None:
    def stream(data: bytes) -> None:
        port = _Port(data)
        with SerialGloveSource(port, timeout_s=0.005, max_bad_lines=3) as source:
            try:
                while True:
                    source.read()
            except GloveStalled as exc:
                if port.in_waiting:  # stalled on garbage before the end: the error is the verdict
                    raise
                # The end of the stream reads as a glove that went quiet: still one line.
                assert str(exc).strip() and "\n" not in str(exc)

    fuzz("glove serial stream", serial_streams(), stream)


# ---------------------------------------------------------------- the user profile TOML


def test_user_profile_loader_ends_in_a_profile_or_one_error_line(tmp_path: Path) -> None:
    path = tmp_path / "user.toml"

    def profile(data: bytes) -> None:
        path.write_bytes(data)
        user = load_user(path)
        for finger in GloveFinger:
            user.chain(finger).fk(np.zeros(3))

    trees = st.sampled_from((USER, USER_WITH_FINGERS)).flatmap(lambda t: mutated_tree(t, USER_VOCABULARY))
    fuzz("user profile toml", trees.flatmap(lambda t: encoded(toml_document(t))), profile)


# ---------------------------------------------------------------- the calibration JSON


@functools.cache
def _calibration() -> dict[str, object]:
    """A calibration file as parsed JSON: a network for the index finger, an affine fit for the thumb."""
    patterns = table1_patterns()
    network = fit_network(patterns, alpha=0.01, restarts=1)
    thumb = fit_linear(patterns, offset=True)
    thumb_doc = thumb.to_dict() | {"finger": GloveFinger.THUMB.value}
    doc = json.loads(GloveCalibration("fuzz", {GloveFinger.INDEX: network}).to_json())
    doc["fingers"]["thumb"] = thumb_doc
    return doc


def test_calibration_loader_ends_in_a_calibration_or_one_error_line(tmp_path: Path) -> None:
    path = tmp_path / "fuzz.glove.json"
    sample = _samples()[2]

    def apply(data: bytes) -> None:
        path.write_bytes(data)
        calibration = GloveCalibration.load(path)
        for finger in calibration.fingers.values():
            finger.apply(sample.psi_rad[:2])

    base = _calibration()
    files = mutated_tree(base, ("format", "version", "fingers", "index", "thumb", "model", "finger")).flatmap(
        lambda tree: encoded(json_document(tree))
    )
    fuzz("glove calibration json", files, apply)
