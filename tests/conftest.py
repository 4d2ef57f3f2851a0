"""Test-wide setup: headless rendering must be chosen before MuJoCo is imported."""

import os
import tempfile
from collections.abc import Iterator

if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
    os.environ["MUJOCO_GL"] = "egl"

import pytest
from hypothesis import settings

# The suite draws the same examples on every run and machine, so that CI's verdict does not
# depend on luck, and a loaded 2-core runner does not trip hypothesis's per-example deadline.
# Set DEXSKILL_HYPOTHESIS=explore for fresh random examples (make fuzz explores too).
settings.register_profile("ci", derandomize=True, deadline=None, print_blob=True)
settings.register_profile("explore", deadline=None, print_blob=True)
settings.load_profile(os.environ.get("DEXSKILL_HYPOTHESIS", "ci"))

# Grasp plans are cached by the object's content: the suite plans into a cache of its own (the
# command-line tests' subprocesses inherit it), so a user's cache neither serves nor receives them.
os.environ["DEXSKILL_CACHE"] = tempfile.mkdtemp(prefix="dexskill-test-cache-")


@pytest.fixture(scope="module")
def shared_calibrations() -> Iterator[None]:
    """For a module: emulated users' calibration sessions fitted once per run (tests/calibrations.py)."""
    from tests.calibrations import calibrations_shared

    with calibrations_shared():
        yield
