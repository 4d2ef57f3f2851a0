"""Starter script: grasp-and-lift on the operator's own hand (the acquisition task of that name)."""

from __future__ import annotations

from dexskill.experiments.acquisition import get_task
from dexskill.hands import HandModel
from dexskill.skills.model import ContactState
from dexskill.skills.starter import ExpectedPhase, StarterScript, starter_script


@starter_script
def grasp_and_lift() -> StarterScript:
    """Close the tripod on the bottle, then hold it when its support goes."""

    def expected(hand: HandModel) -> tuple[ExpectedPhase, ...]:
        del hand
        grip = {f: ContactState.FIXED for f in ("index", "middle", "ring", "thumb")}
        return (ExpectedPhase(0.0, {}), ExpectedPhase(1.15, grip))

    return StarterScript(
        "grasp-and-lift",
        lambda hand: get_task("grasp-and-lift"),
        expected,
        {"task": "grasp-and-lift"},
    )
