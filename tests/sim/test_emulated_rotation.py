"""Seed 001's rotation on the byte-level emulators: the same controller, the CAN bus and four ptys between.

The emulated run's world is driven by torque (the PC's PID at 333 Hz), the
direct run's by MuJoCo's position servo: the turns agree within 3° (issue 20).
Faults: 10 % frame loss is ridden out; an unplugged pad is a named error, and
the recording keeps what came before it.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest

from dexskill.devices.wts_ft import SensorUnplugged
from dexskill.experiments.inhand_rotation import run_rotation
from dexskill.sim import Recorder, load_object, shipped_objects
from dexskill.sim.emulators import BusFaults, EmulatedRig
from dexskill.sim.recording_reader import inspect_recording


@functools.cache
def _direct(name: str):
    return run_rotation(load_object(name))


def _turns(run) -> np.ndarray:
    return np.array([p.end_angle_rad - p.start_angle_rad for p in run.phases])


@pytest.mark.slow
@pytest.mark.parametrize("name", shipped_objects())
def test_the_rotation_on_the_emulators_turns_as_the_direct_simulation(name):
    direct = _direct(name)
    emulated = run_rotation(load_object(name), backend=EmulatedRig())
    assert not emulated.dropped and not direct.dropped
    assert [p.direction for p in emulated.phases] == [p.direction for p in direct.phases]
    assert np.max(np.abs(np.degrees(_turns(emulated) - _turns(direct)))) <= 3.0
    assert min(abs(np.degrees(_turns(direct)))) > 10  # it did turn: the comparison means something


def test_ten_percent_frame_loss_completes_the_run():
    direct = _direct("bottle")
    lossy = run_rotation(load_object("bottle"), backend=EmulatedRig(faults=BusFaults(drop_probability=0.1)))
    assert not lossy.dropped
    assert np.max(np.abs(np.degrees(_turns(lossy) - _turns(direct)))) <= 3.0


def test_an_unplugged_pad_ends_the_run_with_its_name_and_keeps_the_recording(tmp_path):
    path = tmp_path / "run.h5"
    rig = EmulatedRig(faults=BusFaults(unplug_after_s=0.5, unplug_finger=1))
    with Recorder(path, mode="w") as recorder:

        def prepare(world):
            recorder.begin_episode("unplugged", attrs=world.episode_attrs())
            world.attach_recorder(recorder)

        with pytest.raises(SensorUnplugged, match=r"WTS-FT /dev/pts/\d+ \(middle\)"):
            run_rotation(load_object("bottle"), prepare=prepare, backend=rig)
    (episode,) = inspect_recording(path).episodes
    # Every period up to the unplugging was written: 0.5 s at 3 ms.
    assert episode.n_steps >= round(0.5 / 0.003)
