"""Every package's public surface names things that exist."""

import importlib
import subprocess
import sys

import pytest

PACKAGES = [
    "dexskill.core",
    "dexskill.grasp",
    "dexskill.hands",
    "dexskill.devices",
    "dexskill.sim",
    "dexskill.control",
    "dexskill.experiments",
    "dexskill.skills",
    "dexskill.viewer",
    "dexskill.cli",
]


@pytest.mark.parametrize("name", PACKAGES)
def test_every_exported_name_resolves(name: str) -> None:
    module = importlib.import_module(name)
    exported = module.__all__
    assert exported, f"{name} exports nothing"
    missing = [n for n in exported if not hasattr(module, n)]
    assert missing == []
    assert len(set(exported)) == len(exported)


def test_a_sweep_worker_imports_only_the_rotation_run() -> None:
    """``dexskill.experiments`` imports its names on first use, so a worker skips the rest."""
    code = (
        "import sys, dexskill.experiments.sweep_episode;"
        "print(' '.join(m for m in sys.modules if m.startswith('dexskill.experiments.')))"
    )
    loaded = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout.split()
    assert "dexskill.experiments.inhand_rotation" in loaded
    for heavy in ("acquisition", "pen", "rotation_plot", "sweep_report", "allegro_mapping"):
        assert f"dexskill.experiments.{heavy}" not in loaded
