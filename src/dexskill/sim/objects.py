"""Objects of the virtual world: shape, size, mass and friction, read from TOML.

Format (docs/objects.md)::

    name = "hex-jar"
    shape = "prism"        # cylinder | box | prism | sphere | ellipsoid | revolution | mesh
    radius = 0.035         # m: cylinder, sphere; prism circumradius
    height = 0.10          # m: cylinder, prism
    sides = 6              # prism
    mass = 0.2             # kg
    friction = 1.0         # optional, default 1.0
    com_offset = [0, 0, 0] # m, optional: centre of mass in the object frame

Box and ellipsoid take ``size`` (full extents [m] along x, y, z), a revolution
takes ``profile`` ([z, radius] pairs [m]) and a mesh takes ``file`` (STL or
OBJ in metres, relative to the TOML file). The object's axis is its local z;
the object frame's origin is the centre of its bounding box.

`load_object` reads a file or a shipped object by name (`shipped_objects`);
`dexskill.sim.object_geometry.ObjectGeometry` turns a spec into MJCF, mass
properties and ray casts.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from enum import Enum
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dexskill.core.config import as_enum, as_float, as_vector, load_toml, reject_unknown, require
from dexskill.core.errors import ConfigError

if TYPE_CHECKING:
    import trimesh

MIN_SIDES = 3
MIN_PROFILE_POINTS = 2
MIN_PROFILE_STEP_M = 1e-4
"""Thinnest revolution slice [m]; thinner ones make needle-flat hulls in MuJoCo's float32."""


class Shape(Enum):
    """The solid an object is made of; its value is the TOML ``shape``."""

    CYLINDER = "cylinder"
    BOX = "box"
    PRISM = "prism"
    SPHERE = "sphere"
    ELLIPSOID = "ellipsoid"
    REVOLUTION = "revolution"
    MESH = "mesh"

    @property
    def keys(self) -> tuple[str, ...]:
        """The TOML keys this shape requires (and the only size keys it accepts)."""
        return _SHAPE_KEYS[self]


_SHAPE_KEYS: dict[Shape, tuple[str, ...]] = {
    Shape.CYLINDER: ("radius", "height"),
    Shape.BOX: ("size",),
    Shape.PRISM: ("radius", "height", "sides"),
    Shape.SPHERE: ("radius",),
    Shape.ELLIPSOID: ("size",),
    Shape.REVOLUTION: ("profile",),
    Shape.MESH: ("file",),
}
_SIZE_KEYS = ("radius", "height", "sides", "size", "profile", "file")
_COMMON_KEYS = ("name", "shape", "mass", "friction", "com_offset")
# ObjectSpec field holding each TOML size key.
_FIELD_OF_KEY = {"radius": "radius", "height": "height", "sides": "sides", "size": "size"}
_FIELD_OF_KEY |= {"profile": "profile", "file": "mesh_path"}


def _frozen(values: ArrayLike) -> NDArray[np.float64]:
    array = np.array(values, dtype=float)
    array.flags.writeable = False
    return array


def _positive(value: Any, what: str, unit: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise ConfigError(f"{what} must be a number > 0 {unit}, got {value!r}")
    if not (math.isfinite(value) and value > 0):
        raise ConfigError(f"{what} must be a finite number > 0 {unit}, got {value!r}")
    return float(value)


@dataclass(frozen=True, eq=False)
class ObjectSpec:
    """What an object is made of, in SI units; validated on construction.

    Args:
        name: the object's name (used for MJCF names and messages).
        shape: which solid; decides which size fields are set (`Shape.keys`).
        mass_kg: mass [kg], > 0.
        friction: sliding friction coefficient [-], > 0.
        com_offset: centre of mass [m] in the object frame, shape (3,).
        radius: [m] cylinder and sphere radius; prism circumradius.
        height: [m] cylinder and prism length along z.
        sides: number of prism sides, >= 3; one vertex lies on +x.
        size: [m] full extents along x, y, z of a box or ellipsoid, shape (3,).
        profile: revolution profile, rows [z, radius] [m], shape (n, 2), n >= 2,
            z strictly increasing in steps of at least `MIN_PROFILE_STEP_M`,
            radii > 0. The ends are closed by flat caps.
        mesh_path: a watertight STL or OBJ mesh file in metres.

    Fields that the shape does not use must be ``None``. Messages name the
    TOML key (``mass``, ``file``) rather than the field.
    """

    name: str
    shape: Shape
    mass_kg: float
    friction: float = 1.0
    com_offset: NDArray[np.float64] = field(default_factory=lambda: np.zeros(3))
    radius: float | None = None
    height: float | None = None
    sides: int | None = None
    size: NDArray[np.float64] | None = None
    profile: NDArray[np.float64] | None = None
    mesh_path: Path | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ConfigError(f"object name: expected a non-empty string, got {self.name!r}")
        where = f"object {self.name!r}"
        if not isinstance(self.shape, Shape):
            allowed = ", ".join(s.value for s in Shape)
            raise ConfigError(f"{where}: shape: unknown {self.shape!r}; allowed: {allowed}")
        object.__setattr__(self, "mass_kg", _positive(self.mass_kg, f"{where}: mass", "[kg]"))
        object.__setattr__(self, "friction", _positive(self.friction, f"{where}: friction", "[-]"))
        com = np.asarray(self.com_offset, dtype=float)
        if com.shape != (3,) or not np.all(np.isfinite(com)):
            raise ConfigError(f"{where}: com_offset: expected 3 finite numbers [m], got {com.tolist()}")
        object.__setattr__(self, "com_offset", _frozen(com))
        for key in _SIZE_KEYS:
            value = getattr(self, _FIELD_OF_KEY[key])
            if key in self.shape.keys and value is None:
                raise ConfigError(f"{where}: a {self.shape.value} needs '{key}'")
            if key not in self.shape.keys and value is not None:
                raise ConfigError(f"{where}: '{key}' does not apply to a {self.shape.value}")
        self._check_sizes(where)

    def _check_sizes(self, where: str) -> None:
        set_ = object.__setattr__
        if self.radius is not None:
            set_(self, "radius", _positive(self.radius, f"{where}: radius", "[m]"))
        if self.height is not None:
            set_(self, "height", _positive(self.height, f"{where}: height", "[m]"))
        if self.sides is not None:
            if (
                isinstance(self.sides, bool)
                or not isinstance(self.sides, int | np.integer)
                or self.sides < MIN_SIDES
            ):
                raise ConfigError(f"{where}: sides must be an integer >= {MIN_SIDES}, got {self.sides!r}")
            set_(self, "sides", int(self.sides))
        if self.size is not None:
            size = np.asarray(self.size, dtype=float)
            if size.shape != (3,) or not np.all(np.isfinite(size)) or np.any(size <= 0):
                raise ConfigError(
                    f"{where}: size must be 3 full extents > 0 [m] along x, y, z, got {size.tolist()}"
                )
            set_(self, "size", _frozen(size))
        if self.profile is not None:
            set_(self, "profile", _frozen(_checked_profile(self.profile, where)))
        if self.mesh_path is not None:
            path = Path(self.mesh_path)
            if not path.is_file():
                raise ConfigError(f"{where}: file: mesh file not found: {path.resolve()}")
            set_(self, "mesh_path", path)


def _checked_profile(profile: ArrayLike, where: str) -> NDArray[np.float64]:
    points = np.asarray(profile, dtype=float)
    if points.ndim != 2 or points.shape[1] != 2 or len(points) < MIN_PROFILE_POINTS:
        raise ConfigError(
            f"{where}: profile must be at least {MIN_PROFILE_POINTS} [z, radius] pairs [m], "
            f"got shape {points.shape}"
        )
    if not np.all(np.isfinite(points)):
        raise ConfigError(f"{where}: profile must be finite numbers")
    dz = np.diff(points[:, 0])
    if np.any(dz <= 0):
        i = int(np.argmax(dz <= 0)) + 1
        raise ConfigError(
            f"{where}: profile z must be strictly increasing; point {i} has z = {points[i, 0]:g} "
            f"after z = {points[i - 1, 0]:g}"
        )
    if np.any(dz < MIN_PROFILE_STEP_M):
        i = int(np.argmax(dz < MIN_PROFILE_STEP_M)) + 1
        raise ConfigError(
            f"{where}: profile points must be at least {MIN_PROFILE_STEP_M:g} m apart in z; "
            f"point {i} is {dz[i - 1]:g} m above point {i - 1}"
        )
    if np.any(points[:, 1] <= 0):
        i = int(np.argmax(points[:, 1] <= 0))
        raise ConfigError(f"{where}: profile radii must be > 0 [m]; point {i} has radius {points[i, 1]:g}")
    return points


def read_mesh(path: Path) -> trimesh.Trimesh:
    """Read a watertight STL or OBJ file (metres) with trimesh, as it is in the file.

    Raises:
        ConfigError: the file is missing, unreadable, not watertight, or flat.
    """
    import trimesh  # deferred: trimesh takes most of a second to import

    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"mesh file not found: {path.resolve()}")
    try:
        mesh = trimesh.load_mesh(path)
    except Exception as exc:  # trimesh raises many types for a bad file; all are the user's file
        raise ConfigError(f"{path}: could not read the mesh: {exc}") from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise ConfigError(f"{path}: expected one triangle mesh")
    if not mesh.is_watertight:
        raise ConfigError(f"{path}: the mesh is not watertight (it must enclose a solid)")
    a, b, c = (mesh.triangles[:, k] for k in range(3))
    volume = float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum()) / 6.0
    if not abs(volume) > 1e-9 * float(np.ptp(mesh.vertices, axis=0).max()) ** 3:
        raise ConfigError(f"{path}: the mesh encloses no volume")
    if volume < 0:  # consistently inward-facing triangles
        mesh.invert()
    return mesh


def _as_int(value: Any, where: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ConfigError(f"{where}: expected an integer, got {value!r}")
    return value


def _profile(value: Any, where: str) -> NDArray[np.float64]:
    if not isinstance(value, Sequence) or isinstance(value, str):
        raise ConfigError(f"{where}: expected a list of [z, radius] pairs, got {value!r}")
    return np.array([as_vector(p, f"{where}[{i}]", 2) for i, p in enumerate(value)]).reshape(-1, 2)


def object_from_dict(
    data: Mapping[str, Any], *, base_dir: Path | None = None, source: str = "<dict>"
) -> ObjectSpec:
    """Build a spec from parsed TOML; every error names the key.

    Args:
        data: the TOML table.
        base_dir: folder that a mesh ``file`` is relative to (default: the
            working directory).
        source: where the table came from, for messages.

    Raises:
        ConfigError: an unknown key, a key of another shape, a missing key, a
            bad value, or a mesh that is missing or not watertight.
    """
    reject_unknown(data, _COMMON_KEYS + _SIZE_KEYS, source)
    shape = as_enum(Shape, require(data, "shape", source), f"{source}: shape")
    for key in _SIZE_KEYS:
        if key in data and key not in shape.keys:
            takes = ", ".join(shape.keys)
            raise ConfigError(
                f"{source}: key '{key}' does not apply to shape '{shape.value}' "
                f"(a {shape.value} takes: {takes})"
            )
    name = require(data, "name", source)
    if not isinstance(name, str):
        raise ConfigError(f"{source}: name: expected a string, got {name!r}")
    kwargs: dict[str, Any] = {
        "name": name,
        "shape": shape,
        "mass_kg": as_float(require(data, "mass", source), f"{source}: mass"),
        "friction": as_float(data.get("friction", 1.0), f"{source}: friction"),
        "com_offset": as_vector(data.get("com_offset", [0.0, 0.0, 0.0]), f"{source}: com_offset", 3),
    }
    for key in shape.keys:
        value = require(data, key, source)
        where = f"{source}: {key}"
        if key in ("radius", "height"):
            kwargs[key] = as_float(value, where)
        elif key == "sides":
            kwargs[key] = _as_int(value, where)
        elif key == "size":
            kwargs[key] = as_vector(value, where, 3)
        elif key == "profile":
            kwargs[key] = _profile(value, where)
        else:  # file
            if not isinstance(value, str) or not value:
                raise ConfigError(f"{where}: expected a file name, got {value!r}")
            path = Path(value).expanduser()
            kwargs["mesh_path"] = path if path.is_absolute() else (base_dir or Path.cwd()) / path
    try:
        spec = ObjectSpec(**kwargs)
    except ConfigError as exc:
        raise ConfigError(f"{source}: {exc}") from None
    if spec.mesh_path is not None:
        try:
            read_mesh(spec.mesh_path)
        except ConfigError as exc:
            raise ConfigError(f"{source}: file: {exc}") from None
    return spec


def _shipped_paths() -> dict[str, Path]:
    folder = resources.files("dexskill.data") / "objects"
    return {
        Path(str(entry)).stem: Path(str(entry)) for entry in folder.iterdir() if str(entry).endswith(".toml")
    }


def shipped_objects() -> list[str]:
    """Names of the objects shipped with dexskill, sorted."""
    return sorted(_shipped_paths())


def load_object(name_or_path: str | Path) -> ObjectSpec:
    """Load an object TOML file, or a shipped object by name (``"bottle"``).

    Raises:
        ConfigError: no such file nor shipped object (the message lists the
            shipped names), or the file is invalid.
    """
    path = Path(name_or_path)
    if not path.is_file():
        shipped = _shipped_paths()
        if str(name_or_path) not in shipped:
            names = ", ".join(sorted(shipped))
            raise ConfigError(f"{name_or_path}: no such file, nor a shipped object (shipped: {names})")
        path = shipped[str(name_or_path)]
    return object_from_dict(load_toml(path), base_dir=path.parent, source=str(path))
