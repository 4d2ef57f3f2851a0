"""docs/transfer.md's "Another object": the rolls and the grasp-and-lift on random cylinders of another size.

Each user demonstrates each script on their own hand (kept in ``--cache``, as
``transfer_table.py`` does); each skill is planned for the Allegro and run on two cylinders
of the random family (``random_object(default_rng([seed, i]), shape=CYLINDER)``): the first
of them ×1.1–1.2 the roller's 60 mm, and the first ×0.8–0.9. One JSON line per run, then a
table. A roll's *turn* is the object's rotation about the palm's y axis (the roll's axis)
from where the grasp took it to the last carried sample, against the plan's over the same
span; a lift is judged by the object's rise in the palm against the plan's
(:func:`lift_figures`).

    python bench/transfer_other_objects.py [--seed 0] [--users 5] [--object-seed 7]
        [--skills rotate-ccw,rotate-cw,grasp-and-lift] [--cache DIR]
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
from pathlib import Path
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np

from dexskill.hands import ALLEGRO
from dexskill.sim.objects import ObjectSpec, Shape
from dexskill.sim.random_objects import random_object
from dexskill.skills import skill_object, transfer
from dexskill.skills.execute import execute
from dexskill.skills.other_object import lift_figures, turn_figures
from transfer_table import skill_of, span

ROLLER_ACROSS_M = 0.06
"""The starter rolls' roller is 60 mm across."""

BANDS = (("cyl-1", 1.1, 1.2), ("cyl-2", 0.8, 0.9))
"""Each cylinder's name and its band of sizes against the roller's [-]."""


def cylinders(seed: int) -> list[ObjectSpec]:
    """The first random cylinder of ``seed`` in each band of :data:`BANDS`."""
    out = []
    for name, lo, hi in BANDS:
        for i in range(200):
            spec = random_object(np.random.default_rng([seed, i]), shape=Shape.CYLINDER, name=name)
            assert spec.radius is not None
            if lo <= 2 * spec.radius / ROLLER_ACROSS_M <= hi:
                out.append(spec)
                break
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--users", type=int, default=5)
    parser.add_argument("--first-user", type=int, default=0)
    parser.add_argument("--object-seed", type=int, default=7)
    parser.add_argument("--objects", default="cyl-1,cyl-2", help="of own (the skill's), cyl-1, cyl-2")
    parser.add_argument("--skills", default="rotate-ccw,rotate-cw,grasp-and-lift")
    parser.add_argument("--cache", type=Path, default=None)
    args = parser.parse_args()
    cache = args.cache or Path(tempfile.mkdtemp(prefix="transfer-other-"))
    cache.mkdir(parents=True, exist_ok=True)
    specs = [s for s in cylinders(args.object_seed) if s.name in args.objects.split(",")]
    for spec in specs:
        assert spec.radius is not None
        print(
            f"# {spec.name}: ×{2 * spec.radius / ROLLER_ACROSS_M:.3f}, {spec.mass_kg:.3f} kg, "
            f"μ {spec.friction:.2f}, {spec.height} m long",
            flush=True,
        )
    rows: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for name in args.skills.split(","):
        for index in range(args.first_user, args.users):
            skill = skill_of(name, index, seed=args.seed, users=args.users, cache=cache)
            own = [skill_object(skill)] if "own" in args.objects.split(",") else []
            for spec in own + specs:
                plan = transfer(skill, ALLEGRO, spec=spec)
                doc: dict[str, Any] = {"skill": name, "user": index, "object": spec.name}
                if not plan.feasible:
                    doc.update(completed=False, reason=plan.reason)
                else:
                    result = execute(plan)
                    doc.update(
                        {
                            k: result.to_json()[k]
                            for k in (
                                "completed",
                                "reason",
                                "position_rms_mm",
                                "rotation_rms_deg",
                                "force_error_rms_n",
                            )
                        }
                    )
                    if name.startswith("rotate"):
                        doc.update(turn_figures(plan, result).to_json())
                        b = int(
                            np.flatnonzero(result.judged)[-1]
                        )  # the older measure: from the start, unsigned
                        doc["turn_ratio_from_start"] = round(
                            float(result.rotation_deg[b] / result.planned_rotation_deg[b]), 4
                        )
                    else:
                        doc.update(lift_figures(plan, result).to_json())
                print(json.dumps(doc), flush=True)
                rows.setdefault((name, spec.name), []).append(doc)
    print(
        "\n| skill | object | completed | turn / planned | within 10 % | end height − planned [mm] "
        "| motion RMS [mm] |"
    )
    print("|---|---|---|---|---|---|---|")
    for (name, obj), docs in rows.items():
        done = [d for d in docs if d["completed"]]
        ratio = span([d["turn_ratio"] for d in done if "turn_ratio" in d], 3)
        height = span([d["end_error_mm"] for d in done if "end_error_mm" in d], 2)
        within = sum(bool(d.get("within")) for d in done)
        motion = span([d["position_rms_mm"] for d in done], 2)
        print(
            f"| {name} | {obj} | {len(done)}/{len(docs)} | {ratio} | {within}/{len(docs)} | {height} "
            f"| {motion} |"
        )


if __name__ == "__main__":
    main()
