"""A griffe extension that gives the API reference its formulas.

The docstrings write display math as reST ``.. math::`` blocks and inline math as
``:math:`...``` roles, which read well under ``help()``; mkdocstrings would render
them as a literal line and a code block. Before a docstring is parsed, this extension
rewrites each block into an arithmatex ``$$ ... $$`` block and each role into
``$...$``, which ``pymdownx.arithmatex`` (generic) turns into ``\\[ ... \\]`` and
``\\( ... \\)`` for MathJax. Loaded by mkdocs.yml's mkdocstrings options.
"""

from __future__ import annotations

import re
from typing import Any

import griffe

_DIRECTIVE = re.compile(r"^(?P<indent>[ \t]*)\.\. math::[ \t]*(?P<inline>\S.*)?$")
_ROLE = re.compile(r":math:`(?P<tex>[^`]+)`")


def _indent_of(line: str) -> int:
    return len(line) - len(line.lstrip())


def rewrite_math(text: str) -> str:
    """Rewrite reST math in a docstring as arithmatex math.

    A ``.. math::`` block is the directive line and the lines after it indented
    deeper than the directive (blank lines inside it kept); it becomes ``$$``, the
    formula dedented to the directive's indent, ``$$``, with a blank line on either
    side so that Markdown reads it as a block of its own. Text that holds no reST
    math comes back unchanged.

    Args:
        text: the docstring, already cleaned of its common indent.

    Returns:
        The docstring with arithmatex ``$$ ... $$`` blocks and ``$...$`` inline math.
    """
    lines = text.splitlines()
    out: list[str] = []
    i = 0
    while i < len(lines):
        match = _DIRECTIVE.match(lines[i])
        if match is None:
            out.append(_ROLE.sub(r"$\g<tex>$", lines[i]))
            i += 1
            continue
        indent = match["indent"]
        body = [match["inline"]] if match["inline"] else []
        i += 1
        while i < len(lines) and (not lines[i].strip() or _indent_of(lines[i]) > len(indent)):
            body.append(lines[i])
            i += 1
        while body and not body[-1].strip():
            i -= 1  # trailing blank lines belong to the text after the block
            body.pop()
        while body and not body[0].strip():
            body.pop(0)
        depth = min((_indent_of(line) for line in body if line.strip()), default=0)
        if out and out[-1].strip():
            out.append("")
        out.append(f"{indent}$$")
        out.extend(f"{indent}{line[depth:]}" if line.strip() else "" for line in body)
        out.append(f"{indent}$$")
        if i < len(lines) and lines[i].strip():
            out.append("")
    return "\n".join(out)


class MathBlocks(griffe.Extension):
    """Rewrites every docstring's reST math before mkdocstrings parses it."""

    def on_instance(self, *, obj: griffe.Object, **kwargs: Any) -> None:
        """Rewrite the math of one object's docstring, in place.

        Args:
            obj: the module, class, function or attribute just created.
            **kwargs: the rest of griffe's event arguments, unused.
        """
        if obj.docstring is not None:
            obj.docstring.value = rewrite_math(obj.docstring.value)
