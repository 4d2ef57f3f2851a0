"""A family of random objects of a user's own kind, for tests, benchmarks and sweeps.

`random_object` draws one object from a numpy generator: a cylinder, a prism of
3–8 sides, a box, an ellipsoid, a body of revolution with bulges and tapers, or
a convex mesh, in the shipped objects' range (docs/objects.md, "Random
objects"). `write_random_objects` writes them as TOML files (`dexskill.sim.objects.object_toml`).
"""

from __future__ import annotations

import hashlib
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dexskill.core.config import as_int
from dexskill.core.errors import ConfigError
from dexskill.core.io import atomic_write, atomic_write_text
from dexskill.sim.objects import ObjectSpec, Shape, object_toml


@dataclass(frozen=True)
class RandomObjectRanges:
    """The bounds the family draws from, uniformly; SI units.

    Attributes:
        across_m: the widest extent across the object's axis (its local z) [m].
        length_m: the extent along the axis [m].
        mass_kg: the mass [kg].
        friction: the sliding friction coefficient [-].
        com_offset_m: the largest distance of the centre of mass from the
            bounding box's centre [m].
        aspect: the narrowest extent across the axis as a share of the widest
            (boxes, ellipsoids, meshes) [-].
    """

    across_m: tuple[float, float] = (0.045, 0.075)
    length_m: tuple[float, float] = (0.085, 0.13)
    mass_kg: tuple[float, float] = (0.05, 0.3)
    friction: tuple[float, float] = (0.5, 1.2)
    com_offset_m: float = 0.010
    aspect: tuple[float, float] = (0.75, 1.0)


SHAPES = (Shape.CYLINDER, Shape.PRISM, Shape.BOX, Shape.ELLIPSOID, Shape.REVOLUTION, Shape.MESH)
"""The shapes of the family, drawn with equal probability."""

MESH_POINTS = 48
"""Points whose convex hull makes a random mesh."""


def _uniform(rng: np.random.Generator, bounds: tuple[float, float]) -> float:
    return float(rng.uniform(bounds[0], bounds[1]))


def _com_offset(rng: np.random.Generator, half_extents: np.ndarray, largest_m: float) -> np.ndarray:
    """A point within ``largest_m`` of the centre, inside 80 % of the half extents [m]."""
    direction = rng.normal(size=3)
    direction /= np.linalg.norm(direction)
    offset = direction * largest_m * float(rng.uniform()) ** (1.0 / 3.0)
    return np.clip(offset, -0.8 * half_extents, 0.8 * half_extents)


def _revolution_profile(rng: np.random.Generator, radius_m: float, length_m: float) -> np.ndarray:
    """[z, r] rows of a body with a taper and up to two bulges; the widest radius is ``radius_m``."""
    z = np.linspace(-0.5 * length_m, 0.5 * length_m, int(rng.integers(9, 15)))
    u = z / length_m  # -0.5 … 0.5
    taper = rng.uniform(-0.25, 0.25) * u
    bulges = np.zeros_like(u)
    for _ in range(int(rng.integers(0, 3))):
        centre, width = rng.uniform(-0.4, 0.4), rng.uniform(0.12, 0.3)
        bulges += rng.uniform(-0.15, 0.2) * np.exp(-0.5 * ((u - centre) / width) ** 2)
    shape = 1.0 + taper + bulges
    shape = np.clip(shape / shape.max(), 0.6, 1.0)
    return np.column_stack([z, radius_m * shape])


def _mesh_points(rng: np.random.Generator, half_across: np.ndarray, length_m: float) -> np.ndarray:
    """Points on a rough elliptic cylinder, the random mesh's hull vertices [m]."""
    angle = rng.uniform(0.0, 2.0 * np.pi, MESH_POINTS)
    z = rng.uniform(-0.5, 0.5, MESH_POINTS) * length_m
    scale = rng.uniform(0.85, 1.0, MESH_POINTS)
    points = np.column_stack(
        [half_across[0] * scale * np.cos(angle), half_across[1] * scale * np.sin(angle), z]
    )
    ends = np.array([[0.0, 0.0, -0.5], [0.0, 0.0, 0.5]]) * length_m  # the full length
    return np.vstack([points, ends])


def _mesh_file(points: np.ndarray, mesh_dir: Path | None) -> Path:
    """The convex hull of ``points`` as a binary STL, named by its content."""
    import trimesh  # deferred: trimesh takes most of a second to import

    hull = trimesh.Trimesh(vertices=points).convex_hull
    hull.apply_translation(-0.5 * (hull.bounds[0] + hull.bounds[1]))
    data = hull.export(file_type="stl")
    folder = mesh_dir if mesh_dir is not None else Path(tempfile.gettempdir()) / "dexskill-random-meshes"
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"mesh-{hashlib.sha256(data).hexdigest()[:16]}.stl"
    if not path.exists():
        with atomic_write(path, what="random mesh") as tmp:
            tmp.write_bytes(data)
    return path


def random_object(
    rng: np.random.Generator,
    *,
    name: str = "random",
    shape: Shape | None = None,
    ranges: RandomObjectRanges = RandomObjectRanges(),
    mesh_dir: Path | None = None,
) -> ObjectSpec:
    """One object drawn from the random family.

    Args:
        rng: the generator every number is drawn from; the same state gives the same object.
        name: the object's name.
        shape: the shape to draw; None: one of `SHAPES`, drawn from ``rng``.
        ranges: the bounds of sizes, mass, friction and centre of mass.
        mesh_dir: where a mesh's STL file goes (named by its content); None: a
            folder in the system's temporary directory.

    Returns:
        The validated spec, its axis along local z.

    Raises:
        ConfigError: ``shape`` is not one of `SHAPES`.
    """
    chosen = SHAPES[int(rng.integers(len(SHAPES)))] if shape is None else shape
    if chosen not in SHAPES:
        raise ConfigError(f"random_object: shape {chosen!r} is not in the family; allowed: {SHAPES}")
    across = _uniform(rng, ranges.across_m)
    length = _uniform(rng, ranges.length_m)
    narrow = across * _uniform(rng, ranges.aspect)
    fields: dict[str, object] = {}
    if chosen is Shape.CYLINDER:
        fields = {"radius": 0.5 * across, "height": length}
        half = np.array([0.5 * across, 0.5 * across, 0.5 * length])
    elif chosen is Shape.PRISM:
        sides = int(rng.integers(3, 9))
        angles = 2.0 * np.pi * np.arange(sides) / sides  # one vertex on +x, as the prism is built
        unit = np.array([np.ptp(np.cos(angles)), np.ptp(np.sin(angles))])
        radius = across / float(unit.max())  # the widest extent across the axis is `across`
        fields = {"radius": radius, "height": length, "sides": sides}
        half = np.array([*(0.5 * radius * unit), 0.5 * length])
    elif chosen in (Shape.BOX, Shape.ELLIPSOID):
        extents = np.array([across, narrow, length])
        if rng.uniform() < 0.5:
            extents[[0, 1]] = extents[[1, 0]]
        fields = {"size": extents}
        half = 0.5 * extents
    elif chosen is Shape.REVOLUTION:
        fields = {"profile": _revolution_profile(rng, 0.5 * across, length)}
        half = np.array([0.5 * across, 0.5 * across, 0.5 * length])
    else:
        half_across = 0.5 * np.array([across, narrow])
        fields = {"mesh_path": _mesh_file(_mesh_points(rng, half_across, length), mesh_dir)}
        half = np.array([*half_across * 0.85, 0.5 * length])
    return ObjectSpec(
        name=name,
        shape=chosen,
        mass_kg=_uniform(rng, ranges.mass_kg),
        friction=_uniform(rng, ranges.friction),
        com_offset=_com_offset(rng, half, ranges.com_offset_m),
        **fields,  # type: ignore[arg-type]
    )


def random_objects(count: int, seed: int, **kwargs: object) -> list[ObjectSpec]:
    """``count`` objects of the family, object i drawn from ``default_rng([seed, i])``.

    Args:
        count: how many, 1 to 10,000.
        seed: the family's seed; object i does not depend on ``count``.
        **kwargs: passed to `random_object` (``ranges``, ``mesh_dir``, ``shape``).

    Returns:
        The specs, named ``random-<seed>-<i>``.

    Raises:
        ConfigError: ``count`` or ``seed`` out of range.
    """
    count = as_int(count, "count", minimum=1, maximum=10_000)
    seed = as_int(seed, "seed", minimum=0, maximum=2**32 - 1)
    return [
        random_object(np.random.default_rng([seed, i]), name=f"random-{seed}-{i}", **kwargs)  # type: ignore[arg-type]
        for i in range(count)
    ]


def write_random_objects(count: int, seed: int, out_dir: Path) -> list[Path]:
    """Write ``count`` objects of the family as TOML files (and their meshes) into ``out_dir``.

    Args:
        count: how many.
        seed: the family's seed (`random_objects`).
        out_dir: the folder; created if missing.

    Returns:
        The TOML files written, ``<name>.toml``.

    Raises:
        ConfigError: ``count`` or ``seed`` out of range, or ``out_dir`` cannot be written.
    """
    out_dir = Path(out_dir)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"{out_dir}: cannot create the folder: {exc.strerror}") from None
    paths = []
    for spec in random_objects(count, seed, mesh_dir=out_dir / "meshes"):
        path = out_dir / f"{spec.name}.toml"
        atomic_write_text(path, object_toml(spec, base_dir=out_dir))
        paths.append(path)
    return paths
