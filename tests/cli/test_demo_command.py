"""`make demo`'s own command line, run as the Makefile writes it (a fresh clone ran it into a refusal)."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def demo_command() -> str:
    """The recipe line of the Makefile's demo target that runs dexskill."""
    recipe = re.search(r"^demo:.*\n((?:\t.*\n)+)", (ROOT / "Makefile").read_text(), re.MULTILINE)
    assert recipe is not None, "no demo target in the Makefile"
    lines = [line.strip() for line in recipe.group(1).splitlines() if "dexskill" in line]
    assert len(lines) == 1, lines
    return lines[0]


def test_the_demo_command_runs_twice_into_the_same_folder(tmp_path: Path) -> None:
    dexskill = str(Path(sys.executable).with_name("dexskill"))
    command = demo_command().replace("$(BIN)/dexskill", dexskill)
    command = re.sub(r"(?<![\w/-])out(?=[/ ]|$)", str(tmp_path / "out"), command)
    command += " --no-video"  # the filming is the renderer tests' business; keep this one short
    (tmp_path / "out").mkdir()
    for _ in range(2):  # make demo twice in a row works too
        proc = subprocess.run(
            ["bash", "-c", command], capture_output=True, text=True, timeout=300, check=False
        )
        assert proc.returncode == 0, proc.stderr
        summary = json.loads((tmp_path / "out" / "summary.json").read_text())
        assert summary and (tmp_path / "out" / "metrics.json").is_file()
        assert (tmp_path / "out" / "recording.h5").is_file()
