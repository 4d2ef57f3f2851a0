"""``dexskill plan-grasp``: the initial tripod for any object, with its figures and a picture."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from dexskill.cli.output import JsonOpt, err, note_saved, print_json
from dexskill.control import FORCE_RANGE_N
from dexskill.core.config import as_float, as_int
from dexskill.core.errors import GraspError
from dexskill.core.io import output_file
from dexskill.experiments.grasp_setups import TurnsBothWays
from dexskill.planning import plan_grasp
from dexskill.sim import load_object


def plan_grasp_command(
    object_name: Annotated[
        str, typer.Option("--object", help="A shipped object's name or an object TOML file.")
    ],
    force: Annotated[float, typer.Option(help="F_d of index and middle [N], in 0.5…10.")] = 5.0,
    seed: Annotated[int, typer.Option(help="Seed of the placement sampling.")] = 0,
    no_cache: Annotated[
        bool, typer.Option("--no-cache", help="Plan again even if a plan is cached.")
    ] = False,
    plot: Annotated[
        Path | None, typer.Option(help="Draw the hand, the object and the contacts into this PNG.")
    ] = None,
    json_out: JsonOpt = False,
) -> None:
    """Plan where the object goes in the hand and the open tripod round it.

    The planner samples placements of the object across the fingers, refines the
    best by the hand's reach, the pads' sensing areas, clearance, force closure and
    the statics floor at F_d, and tries the best few in the simulated world: a
    tripod must hold the object 3 s, and one that also turns it 10° each way is
    preferred (the plan `sim grasp` and `rotate` use). An object no tripod can hold
    exits 2 with the reason.
    """
    low, high = FORCE_RANGE_N
    force = as_float(force, "--force", minimum=low, maximum=high, unit="N")
    seed = as_int(seed, "--seed", minimum=0, maximum=2**32 - 1)
    spec = load_object(object_name)
    plot_path = output_file(plot, what="plot") if plot is not None else None
    plan = plan_grasp(
        spec,
        force_n=force,
        seed=seed,
        use_cache=not no_cache,
        accept=TurnsBothWays(spec),
        progress=None if json_out else err.print,
    )
    if plot_path is not None and plan.setup is not None:
        from dexskill.planning.plot import plot_plan  # deferred: matplotlib

        plot_plan(spec, plan, plot_path)
        note_saved(plot_path)
    if json_out:
        print_json(plan.to_json())
    if not plan.feasible:
        raise GraspError(f"{spec.where}: the hand cannot hold it: {plan.reason}")
    if not json_out:
        err.print(
            f"{spec.name}: planned in {plan.seconds:.1f} s{' (cached)' if plan.cached else ''}; "
            f"ε {plan.epsilon:.3f}, statics floor {plan.statics_floor_n:.2f} N at F_d {force:g} N, "
            f"thumb carries {plan.thumb_force_n:.1f} N"
        )
        for c in plan.contacts:
            across, along = c.pad_offset_m * 1000.0
            err.print(f"  {c.finger.label:6s} contact {across:+.1f} mm across, {along:+.1f} mm along its pad")
        if plot_path is not None:
            err.print(f"plot: {plot_path}")
