"""Every package's public surface names things that exist."""

import importlib

import pytest

PACKAGES = [
    "dexskill.core",
    "dexskill.grasp",
    "dexskill.hands",
    "dexskill.devices",
    "dexskill.sim",
    "dexskill.control",
    "dexskill.experiments",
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


def test_skills_is_left_empty_for_the_skill_layer() -> None:
    """``dexskill.skills`` is the room for seed 000's skill layer; the experiments live elsewhere."""
    module = importlib.import_module("dexskill.skills")
    assert module.__all__ == []
    assert module.__doc__ and "dexskill.experiments" in module.__doc__


def test_layers_only_import_downwards() -> None:
    """grasp must not import experiments, skills or cli (design.md's layers)."""
    import pathlib

    root = pathlib.Path(importlib.import_module("dexskill").__file__).parent
    for path in (root / "grasp").glob("*.py"):
        text = path.read_text()
        for name in ("dexskill.experiments", "dexskill.skills", "dexskill.cli"):
            assert name not in text, (path, name)
    for path in (root / "core").glob("*.py"):
        text = path.read_text()
        assert "dexskill.grasp" not in text, path


def test_control_never_imports_the_simulator() -> None:
    """design.md: controllers see a hand only through HandInterface, so they run on real hardware too."""
    import pathlib

    root = pathlib.Path(importlib.import_module("dexskill").__file__).parent
    for layer, forbidden in (
        ("control", ("dexskill.sim", "dexskill.experiments", "dexskill.skills", "dexskill.cli", "mujoco")),
        ("sim", ("dexskill.control", "dexskill.experiments", "dexskill.skills", "dexskill.cli")),
        ("hands", ("dexskill.devices", "dexskill.sim", "dexskill.control")),
        ("devices", ("dexskill.sim", "dexskill.control")),
    ):
        for path in (root / layer).glob("*.py"):
            text = path.read_text()
            for name in forbidden:
                assert f"import {name}" not in text and f"from {name}" not in text, (path, name)
