"""``dexskill retarget``: human hand poses (a CSV of joint angles) → Allegro joints (a CSV)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import numpy as np
import typer

from dexskill.cli.output import JsonOpt, err, note_saved, print_json, progress
from dexskill.core.errors import ConfigError
from dexskill.core.io import output_file
from dexskill.hands.human import default_user, load_user
from dexskill.hands.retarget import ALLEGRO_JOINT_COLUMNS, HUMAN_POSE_COLUMNS, Retargeter, RetargetResult
from dexskill.hands.retarget_csv import read_poses_csv, write_joints_csv

HANDS = ("allegro",)
"""The robot hands a pose can be retargeted to."""

_CHUNK = 2000
"""Poses per progress-bar update."""


def retarget(
    input_csv: Annotated[
        Path,
        typer.Option(
            "--input",
            help="POSES.csv: a header naming the 10 human angles [rad] ("
            + ", ".join(HUMAN_POSE_COLUMNS)
            + "), one pose per row in time order; other columns are ignored.",
        ),
    ],
    output_csv: Annotated[
        Path,
        typer.Option(
            "--output", help="Q.csv to write: the 16 Allegro joints [rad] (index_q0_rad … thumb_q3_rad)."
        ),
    ],
    hand: Annotated[str, typer.Option(help=f"The robot hand: {', '.join(HANDS)}.")] = "allegro",
    user: Annotated[
        Path | None,
        typer.Option(help="The operator's profile (TOML or a shipped name); sets the hand-size scale."),
    ] = None,
    json_out: JsonOpt = False,
) -> None:
    """Retarget human hand poses onto a robot hand, frame by frame, each warm-started from the last.

    The Allegro's 4 fingertips and its 3 finger-to-thumb vectors are matched to the human ones
    scaled by the hand sizes, within the joint limits (docs/retargeting.md).
    """
    if hand not in HANDS:
        raise ConfigError(f"--hand {hand!r}: use one of {', '.join(HANDS)}")
    output_file(output_csv, what="--output", reads={"--input": input_csv, "--user": user})
    poses = read_poses_csv(input_csv)
    retargeter = Retargeter(default_user() if user is None else load_user(user))
    parts: list[RetargetResult] = []
    q_last = None
    with progress(quiet=json_out) as bar:
        task = bar.add_task("retargeting", total=len(poses))
        for start in range(0, len(poses), _CHUNK):
            part = retargeter.sequence(poses[start : start + _CHUNK], q_last)
            parts.append(part)
            q_last = part.q_rad[-1]
            bar.update(task, advance=len(part))
    q = np.concatenate([p.q_rad for p in parts])
    write_joints_csv(output_csv, q)
    note_saved(output_csv)
    result = RetargetResult(
        q_rad=q,
        vector_error_m=np.concatenate([p.vector_error_m for p in parts]),
        tip_error_m=np.concatenate([p.tip_error_m for p in parts]),
        iterations=np.concatenate([p.iterations for p in parts]),
        converged=np.concatenate([p.converged for p in parts]),
        scale=retargeter.s,
    )
    if json_out:
        print_json({"input": str(input_csv), "output": str(output_csv), "hand": hand, **result.to_json()})
    else:
        summary = result.to_json()
        mean_mm, p95_mm = summary["vector_error_mean_mm"], summary["vector_error_p95_mm"]
        err.print(
            f"{len(q)} poses → {output_csv} ({len(ALLEGRO_JOINT_COLUMNS)} joints); scale {retargeter.s:.3f}; "
            f"vector error mean {mean_mm:.1f} mm, p95 {p95_mm:.1f} mm",
            soft_wrap=True,
        )
