"""After the balanced closing (`Closing.SENSED_NORMAL`) the first turn starts.

Before the thumb read its cut patch at the outermost column, the balance left the flat jar's index
at 2.6 N and the first clockwise phase ended at once at the weak grip (−0.6°); the controller now
also settles the leading fingers at their targets before each direction's first turn."""

from __future__ import annotations

from dexskill.control import Closing, Direction, Phase
from dexskill.experiments.inhand_rotation import BALANCED_SETTLE_ITERATIONS, RotationOptions, run_rotation
from dexskill.experiments.rotation_run import PhaseLimit
from dexskill.sim import load_object

CLOCKWISE = (Phase(Direction.CW, iterations=30),)


def test_the_flat_jar_turns_after_the_balanced_closing() -> None:
    spec = load_object("flat-jar")
    options = RotationOptions(protocol=CLOCKWISE, statics_floor=False).with_closing(Closing.SENSED_NORMAL)
    assert options.controller.settle_iterations == BALANCED_SETTLE_ITERATIONS
    run = run_rotation(spec, options)
    (phase,) = run.phases
    assert not run.dropped
    assert phase.limit is not PhaseLimit.WEAK_GRIP
    assert phase.rotation_deg < -10.0


def test_the_default_closing_leaves_the_controller_as_it_is() -> None:
    options = RotationOptions().with_closing(Closing.TOWARDS_THUMB)
    assert options.controller == RotationOptions().controller
    assert options.grasp.closing is Closing.TOWARDS_THUMB
