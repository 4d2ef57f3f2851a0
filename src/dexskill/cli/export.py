"""``dexskill export``: a recording for the ROS 2 and Foxglove world (MCAP)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from dexskill.cli.output import JsonOpt, err, note_saved, print_json
from dexskill.core.errors import ConfigError
from dexskill.core.io import output_file


def export(
    recording: Annotated[Path, typer.Argument(help="The HDF5 recording (rotate --out writes recording.h5).")],
    mcap: Annotated[
        Path | None, typer.Option("--mcap", help="Write this MCAP file (Foxglove opens it).")
    ] = None,
    episode: Annotated[str | None, typer.Option(help="The episode; the first when not given.")] = None,
    overwrite: Annotated[bool, typer.Option(help="Replace an existing --mcap file.")] = False,
    json_out: JsonOpt = False,
) -> None:
    """Write one episode as MCAP: joint states, tactile frames, contact wrenches, the object's tf."""
    if mcap is None:
        raise ConfigError("give --mcap OUT.mcap (the only export so far)")
    if mcap.exists() and not overwrite:
        raise ConfigError(f"--mcap {mcap} exists; pass --overwrite to replace it")
    output_file(mcap, what="MCAP file", reads={"recording": recording})
    from dexskill.sim.mcap_export import export_mcap  # mcap_ros2 is slow to import: only for this command

    result = export_mcap(recording, mcap, episode=episode)
    note_saved(mcap)
    if json_out:
        print_json(result.to_json())
        return
    total = sum(result.messages.values())
    err.print(f"{result.episode}: {total} messages on {len(result.messages)} channels → {mcap}")
