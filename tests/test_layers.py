"""The layers import only downwards: checked on the import graph of every module.

Every ``.py`` file under ``src/dexskill`` is parsed with `ast`; each import in
it (absolute or relative, at module level, inside a function or under
``TYPE_CHECKING``) is mapped to the top-level subpackage it names. A module may
import its own subpackage and the subpackages of lower tiers, never a peer or
a higher tier. The tiers run from core at the bottom to cli at the top; a
tier whose package does not exist yet simply has no modules.
"""

from __future__ import annotations

import ast
import shutil
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path

import pytest

import dexskill

PACKAGE = "dexskill"
ROOT = Path(dexskill.__file__).parent

TIERS: tuple[frozenset[str], ...] = tuple(
    frozenset(tier)
    for tier in (
        {"core"},
        {"data"},  # shipped files and `locate`; reads core's errors only
        {"grasp"},
        {"hands"},
        {"devices"},
        # Peers: controllers see a hand only through HandInterface, so they run on hardware too.
        {"sim", "control"},
        {"planning"},
        {"experiments"},
        {"skills"},
        {"viewer"},
        {"cli"},
        {"__main__"},
    )
)
"""Lowest first. A subpackage may import only from strictly lower tiers (and itself)."""

RANK = {name: rank for rank, tier in enumerate(TIERS) for name in tier}

FORBIDDEN_DISTRIBUTIONS = {"control": frozenset({"mujoco"})}
"""Third-party packages a layer must not import, even indirectly through its own code."""


@dataclass(frozen=True)
class Import:
    """One import statement's target, as seen from the module that holds it."""

    module: str
    """The importing module, e.g. ``dexskill.grasp.forces``."""
    target: str
    """The absolute module it names, e.g. ``dexskill.core.errors`` or ``numpy``."""
    line: int

    @property
    def source_layer(self) -> str:
        return layer_of(self.module)

    @property
    def target_layer(self) -> str | None:
        """The dexskill subpackage the target lies in; None for the package root or a third party."""
        parts = self.target.split(".")
        return parts[1] if parts[0] == PACKAGE and len(parts) > 1 else None


def layer_of(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def imports_of(source: str, module: str, *, is_package: bool) -> Iterator[Import]:
    """Every import in ``source``, the text of ``module`` (a package's ``__init__`` if ``is_package``).

    ``from dexskill import name`` yields ``dexskill.name`` as well, since there
    the name picks the layer (``from dexskill import sim``); dunders such as
    ``__version__`` are the root's own attributes.
    """
    package = module.split(".") if is_package else module.split(".")[:-1]
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield Import(module, alias.name, node.lineno)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - node.level + 1]
                target = ".".join([*base, *([node.module] if node.module else [])])
            else:
                target = node.module or ""
            yield Import(module, target, node.lineno)
            if target == PACKAGE:
                for alias in node.names:
                    if not alias.name.startswith("__"):
                        yield Import(module, f"{target}.{alias.name}", node.lineno)


def walk_package(root: Path) -> dict[str, list[Import]]:
    """Module name → its imports, for every ``.py`` file under ``root`` (the dexskill package)."""
    graph: dict[str, list[Import]] = {}
    for path in sorted(root.rglob("*.py")):
        parts = [PACKAGE, *path.relative_to(root).with_suffix("").parts]
        is_package = parts[-1] == "__init__"
        module = ".".join(parts[:-1] if is_package else parts)
        graph[module] = list(imports_of(path.read_text(encoding="utf-8"), module, is_package=is_package))
    return graph


def violations(graph: Mapping[str, list[Import]]) -> list[str]:
    """One line per import that breaks the tiers, or per module in an undeclared subpackage."""
    found = []
    for module, imports in graph.items():
        source = layer_of(module)
        if source == "":
            continue  # the package root sits above everything
        if source not in RANK:
            found.append(f"{module}: subpackage {source!r} has no tier; add it to TIERS")
            continue
        for imp in imports:
            top = imp.target.split(".")[0]
            if top in FORBIDDEN_DISTRIBUTIONS.get(source, ()):
                found.append(f"{module}:{imp.line} imports {imp.target} ({source} must not use {top})")
            target = imp.target_layer
            if target is None or target == source:
                continue
            if target not in RANK:
                found.append(f"{module}:{imp.line} imports {imp.target}, a subpackage with no tier")
            elif RANK[target] >= RANK[source]:
                relation = "a peer" if RANK[target] == RANK[source] else "a higher layer"
                found.append(f"{module}:{imp.line} imports {imp.target}: {target} is {relation} of {source}")
    return sorted(found)


# -- the rule on the package itself ---------------------------------------------------------------


def test_every_module_imports_only_lower_layers() -> None:
    graph = walk_package(ROOT)
    assert len(graph) > 50, "the walk found too few modules to be the package"
    assert violations(graph) == []


def test_the_walk_sees_every_layer_s_imports() -> None:
    """The graph holds the edges the tiers exist for, so an empty parse cannot pass."""
    graph = walk_package(ROOT)
    edges = {(imp.source_layer, imp.target_layer) for imports in graph.values() for imp in imports}
    for edge in [("grasp", "core"), ("devices", "hands"), ("sim", "devices"), ("control", "grasp")]:
        assert edge in edges


# -- the checker finds what it is for -------------------------------------------------------------


def _graph(module: str, source: str, *, is_package: bool = False) -> dict[str, list[Import]]:
    return {module: list(imports_of(source, module, is_package=is_package))}


@pytest.mark.parametrize(
    ("module", "source", "is_package", "culprit"),
    [
        ("dexskill.control.touch", "import dexskill.sim.world\n", False, "sim is a peer of control"),
        ("dexskill.sim.world", "from dexskill.control import ForceGrasp\n", False, "control is a peer"),
        ("dexskill.grasp.forces", "from ..skills import pen\n", False, "skills is a higher layer"),
        ("dexskill.core", "from . import config\nfrom .. import grasp\n", True, "grasp is a higher layer"),
        (
            "dexskill.hands.allegro",
            "def late():\n    from dexskill.devices.tactile import ROWS\n    return ROWS\n",
            False,
            "devices is a higher layer",
        ),
        (
            "dexskill.devices.tactile",
            "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from dexskill.sim import World\n",
            False,
            "sim is a higher layer",
        ),
        ("dexskill.control.touch", "import mujoco\n", False, "control must not use mujoco"),
        ("dexskill.sim.scene", "from dexskill import cli\n", False, "cli is a higher layer"),
        ("dexskill.experiments.pen", "from dexskill.skills import x\n", False, "skills is a higher"),
        ("dexskill.cli.app", "from dexskill.viewer2 import x\n", False, "a subpackage with no tier"),
        ("dexskill.gadgets.x", "import numpy\n", False, "'gadgets' has no tier"),
    ],
)
def test_a_planted_violation_is_reported(module: str, source: str, is_package: bool, culprit: str) -> None:
    found = violations(_graph(module, source, is_package=is_package))
    assert len(found) == 1 and culprit in found[0], found


@pytest.mark.parametrize(
    ("module", "source", "is_package"),
    [
        ("dexskill.control.touch", "from dexskill.devices import HandInterface\nimport numpy\n", False),
        ("dexskill.grasp.forces", "from .backends import Backend\nfrom . import problem\n", False),
        ("dexskill.grasp", "from dexskill.grasp.forces import ForceOptimizer\n", True),
        ("dexskill.skills.model", "from dexskill.experiments import pen\n", False),
        ("dexskill.cli.app", "from dexskill.sim import World\n", False),
        ("dexskill.__main__", "from dexskill.cli.app import main\n", False),
        ("dexskill", "from dexskill import sim\n", True),
    ],
)
def test_an_allowed_import_is_not_reported(module: str, source: str, is_package: bool) -> None:
    assert violations(_graph(module, source, is_package=is_package)) == []


def test_relative_imports_resolve_against_the_module_s_package() -> None:
    def targets(source: str, module: str, is_package: bool = False) -> set[str]:
        return {imp.target for imp in imports_of(source, module, is_package=is_package)}

    assert targets("from .problem import X\n", "dexskill.grasp.forces") == {"dexskill.grasp.problem"}
    assert targets("from .. import sim\n", "dexskill.control.touch") == {"dexskill", "dexskill.sim"}
    assert targets("from .config import X\n", "dexskill.core", is_package=True) == {"dexskill.core.config"}
    assert targets("from ..core import X\n", "dexskill.sim.world") == {"dexskill.core"}
    assert targets("from dexskill import __version__\n", "dexskill.cli.app") == {"dexskill"}


def _all_but_python(folder: str, names: list[str]) -> set[str]:
    return {n for n in names if n == "__pycache__" or not (n.endswith(".py") or (Path(folder) / n).is_dir())}


def test_a_violation_planted_in_a_copy_of_the_package_fails_the_walk(tmp_path: Path) -> None:
    copy = tmp_path / PACKAGE
    shutil.copytree(ROOT, copy, ignore=_all_but_python)
    assert violations(walk_package(copy)) == []
    planted = copy / "control" / "planted.py"
    planted.write_text(
        '"""Reads the simulator behind HandInterface\'s back."""\n\n\ndef peek():\n'
        "    from ..sim.world import World\n\n    return World\n"
    )
    assert violations(walk_package(copy)) == [
        "dexskill.control.planted:5 imports dexskill.sim.world: sim is a peer of control"
    ]
