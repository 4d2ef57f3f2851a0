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

Every number has physical bounds (the constants below, docs/objects.md): a
value outside them is a `ConfigError` of one line,
``<file>: <key>: what was wrong; allowed: ...``, never a MuJoCo error, a
memory error or a simulation that diverges later.

`load_object` reads a file or a shipped object by name (`shipped_objects`);
`object_toml` writes a spec back as the TOML text it reads;
`dexskill.sim.object_geometry.ObjectGeometry` turns a spec into MJCF, mass
properties and ray casts.
"""

from __future__ import annotations

import io
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from enum import Enum
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dexskill.core.config import (
    MAX_MAGNITUDE,
    as_enum,
    as_float,
    as_int,
    as_vector,
    load_toml,
    reject_unknown,
    require,
)
from dexskill.core.errors import ConfigError
from dexskill.core.io import check_name, read_bytes
from dexskill.data import locate, shipped

if TYPE_CHECKING:
    import trimesh

MIN_SIZE_M = 1e-3
"""Smallest size [m]: radius, height, extent, profile radius and length, mesh extent."""
MAX_SIZE_M = 1.0
"""Largest size [m] (the hand itself grasps up to `dexskill.sim.world.MAX_OBJECT_WIDTH_M` across)."""
MIN_MASS_KG = 1e-3
MAX_MASS_KG = 10.0
MIN_FRICTION = 0.05
"""Lowest sliding friction [-]: wet ice on ice is about 0.02, PTFE on steel 0.05."""
MAX_FRICTION = 3.0
"""Highest sliding friction [-]: soft silicone rubber on clean glass reaches about 2–3."""
MIN_SIDES = 3
MAX_SIDES = 64
"""A prism of more sides is a cylinder to the fingertips (64 sides: 0.1 % off a circle)."""
MIN_PROFILE_POINTS = 2
MAX_PROFILE_POINTS = 64
"""Each profile segment is one convex piece; the tactile synthesis pays per piece."""
MIN_PROFILE_STEP_M = 1e-4
"""Thinnest revolution slice [m]; thinner ones make needle-flat hulls in MuJoCo's float32."""
MAX_PROFILE_Z_M = 1.0
"""Largest |z| [m] of a profile point."""
MESH_SUFFIXES = (".stl", ".obj")
MAX_MESH_FILE_BYTES = 16 * 1024 * 1024
"""Largest mesh file read [B]: an ASCII STL of `MAX_MESH_FACES` triangles is about 13 MB."""
MAX_MESH_VERTICES = 20_000
MAX_MESH_FACES = 40_000
"""A mesh near these limits reads, checks and hulls in under a second (docs/objects.md)."""
MAX_HULL_VERTICES = 2_000
"""Most vertices of a mesh's convex hull: the fingertips' ray casts pay per hull face, every period."""
MIN_VOLUME_M3 = MIN_SIZE_M**3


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
_SIZES = f"allowed: {MIN_SIZE_M:g} to {MAX_SIZE_M:g} m"


def _frozen(values: ArrayLike) -> NDArray[np.float64]:
    array = np.array(values, dtype=float)
    array.flags.writeable = False
    return array


def _short(value: Any) -> str:
    """``repr`` of a user value, cut so that a message stays one short line."""
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _bounded(value: Any, where: str, low: float, high: float, unit: str) -> float:
    """A finite number in ``[low, high]`` (`as_float`); the message ends with the whole allowed range."""
    try:
        return as_float(value, where, minimum=low, maximum=high, unit=unit)
    except ConfigError as exc:  # not a number, not finite, beyond 1e6 or out of range
        raise ConfigError(f"{exc}; allowed: {low:g} to {high:g}{' ' + unit if unit else ''}") from None


def _numbers(value: Any, where: str, length: int | None) -> list[Any]:
    """The items of a list of ``length`` (None: any length) user values."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if not isinstance(value, Sequence) or isinstance(value, str):
        count = f"{length} numbers" if length is not None else "numbers"
        raise ConfigError(f"{where}: expected a list of {count}, got {_short(value)}")
    if length is not None and len(value) != length:
        raise ConfigError(f"{where}: expected {length} numbers, got {len(value)}")
    return list(value)


def _sizes(value: Any, where: str) -> NDArray[np.float64]:
    """Three full extents [m], each within the size bounds."""
    items = _numbers(value, where, 3)
    return np.array([_bounded(v, f"{where}[{i}]", MIN_SIZE_M, MAX_SIZE_M, "m") for i, v in enumerate(items)])


@dataclass(frozen=True, eq=False)
class ObjectSpec:
    """What an object is made of, in SI units; validated on construction.

    Args:
        name: the object's name (messages, recordings): 1–64 letters, digits, ``.``, ``_``, ``-``
            (`dexskill.core.io.check_name`).
        shape: which solid; decides which size fields are set (`Shape.keys`).
        mass_kg: mass [kg], `MIN_MASS_KG` to `MAX_MASS_KG`.
        friction: sliding friction coefficient [-], `MIN_FRICTION` to `MAX_FRICTION`.
        com_offset: centre of mass [m] in the object frame, shape (3,); inside
            the bounding box (each |component| at most half the extent).
        radius: [m] cylinder and sphere radius; prism circumradius.
        height: [m] cylinder and prism length along z.
        sides: number of prism sides, `MIN_SIDES` to `MAX_SIDES`; one vertex lies on +x.
        size: [m] full extents along x, y, z of a box or ellipsoid, shape (3,).
        profile: revolution profile, rows ``[z, radius]`` [m], shape (n, 2),
            `MIN_PROFILE_POINTS` <= n <= `MAX_PROFILE_POINTS`, z strictly increasing
            in steps of at least `MIN_PROFILE_STEP_M`, |z| <= `MAX_PROFILE_Z_M`.
            The ends are closed by flat caps.
        mesh_path: a watertight STL or OBJ mesh file in metres (`read_mesh`).
        source: where the spec came from (the TOML file), for messages; ""
            for a spec built in code, whose messages then name the object.

    Every size (radius, height, extents, profile radii and length, the mesh's
    bounding box) lies within `MIN_SIZE_M` to `MAX_SIZE_M`. Fields that the
    shape does not use must be ``None``. Messages name the TOML key (``mass``,
    ``file``) rather than the field.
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
    source: str = ""
    _half_m: NDArray[np.float64] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not isinstance(self.source, str):
            raise ConfigError(f"object source: expected a string, got {_short(self.source)}")
        head = self.source or "object"
        if not isinstance(self.name, str):
            raise ConfigError(f"{head}: name: expected a string, got {_short(self.name)}")
        check_name(self.name, what=f"{head}: name:")  # it becomes part of episode and file names
        where = self.where
        if not isinstance(self.shape, Shape):
            allowed = ", ".join(repr(s.value) for s in Shape)
            raise ConfigError(f"{where}: shape: unknown value {_short(self.shape)}; allowed: {allowed}")
        set_ = object.__setattr__
        set_(self, "mass_kg", _bounded(self.mass_kg, f"{where}: mass", MIN_MASS_KG, MAX_MASS_KG, "kg"))
        set_(self, "friction", _bounded(self.friction, f"{where}: friction", MIN_FRICTION, MAX_FRICTION, ""))
        for key in _SIZE_KEYS:
            value = getattr(self, _FIELD_OF_KEY[key])
            if key in self.shape.keys and value is None:
                raise ConfigError(f"{where}: a {self.shape.value} needs '{key}'")
            if key not in self.shape.keys and value is not None:
                raise ConfigError(f"{where}: '{key}' does not apply to a {self.shape.value}")
        half = self._check_sizes(where)
        set_(self, "_half_m", _frozen(half))
        com = as_vector(self.com_offset, f"{where}: com_offset", 3)
        outside = np.flatnonzero(np.abs(com) > half * (1.0 + 1e-12))
        if outside.size:
            i = int(outside[0])
            raise ConfigError(
                f"{where}: com_offset[{i}]: {com[i]:g} m lies outside the object; allowed: "
                f"{-half[i]:g} to {half[i]:g} m (inside its bounding box)"
            )
        set_(self, "com_offset", _frozen(com))

    @property
    def half_extents_m(self) -> NDArray[np.float64]:
        """Half the object's bounding box [m] (3,), in its own frame (read-only)."""
        return self._half_m

    @property
    def where(self) -> str:
        """What messages about this object start with: its source file, or ``object 'name'``."""
        return self.source or f"object {self.name!r}"

    @property
    def size_key(self) -> str:
        """The TOML key that sets the object's width across its axis (``radius``, ``size``, ...)."""
        return self.shape.keys[0]

    def _check_sizes(self, where: str) -> NDArray[np.float64]:
        """Check and normalise the shape's size fields; returns the bounding box's half extents [m] (3,)."""
        set_ = object.__setattr__
        if self.radius is not None:
            set_(self, "radius", _bounded(self.radius, f"{where}: radius", MIN_SIZE_M, MAX_SIZE_M, "m"))
        if self.height is not None:
            set_(self, "height", _bounded(self.height, f"{where}: height", MIN_SIZE_M, MAX_SIZE_M, "m"))
        if self.sides is not None:
            allowed = f"; allowed: an integer from {MIN_SIDES} to {MAX_SIDES}"
            try:
                sides = as_int(self.sides, f"{where}: sides", minimum=MIN_SIDES, maximum=MAX_SIDES)
            except ConfigError as exc:
                raise ConfigError(f"{exc}{allowed}") from None
            set_(self, "sides", sides)
        if self.size is not None:
            set_(self, "size", _frozen(_sizes(self.size, f"{where}: size")))
        if self.profile is not None:
            set_(self, "profile", _frozen(_checked_profile(self.profile, f"{where}: profile")))
        if self.mesh_path is not None:
            if not isinstance(self.mesh_path, str | Path):
                raise ConfigError(f"{where}: file: expected a file name, got {_short(self.mesh_path)}")
            set_(self, "mesh_path", Path(self.mesh_path))
            mesh = read_mesh(self.mesh_path, where=f"{where}: file")
            return 0.5 * np.ptp(np.asarray(mesh.vertices), axis=0)
        return self._half_extents()

    def _half_extents(self) -> NDArray[np.float64]:
        """Half the bounding box [m] (3,) of a shape that is not a mesh."""
        if self.shape is Shape.SPHERE:
            assert self.radius is not None
            return np.full(3, self.radius)
        if self.shape is Shape.CYLINDER:
            assert self.radius is not None and self.height is not None
            return np.array([self.radius, self.radius, 0.5 * self.height])
        if self.shape is Shape.PRISM:
            assert self.radius is not None and self.height is not None and self.sides is not None
            angle = 2.0 * np.pi * np.arange(self.sides) / self.sides
            ring = self.radius * np.column_stack([np.cos(angle), np.sin(angle)])
            return np.append(0.5 * np.ptp(ring, axis=0), 0.5 * self.height)
        if self.shape is Shape.REVOLUTION:
            assert self.profile is not None
            r = float(self.profile[:, 1].max())
            return np.array([r, r, 0.5 * (self.profile[-1, 0] - self.profile[0, 0])])
        assert self.size is not None  # box, ellipsoid
        return 0.5 * self.size


def _checked_profile(profile: Any, where: str) -> NDArray[np.float64]:
    rows = _numbers(profile, where, None)
    if not MIN_PROFILE_POINTS <= len(rows) <= MAX_PROFILE_POINTS:
        raise ConfigError(
            f"{where}: got {len(rows)} [z, radius] pairs; allowed: {MIN_PROFILE_POINTS} to "
            f"{MAX_PROFILE_POINTS} pairs [m]"
        )
    points = np.empty((len(rows), 2))
    for i, row in enumerate(rows):
        z, r = _numbers(row, f"{where}[{i}]", 2)
        points[i, 0] = _bounded(z, f"{where}[{i}] z", -MAX_PROFILE_Z_M, MAX_PROFILE_Z_M, "m")
        points[i, 1] = _bounded(r, f"{where}[{i}] radius", MIN_SIZE_M, MAX_SIZE_M, "m")
    dz = np.diff(points[:, 0])
    if np.any(dz <= 0):
        i = int(np.argmax(dz <= 0)) + 1
        raise ConfigError(
            f"{where}: z must be strictly increasing; point {i} has z = {points[i, 0]:g} "
            f"after z = {points[i - 1, 0]:g}"
        )
    thin = dz < MIN_PROFILE_STEP_M * (1.0 - 1e-9)  # 0.0004 - 0.0003 is a step of 0.0001 m
    if np.any(thin):
        i = int(np.argmax(thin)) + 1
        raise ConfigError(
            f"{where}: point {i} is {dz[i - 1]:g} m above point {i - 1}; allowed: steps in z of at "
            f"least {MIN_PROFILE_STEP_M:g} m"
        )
    length = float(points[-1, 0] - points[0, 0])
    if not MIN_SIZE_M <= length <= MAX_SIZE_M:
        raise ConfigError(f"{where}: the profile is {length:g} m long; {_SIZES}")
    return points


def read_mesh(path: Path, *, where: str = "") -> trimesh.Trimesh:
    """Read a watertight STL or OBJ file (metres) with trimesh, as it is in the file.

    Args:
        path: the mesh file.
        where: what heads the messages (e.g. ``"part.toml: file"``).

    Returns:
        The mesh, unmoved and unscaled.

    Raises:
        ConfigError: the file is missing, unreadable, of another format, larger than
            `MAX_MESH_FILE_BYTES`, not one triangle mesh, of more than
            `MAX_MESH_VERTICES` vertices or `MAX_MESH_FACES` faces, not watertight or
            not consistently wound, without volume, of a size outside the bounds, or
            its hull has more than `MAX_HULL_VERTICES` vertices.
    """
    import trimesh  # deferred: trimesh takes most of a second to import
    from scipy.spatial import ConvexHull, QhullError

    path = Path(path)
    head = f"{where}: " if where else ""
    shown = path.absolute()
    if path.suffix.lower() not in MESH_SUFFIXES:
        raise ConfigError(f"{head}{shown}: unsupported mesh format {path.suffix!r}; allowed: .stl, .obj")
    try:
        size = path.stat().st_size
    except FileNotFoundError:
        raise ConfigError(f"{head}mesh file not found: {path.resolve()}") from None
    except (OSError, ValueError) as exc:  # ValueError: a NUL byte in the name
        raise ConfigError(f"{head}{shown}: cannot read the mesh file: {exc}") from None
    if size > MAX_MESH_FILE_BYTES:
        raise ConfigError(
            f"{head}{shown}: the file is {size / 2**20:.1f} MiB; allowed: up to "
            f"{MAX_MESH_FILE_BYTES / 2**20:.0f} MiB (simplify the mesh)"
        )
    data = read_bytes(path, what="mesh file", max_bytes=MAX_MESH_FILE_BYTES)
    try:
        mesh = trimesh.load_mesh(io.BytesIO(data), file_type=path.suffix.lower()[1:])
    except Exception as exc:  # trimesh raises many types for a bad file; all are the user's file
        raise ConfigError(f"{head}{shown}: could not read the mesh: {_short(str(exc))}") from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise ConfigError(f"{head}{shown}: expected one triangle mesh")
    for what, count, limit in (
        ("vertices", len(mesh.vertices), MAX_MESH_VERTICES),
        ("faces", len(mesh.faces), MAX_MESH_FACES),
    ):
        if count > limit:
            raise ConfigError(
                f"{head}{shown}: the mesh has {count} {what}; allowed: up to {limit} (simplify the mesh)"
            )
    if not mesh.is_watertight:
        raise ConfigError(f"{head}{shown}: the mesh is not watertight (it must enclose a solid)")
    if not mesh.is_winding_consistent:
        raise ConfigError(f"{head}{shown}: the mesh's triangles are not consistently wound")
    vertices = np.asarray(mesh.vertices, dtype=float)
    if not np.all(np.isfinite(vertices)) or np.abs(vertices).max() > MAX_MAGNITUDE:
        raise ConfigError(f"{head}{shown}: the mesh has non-finite or huge coordinates; allowed: metres")
    extents = np.ptp(vertices, axis=0)
    if extents.min() < MIN_SIZE_M or extents.max() > MAX_SIZE_M:
        listed = " x ".join(f"{e:.3g}" for e in extents)
        raise ConfigError(f"{head}{shown}: the mesh is {listed} m; {_SIZES} along each axis (in metres)")
    a, b, c = (mesh.triangles[:, k] - vertices.mean(axis=0) for k in range(3))
    volume = float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum()) / 6.0
    if not abs(volume) >= max(MIN_VOLUME_M3, 1e-9 * float(extents.max()) ** 3):
        raise ConfigError(
            f"{head}{shown}: the mesh encloses no volume ({abs(volume):.3g} m^3); "
            f"allowed: at least {MIN_VOLUME_M3:g} m^3"
        )
    try:
        hull = ConvexHull(vertices)
    except QhullError:
        raise ConfigError(f"{head}{shown}: the mesh encloses no volume (its hull is flat)") from None
    if len(hull.vertices) > MAX_HULL_VERTICES:
        raise ConfigError(
            f"{head}{shown}: the mesh's convex hull has {len(hull.vertices)} vertices; allowed: up to "
            f"{MAX_HULL_VERTICES} (simplify the mesh)"
        )
    if volume < 0:  # consistently inward-facing triangles
        mesh.invert()
    return mesh


def object_from_dict(
    data: Mapping[str, Any], *, base_dir: Path | None = None, source: str = "<dict>"
) -> ObjectSpec:
    """Build a spec from parsed TOML; every error names the key and what is allowed.

    Args:
        data: the TOML table.
        base_dir: folder that a mesh ``file`` is relative to (default: the
            working directory).
        source: where the table came from, for messages (and `ObjectSpec.source`).

    Raises:
        ConfigError: an unknown key, a key of another shape, a missing key, a
            value of the wrong type or outside its bounds, or a bad mesh file.
    """
    if not isinstance(data, Mapping):
        raise ConfigError(f"{source}: expected a table of keys, got {_short(data)}")
    odd = [key for key in data if not isinstance(key, str)]
    if odd:
        raise ConfigError(f"{source}: keys must be strings, got {_short(odd[0])}")
    reject_unknown(data, _COMMON_KEYS + _SIZE_KEYS, source)
    shape = as_enum(Shape, require(data, "shape", source), f"{source}: shape")
    for key in _SIZE_KEYS:
        if key in data and key not in shape.keys:
            takes = ", ".join(shape.keys)
            raise ConfigError(
                f"{source}: key '{key}' does not apply to shape '{shape.value}' "
                f"(a {shape.value} takes: {takes})"
            )
    kwargs: dict[str, Any] = {
        "name": require(data, "name", source),
        "shape": shape,
        "mass_kg": require(data, "mass", source),
        "friction": data.get("friction", 1.0),
        "com_offset": data.get("com_offset", [0.0, 0.0, 0.0]),
        "source": source,
    }
    for key in shape.keys:
        value = require(data, key, source)
        if key == "file":
            if not isinstance(value, str) or not value:
                raise ConfigError(f"{source}: file: expected a file name, got {_short(value)}")
            try:
                path = Path(value).expanduser()
            except RuntimeError:  # "~user/..." of an unknown user
                path = Path(value)
            kwargs["mesh_path"] = path if path.is_absolute() else (base_dir or Path.cwd()) / path
        else:
            kwargs[key] = value
    return ObjectSpec(**kwargs)


def _toml_value(value: object) -> str:
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, bool | int):
        return str(value).lower() if isinstance(value, bool) else str(value)
    return repr(float(value))  # type: ignore[arg-type]


def object_toml(spec: ObjectSpec, *, base_dir: Path | None = None) -> str:
    """The TOML text `load_object` reads back as ``spec``.

    Args:
        spec: the object.
        base_dir: the folder the TOML file goes to; a mesh's ``file`` is written
            relative to it where it lies inside, else as an absolute path.

    Returns:
        The file's text.
    """
    lines = [f"name = {_toml_value(spec.name)}", f"shape = {_toml_value(spec.shape.value)}"]
    for key in spec.shape.keys:
        if key == "file":
            assert spec.mesh_path is not None
            path = spec.mesh_path.resolve()
            if base_dir is not None and path.is_relative_to(base_dir.resolve()):
                path = path.relative_to(base_dir.resolve())
            lines.append(f"file = {_toml_value(str(path))}")
        else:
            lines.append(f"{key} = {_toml_value(getattr(spec, key))}")
    lines += [
        f"mass = {_toml_value(spec.mass_kg)}",
        f"friction = {_toml_value(spec.friction)}",
        f"com_offset = {_toml_value(spec.com_offset)}",
    ]
    return "\n".join(lines) + "\n"


def shipped_objects() -> list[str]:
    """Names of the objects shipped with dexskill, sorted."""
    return sorted(shipped("objects", ".toml"))


def load_object(name_or_path: str | Path) -> ObjectSpec:
    """Load an object TOML file, or a shipped object by name (``"bottle"``).

    Args:
        name_or_path: a shipped object's name or a TOML file.

    Returns:
        The validated spec.

    Raises:
        ConfigError: no such file nor shipped object (the message lists the
            shipped names), or the file is invalid.
    """
    path = locate(name_or_path, folder="objects", suffix=".toml", what="object")
    return object_from_dict(load_toml(path), base_dir=path.parent, source=str(path))
