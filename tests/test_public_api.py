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
