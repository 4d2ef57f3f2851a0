"""The documentation: the site builds without a warning, and every public name says what it is."""

from __future__ import annotations

import ast
import importlib
import inspect
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ["core", "grasp", "hands", "devices", "sim", "control", "planning", "experiments", "skills", "cli"]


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


def _undocumented_arguments(path: Path) -> list[str]:
    """Public functions and methods of ``path`` that take arguments but have no ``Args:`` section."""
    found: list[str] = []

    def walk(body: list[ast.stmt], prefix: str) -> None:
        for node in body:
            if isinstance(node, ast.ClassDef) and not node.name.startswith("_"):
                walk(node.body, f"{prefix}{node.name}.")
            elif isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef) and not node.name.startswith("_"):
                args = [a.arg for a in node.args.args + node.args.kwonlyargs if a.arg not in ("self", "cls")]
                decorators = [ast.unparse(d) for d in node.decorator_list]
                if any("property" in d or "setter" in d for d in decorators):
                    continue  # a property's setter documents itself in the property
                doc = ast.get_docstring(node) or ""
                if args and "Args:" not in doc:
                    found.append(f"{path.relative_to(ROOT)}:{node.lineno} {prefix}{node.name}")

    walk(ast.parse(path.read_text(encoding="utf-8")).body, "")
    return found


def test_every_public_function_with_arguments_says_what_they_are() -> None:
    # The command functions in cli/ are documented by their options' help instead.
    paths = [p for p in sorted((ROOT / "src" / "dexskill").rglob("*.py")) if "cli" not in p.parts]
    missing = [line for p in paths for line in _undocumented_arguments(p)]
    assert not missing, "no Args: section in " + "; ".join(missing)


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The site, built once for this module's slow tests; the build's log must hold no warning."""
    site_dir = tmp_path_factory.mktemp("site")
    mkdocs = Path(sys.executable).with_name("mkdocs")
    proc = subprocess.run(
        [str(mkdocs), "build", "--strict", "--site-dir", str(site_dir)],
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
    return site_dir


@pytest.mark.slow
def test_the_site_builds_in_strict_mode(site: Path) -> None:
    page = (site / "reference" / "grasp" / "index.html").read_text(encoding="utf-8")
    assert "optimize_forces" in page and "ForceOptimizer" in page  # the reference holds the API


@pytest.mark.slow
def test_the_reference_renders_docstring_math_for_mathjax(site: Path) -> None:
    grasp = (site / "reference" / "grasp" / "index.html").read_text(encoding="utf-8")
    # GripTransform.particular's formula, from its docstring's ``.. math::`` block.
    assert re.search(r'<div class="arithmatex">\\\[\s*c_p = -W\^\+ f\s*\\\]</div>', grasp), (
        "c_p = -W^+ f is not an arithmatex display block on the grasp reference page"
    )
    pages = sorted((site / "reference").glob("*/index.html"))
    literal = [
        p.parent.name for p in pages if re.search(r"\.\. math::|:math:`", p.read_text(encoding="utf-8"))
    ]
    assert not literal, f"reST math left as text on the reference pages of {literal}"
    n_blocks = sum(p.read_text(encoding="utf-8").count('<div class="arithmatex">') for p in pages)
    assert n_blocks >= 20  # the public docstrings hold more than 20 display formulas


def _docstring_math(text: str) -> tuple[list[str], list[str]]:
    """The formula lines and the other non-blank lines of a docstring, read independently of tools/."""
    formulas: list[str] = []
    prose: list[str] = []
    lines = text.splitlines()
    i = 0
    while i < len(lines):
        stripped = lines[i].strip()
        if stripped == ".. math::":
            indent = len(lines[i]) - len(lines[i].lstrip())
            i += 1
            while i < len(lines) and (
                not lines[i].strip() or len(lines[i]) - len(lines[i].lstrip()) > indent
            ):
                if lines[i].strip():
                    formulas.append(lines[i].strip())
                i += 1
            continue
        if stripped:
            prose.append(stripped)
        i += 1
    return formulas, prose


def _math_docstrings() -> list[str]:
    texts = []
    for path in sorted((ROOT / "src" / "dexskill").rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef):
                doc = ast.get_docstring(node)
                if doc and ".. math::" in doc:
                    texts.append(doc)
    return texts


def test_the_math_rewrite_keeps_every_formula_and_every_other_line() -> None:
    from tools.griffe_math import rewrite_math

    texts = _math_docstrings()
    assert len(texts) >= 30  # the docstrings this guards
    for text in texts:
        formulas, prose = _docstring_math(text)
        out = rewrite_math(text).splitlines()
        assert ".. math::" not in "\n".join(out)
        fences = [k for k, line in enumerate(out) if line.strip() == "$$"]
        assert len(fences) == 2 * text.count(".. math::"), text
        inside = {k for a, b in zip(fences[::2], fences[1::2], strict=True) for k in range(a + 1, b)}
        for a in fences:  # Markdown reads a block only after a blank line
            assert a == 0 or not out[a - 1].strip() or a - 1 in inside or out[a - 1].strip() == "$$", text
        got_formulas = [out[k].strip() for k in sorted(inside) if out[k].strip()]
        got_prose = [
            line.strip() for k, line in enumerate(out) if k not in inside and line.strip() not in ("", "$$")
        ]
        assert got_formulas == formulas, text
        assert got_prose == [re.sub(r":math:`([^`]+)`", r"$\1$", line) for line in prose], text
