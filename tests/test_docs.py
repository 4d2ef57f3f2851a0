"""The documentation: the site builds without a warning, and every public name says what it is."""

from __future__ import annotations

import importlib
import inspect
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ["core", "grasp", "hands", "devices", "sim", "control", "experiments", "cli"]


@pytest.mark.parametrize("package", PACKAGES)
def test_every_public_function_and_class_has_its_own_docstring(package: str) -> None:
    module = importlib.import_module(f"dexskill.{package}")
    missing = []
    for name in getattr(module, "__all__", []):
        obj = getattr(module, name)
        if inspect.isclass(obj):
            own = obj.__dict__.get("__doc__")
        elif inspect.isfunction(obj):
            own = obj.__doc__
        else:
            continue  # constants and instances carry attribute docstrings in their module
        if not (own and own.strip()):
            missing.append(name)
    assert not missing, f"dexskill.{package}: no docstring on {missing}"


@pytest.mark.slow
def test_the_site_builds_in_strict_mode(tmp_path: Path) -> None:
    mkdocs = Path(sys.executable).with_name("mkdocs")
    proc = subprocess.run(
        [str(mkdocs), "build", "--strict", "--site-dir", str(tmp_path / "site")],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, "NO_MKDOCS_2_WARNING": "1"},
        check=False,
    )
    log = proc.stdout + proc.stderr
    assert proc.returncode == 0, log
    assert "WARNING" not in log, log
    page = (tmp_path / "site" / "reference" / "grasp" / "index.html").read_text(encoding="utf-8")
    assert "optimize_forces" in page and "ForceOptimizer" in page  # the reference holds the API
