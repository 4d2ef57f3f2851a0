"""The Allegro v4 frames: ids and scales against the reference's table, round trips, the legacy refusal."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from dexskill.core.errors import ConfigError, DeviceError
from dexskill.devices import allegro_protocol as proto


def test_ids_are_the_reference_table():
    # allegro-hand.md §3.1: on-wire ids of device 0.
    assert proto.arbitration_id(proto.MSG_SERVO_ON) == 0x100
    assert proto.arbitration_id(proto.MSG_SERVO_OFF) == 0x104
    assert [proto.arbitration_id(proto.MSG_TORQUE + f) for f in range(4)] == [0x180, 0x184, 0x188, 0x18C]
    assert [proto.arbitration_id(proto.MSG_POSITION + f) for f in range(4)] == [0x080, 0x084, 0x088, 0x08C]
    assert proto.arbitration_id(proto.MSG_SET_PERIOD) == 0x204
    assert proto.arbitration_id(proto.MSG_HAND_INFO) == 0x200
    assert proto.message_of(0x18D) == (0x63, 1)


def test_angle_scale_is_the_drivers():
    # rad = int16 × (333.3/65536) × π/180; 0x4000 counts is a quarter of the ±166.65° span.
    assert proto.decode_counts(b"\x00\x40\x00\x00\x00\x00\x00\x00")[0] * proto.RAD_PER_COUNT == pytest.approx(
        np.radians(333.3 / 4)
    )


@given(st.lists(st.floats(-2.8, 2.8), min_size=4, max_size=4))
def test_positions_round_trip_within_half_a_count(q):
    counts = proto.positions_to_counts(np.array(q))
    back = proto.decode_counts(proto.encode_counts(counts)) * proto.RAD_PER_COUNT
    assert np.all(np.abs(back - q) <= proto.RAD_PER_COUNT / 2 + 1e-12)


def test_torques_are_clamped_per_joint_and_little_endian():
    limits = proto.V4_PWM_LIMITS
    counts = proto.torques_to_counts(np.full(16, 5.0), limits)
    assert np.array_equal(counts, limits.astype(int))
    assert proto.encode_counts(np.array([1200, -1, 0, 2])) == b"\xb0\x04\xff\xff\x00\x00\x02\x00"


def test_hand_info_round_trip():
    info = proto.HandInfo(4, 0x0104, True, 41, True, False, True)
    assert proto.HandInfo.from_bytes(info.to_bytes()) == info
    with pytest.raises(DeviceError, match="at least 7 bytes"):
        proto.HandInfo.from_bytes(b"\x00")


@pytest.mark.parametrize("name", ["v2", "v3"])
def test_legacy_protocol_is_refused_with_what_is_allowed(name):
    with pytest.raises(ConfigError, match=rf"protocol '{name}'.*allowed: 'v4'"):
        proto.check_protocol(name)
    with pytest.raises(ConfigError, match="unknown; allowed: 'v4'"):
        proto.check_protocol("v5")
