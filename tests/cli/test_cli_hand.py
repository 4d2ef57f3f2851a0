"""``dexskill hand check`` and ``rotate --hand``: emulated devices found, bad configurations in one line."""

from __future__ import annotations

import contextlib
import json
from types import SimpleNamespace

import can
import numpy as np
import pytest

from dexskill.devices import bring_up
from dexskill.devices.allegro_can import AllegroCanConfig, ClockMode
from dexskill.experiments.grasp_setups import planned_setup
from dexskill.hands.allegro import HOME_POSE
from dexskill.sim import load_object
from dexskill.sim.emulators import AllegroEmulator, EmulatedRig, WtsEmulator, hardware_rig
from tests.cli.runner import run, run_process

FINGERS = ("index", "middle", "ring", "thumb")


@contextlib.contextmanager
def emulated_hardware(tags=FINGERS):
    """A streaming CAN emulator on a virtual channel and four pads on ptys."""
    open_hand = SimpleNamespace(
        q_preshape=HOME_POSE, object_pos=np.zeros(3), object_quat=np.array([1.0, 0, 0, 0])
    )
    world = EmulatedRig().world(open_hand, None, seed=0)
    channel = "dexskill-cli-hand"
    hand = AllegroEmulator(world, can.Bus(interface="virtual", channel=channel), paced=True)
    pads = [WtsEmulator(tag) for tag in tags]
    for p in pads:
        p.publish(np.zeros((8, 4)), 0)  # what a pad sends first when its stream starts
    hand.start()
    try:
        yield f"virtual:{channel}", [p.port for p in pads], world
    finally:
        hand.stop()
        for p in pads:
            p.close()


def test_check_finds_the_hand_and_the_pads_and_moves_nothing():
    with emulated_hardware() as (channel, ports, world):
        q_before = world.joint_positions()
        result = run("hand", "check", "--can", channel, "--tactile", ",".join(ports), "--json")
        assert result.returncode == 0, result.stderr
        devices = json.loads(result.stdout)["devices"]
        assert [d["device"] for d in devices] == [f"WTS-FT {f}" for f in FINGERS] + ["Allegro hand"]
        assert [d["port"] for d in devices[:4]] == ports
        assert devices[4]["identity"].startswith("v4, hw 4")
        # Without --move the hand is sent zero torque only: it hangs as gravity lets it, no target is chased.
        assert json.loads(result.stdout)["moved_error_rad"] is None
        assert world.joint_positions().shape == q_before.shape


def test_check_move_bends_each_finger_s_proximal_joint_and_back(monkeypatch):
    # In lock step with the emulator, which steps once per torque set: this machine's load is no fault.
    monkeypatch.setattr(bring_up, "CHECK_DRIVER", AllegroCanConfig(clock=ClockMode.LOCKSTEP))
    world = EmulatedRig().world(
        SimpleNamespace(q_preshape=HOME_POSE, object_pos=np.zeros(3), object_quat=np.array([1.0, 0, 0, 0])),
        None,
        seed=0,
    )
    proximal: list[np.ndarray] = []
    hand = AllegroEmulator(
        world,
        can.Bus(interface="virtual", channel="dexskill-cli-move"),
        after_step=lambda w: proximal.append(w.joint_positions()[1::4]),
    )
    hand.start()
    try:
        result = run("hand", "check", "--can", "virtual:dexskill-cli-move", "--move", "--json")
    finally:
        hand.stop()
    assert result.returncode == 0, result.stderr
    q = np.array(proximal)
    # The world's own joints: each proximal joint went MOVE_RAD out and came back, no other finger's lagging.
    bend = q.max(axis=0) - q[0]
    assert np.all(bend > 0.8 * bring_up.MOVE_RAD) and np.all(bend < 1.3 * bring_up.MOVE_RAD)
    assert np.max(np.abs(q[-1] - q[0])) < 0.2 * bring_up.MOVE_RAD
    # What the command reports is what the world did at the turning point, to the encoder's resolution.
    moved = json.loads(result.stdout)["moved_error_rad"]
    assert 0 <= moved < 0.2 * bring_up.MOVE_RAD


SHORT_PROTOCOL = """
[[phase]]
direction = "cw"
until = "iterations"
iterations = 12
[[phase]]
direction = "ccw"
until = "iterations"
iterations = 12
"""


@pytest.mark.slow
def test_rotate_on_the_real_drivers_path_runs_the_experiment_against_the_emulator(monkeypatch, tmp_path):
    # can:virtual:NAME is the path of a real hand: the devices are checked, the real drivers connect and a
    # twin world follows the measured joints for the metrics. The emulator's world stands for the hand.
    monkeypatch.setattr(hardware_rig, "HARDWARE_DRIVER", AllegroCanConfig(clock=ClockMode.LOCKSTEP))
    protocol = tmp_path / "short.toml"
    protocol.write_text(SHORT_PROTOCOL)
    spec = load_object("bottle")
    setup, _ = planned_setup(spec, force_n=5.0)  # where the run puts it: the "person" holds it there
    rig = EmulatedRig()
    world = rig.world(setup, spec, seed=0)
    with rig.serve(world, channel="dexskill-cli-rotate", hand_over_n=4.5) as served:
        hardware = run(
            "rotate", "--object", "bottle", "--protocol", str(protocol), "--json",
            "--hand", "can:virtual:dexskill-cli-rotate", "--tactile", ",".join(p.port for p in served.pads),
        )  # fmt: skip
    direct = run("rotate", "--object", "bottle", "--protocol", str(protocol), "--json")
    assert hardware.returncode == direct.returncode == 0, hardware.stderr
    ours, theirs = json.loads(hardware.stdout), json.loads(direct.stdout)
    assert set(ours) == set(theirs) and not ours["dropped"]
    assert [p["direction"] for p in ours["phases"]] == ["cw", "ccw"]
    # The controller's estimate, from the real sensors, turns the commanded way. (The twin's "true" angle
    # is a model of a hand that has no truth: docs/hardware.md says how far it strays.)
    for phase, sign in zip(ours["phases"], (-1, 1), strict=True):
        assert sign * phase["estimated_rotation_deg"] > 2
    assert np.isfinite([p["rotation_deg"] for p in ours["phases"]]).all()


@pytest.mark.parametrize(
    ("tags", "message"),
    [
        (("index", "ring", "middle", "thumb"), "is the ring fingertip, given in the middle's place"),
        (("index", "middle", "ring", "pinky"), "device tag 'pinky' names no finger"),
    ],
)
def test_pads_out_of_order_or_unknown_are_one_line(tags, message):
    with emulated_hardware(tags) as (_, ports, _):
        result = run("hand", "check", "--tactile", ",".join(ports))
    assert result.returncode == 2
    assert message in result.stderr and len(result.stderr.strip().splitlines()) == 1


def test_a_port_that_is_not_a_wts_ft_is_one_line(tmp_path):
    not_a_port = tmp_path / "ttyNothing"
    not_a_port.write_text("")
    result = run("hand", "check", "--tactile", f"{not_a_port},b,c,d")
    assert result.returncode == 2
    assert f"tactile port '{not_a_port}'" in result.stderr and len(result.stderr.strip().splitlines()) == 1


def test_no_such_can_channel_exits_2_in_one_line_from_the_command():
    result = run_process("hand", "check", "--can", "nosuchcan7")
    assert result.returncode == 2, result.stderr
    assert "no such CAN channel 'nosuchcan7' (interface socketcan)" in result.stderr
    assert "Traceback" not in result.stderr and len(result.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (
            ("--hand", "emulated-can", "--tactile", "sim"),
            "allowed pairs are sim + sim, emulated-can + emulated",
        ),
        (("--hand", "can:nosuchcan7", "--tactile", "a,b,c,d"), "tactile port 'a' cannot be opened"),
        (
            ("--hand", "can:nosuchcan7", "--tactile", "a,b"),
            "give 4 ports, comma-separated, in the order index",
        ),
        (
            ("--hand", "can:bogus:x", "--tactile", "a,b,c,d"),
            "interface 'bogus' is unknown; allowed: socketcan",
        ),
    ],
)
def test_rotate_refuses_a_bad_hardware_choice_in_one_line(args, message):
    result = run("rotate", "--object", "bottle", *args)
    assert result.returncode == 2
    assert message in result.stderr and len(result.stderr.strip().splitlines()) == 1


@pytest.mark.slow
def test_rotate_on_the_emulators_from_the_command_line():
    direct = run("rotate", "--object", "bottle", "--json")
    emulated = run(
        "rotate", "--object", "bottle", "--hand", "emulated-can", "--tactile", "emulated", "--json"
    )
    assert direct.returncode == emulated.returncode == 0, emulated.stderr
    turns = [[p["rotation_deg"] for p in json.loads(r.stdout)["phases"]] for r in (direct, emulated)]
    assert np.max(np.abs(np.subtract(*turns))) <= 3.0
