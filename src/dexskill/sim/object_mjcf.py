"""MJCF text for an object's solid: the ``<mesh>`` assets, the ``<geom>`` elements, the ``<inertial>``.

Vertices are written inline (no files), and every number so that it reads
back to the same double. `ObjectGeometry`'s ``mjcf_*`` methods call these.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from xml.sax.saxutils import quoteattr

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dexskill.core.errors import ConfigError
from dexskill.sim.convex_piece import ConvexPiece

RESERVED_ATTRS = frozenset({"name", "type", "size", "mesh", "pos", "quat"})
"""Geom attributes the geometry sets itself."""


def _fmt(values: ArrayLike) -> str:
    """Numbers for MJCF, each written so that it reads back to the same double."""
    return " ".join(repr(float(v)) for v in np.asarray(values, dtype=float).ravel())


def mesh_assets(pieces: Sequence[ConvexPiece], prefix: str) -> str:
    """``<mesh>`` elements named ``{prefix}_mesh_{i}``, one per piece.

    Args:
        pieces: the object's convex pieces.
        prefix: the names' prefix.

    Returns:
        The elements, one a line; ``""`` for no pieces.
    """
    return "\n".join(
        f'<mesh name="{prefix}_mesh_{i}" vertex="{_fmt(p.local_m)}"/>' for i, p in enumerate(pieces)
    )


def geom_elements(
    pieces: Sequence[ConvexPiece],
    mujoco_type: str,
    size: NDArray[np.float64],
    prefix: str,
    attrs: Mapping[str, str],
) -> str:
    """``<geom>`` elements named ``{prefix}_{i}``: one native geom, or one mesh geom per piece.

    Args:
        pieces: the object's convex pieces; none for a native geom.
        mujoco_type: the native geom's type (``"box"``, …), used without pieces.
        size: the native geom's MJCF size [m].
        prefix: the names' prefix.
        attrs: further attributes for every geom (``contype``, ``condim``, …).

    Returns:
        The elements, one a line.

    Raises:
        ConfigError: an attribute in ``attrs`` that the geometry sets itself.
    """
    clash = sorted(RESERVED_ATTRS & set(attrs))
    if clash:
        raise ConfigError(f"mjcf_geoms: attribute '{clash[0]}' is set by the geometry")
    extra = "".join(f" {key}={quoteattr(value)}" for key, value in attrs.items())
    if not pieces:
        return f'<geom name="{prefix}_0" type="{mujoco_type}" size="{_fmt(size)}"{extra}/>'
    return "\n".join(
        f'<geom name="{prefix}_{i}" type="mesh" mesh="{prefix}_mesh_{i}" pos="{_fmt(p.pos_m)}"{extra}/>'
        for i, p in enumerate(pieces)
    )


def inertial_element(com_m: ArrayLike, mass_kg: float, inertia: NDArray[np.float64]) -> str:
    """The ``<inertial>`` element of a body.

    Args:
        com_m: the centre of mass [m] (3,).
        mass_kg: the mass [kg].
        inertia: the inertia tensor about the centre of mass [kg m^2] (3, 3).

    Returns:
        The element, with every number written so that it reads back to the same double.
    """
    full = [inertia[0, 0], inertia[1, 1], inertia[2, 2], inertia[0, 1], inertia[0, 2], inertia[1, 2]]
    return f'<inertial pos="{_fmt(com_m)}" mass="{mass_kg!r}" fullinertia="{_fmt(full)}"/>'
