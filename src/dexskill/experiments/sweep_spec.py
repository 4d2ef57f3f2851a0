"""A sweep's specification, read from TOML, and the episodes it expands into.

:func:`load_sweep_spec` reads the file (format in docs/sweeps.md); :meth:`SweepSpec.episodes`
gives the grid, the product of the axes in :data:`AXES` order (the last varies
fastest), each one an :class:`EpisodeParams` with a deterministic ``key``: a hash
of everything that makes its result, the object's file content included.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from dexskill.control import PAPER_PROTOCOL, ForceRegulation, Phase
from dexskill.control.force_regulation import FORCE_RANGE_N, ThumbTarget
from dexskill.control.protocol import protocol_from_dict
from dexskill.control.support import SupportMode
from dexskill.core.config import as_enum, as_float, as_int, load_toml, reject_unknown
from dexskill.core.errors import ConfigError
from dexskill.core.io import read_bytes
from dexskill.data import locate
from dexskill.experiments.inhand_rotation import RotationOptions
from dexskill.sim.objects import ObjectSpec, load_object
from dexskill.sim.random_objects import random_object

AXES = (
    "object",
    "protocol",
    "friction_scale",
    "mass_scale",
    "force_n",
    "thumb_force",
    "lambda_m_per_n",
    "zeta_m",
    "support",
    "seed",
)
"""The axes of a sweep, in the grid's order: ``object`` varies slowest, ``seed`` fastest."""

MAX_GRID_EPISODES = 1_000_000
"""The largest grid a spec may describe: listing it takes about 25 s."""
MAX_EPISODES = 100_000
"""The most episodes one sweep runs (the grid, or its sample): some 12 days on 2 cores at 10 s each.
A grid past it (a 200,000-value axis) stalled the sweep before its first episode."""

DEFAULTS: dict[str, Any] = {
    "protocol": "paper",
    "friction_scale": 1.0,
    "mass_scale": 1.0,
    "force_n": 5.0,
    "thumb_force": "statics",
    "lambda_m_per_n": 0.001,
    "zeta_m": 0.001,
    "support": SupportMode.FORCE.value,
    "seed": 0,
}
"""Each axis's single value when the spec does not name it: ``dexskill rotate``'s defaults."""

SCALE_RANGE = (0.1, 10.0)
"""The friction and mass scales allowed (those of ``dexskill rotate``)."""


@dataclass(frozen=True)
class ObjectSource:
    """Where an episode's object comes from: a shipped name, a TOML file, or the random family.

    Attributes:
        label: what the table shows in ``object``: the object's name.
        digest: the hash of what the object is made of: the TOML file's bytes, or
            ``random:<seed>:<i>`` for object i of the random family.
        spec: the object, read in the driver (None for a random object).
        random_seed_index: the family's seed and the object's index (None for a file).
    """

    label: str
    digest: str
    spec: ObjectSpec | None = None
    random_seed_index: tuple[int, int] | None = None

    def load(self) -> ObjectSpec:
        """The object; a random one is drawn here, in the worker, from its seed and index.

        Returns:
            The object's spec.
        """
        if self.spec is not None:
            return self.spec
        assert self.random_seed_index is not None
        seed, index = self.random_seed_index
        return random_object(np.random.default_rng([seed, index]), name=self.label)


@dataclass(frozen=True)
class EpisodeParams:
    """One episode: one rotation run's object, physics, controller settings, seed and protocol.

    Attributes:
        index: its place in the spec's fixed order (0-based).
        object: where its object comes from.
        protocol_name: ``paper``, a protocol of the spec's ``[protocols]``, or a file.
        protocol: the protocol's phases.
        friction_scale: the object's friction multiplier [-].
        mass_scale: the object's mass multiplier [-].
        force_n: F_d of index and middle [N].
        thumb_force: the thumb's target: ``statics``, or a force [N] written as text.
        lambda_m_per_n: λ of the Δd law [m/N].
        zeta_m: ζ, the rotation step [m].
        support: what the thumb regulates.
        seed: the tactile noise seed.
    """

    index: int
    object: ObjectSource
    protocol_name: str
    protocol: tuple[Phase, ...]
    friction_scale: float
    mass_scale: float
    force_n: float
    thumb_force: str
    lambda_m_per_n: float
    zeta_m: float
    support: SupportMode
    seed: int
    key: str = field(init=False)
    """16 hex digits of the SHA-256 of :meth:`identity`: the episode's name in a results table."""

    def __post_init__(self) -> None:
        text = json.dumps(self.identity(), sort_keys=True)
        object.__setattr__(self, "key", hashlib.sha256(text.encode()).hexdigest()[:16])

    def identity(self) -> dict[str, Any]:
        """Everything that makes this episode's result, as plain JSON values (its place apart).

        Returns:
            The axes' values, the object's digest and the protocol's phases.
        """
        return {
            **self.columns(),
            "object_digest": self.object.digest,
            "protocol_phases": [
                [p.direction.name.lower(), p.until_limit, p.iterations] for p in self.protocol
            ],
        }

    def columns(self) -> dict[str, Any]:
        """The episode's parameters as the results table's columns, one per axis.

        Returns:
            axis name → value (numbers, text).
        """
        return {
            "object": self.object.label,
            "protocol": self.protocol_name,
            "friction_scale": self.friction_scale,
            "mass_scale": self.mass_scale,
            "force_n": self.force_n,
            "thumb_force": self.thumb_force,
            "lambda_m_per_n": self.lambda_m_per_n,
            "zeta_m": self.zeta_m,
            "support": self.support.value,
            "seed": self.seed,
        }

    def regulation(self) -> ForceRegulation:
        """The force targets: F_d on index and middle, the thumb's as ``thumb_force`` says.

        Returns:
            The regulation both the closing routine and the controller follow.
        """
        if self.thumb_force == ThumbTarget.STATICS.value:
            return ForceRegulation(target_n=self.force_n, thumb=ThumbTarget.STATICS)
        return ForceRegulation(target_n=(self.force_n, self.force_n, float(self.thumb_force)))

    def options(self, *, wall_limit_s: float) -> RotationOptions:
        """The run's options, equal to ``dexskill rotate``'s for the same values.

        Args:
            wall_limit_s: the run's wall-clock limit [s].

        Returns:
            The options.
        """
        base = RotationOptions(
            protocol=self.protocol,
            seed=self.seed,
            friction_scale=self.friction_scale,
            mass_scale=self.mass_scale,
            wall_limit_s=wall_limit_s,
        )
        controller = dataclasses.replace(
            base.controller, lambda_m_per_n=self.lambda_m_per_n, zeta_m=self.zeta_m, support=self.support
        )
        return dataclasses.replace(base, controller=controller).with_regulation(self.regulation())


@dataclass(frozen=True)
class SweepSpec:
    """A sweep: the axes' values, optional variations and sampling, and per-episode limits.

    Attributes:
        name: the sweep's name (summary titles).
        source: the spec file (messages, relative paths).
        axes: each axis of :data:`AXES` → its values, in order (already checked).
        variations: tables over some axes; those axes then take each table in
            turn instead of their product (empty: the plain product).
        objects: every object of the ``object`` axis, in order.
        protocols: each protocol name used → its phases.
        sample: draw this many episodes of the grid (0: every one), keeping the grid's order.
        sample_seed: the seed of that draw.
        timeout_s: an episode's wall-clock limit [s]; beyond it the episode is a timeout.
        success_deg: an episode succeeds when grasped, not dropped, and every turning
            phase turned at least this far its way [deg].
        runtime_env: Ray's runtime environment for ``--ray`` (``[ray.runtime_env]``).
    """

    name: str
    source: str
    axes: Mapping[str, tuple[Any, ...]]
    variations: tuple[Mapping[str, Any], ...]
    objects: tuple[ObjectSource, ...]
    protocols: Mapping[str, tuple[Phase, ...]]
    sample: int = 0
    sample_seed: int = 0
    timeout_s: float = 300.0
    success_deg: float = 10.0
    runtime_env: Mapping[str, Any] = field(default_factory=dict)

    def grid_size(self) -> int:
        """How many episodes the full grid holds, before sampling.

        Returns:
            The count.
        """
        crossed = int(np.prod([len(values) for values in self.axes.values()]))
        return len(self.objects) * crossed * max(1, len(self.variations))

    def episodes(self) -> list[EpisodeParams]:
        """The episodes in the spec's fixed order, sampled if the spec asks.

        Returns:
            The episodes; ``index`` numbers them in this order.
        """
        varied = sorted({a for v in self.variations for a in v}, key=AXES.index)
        position = AXES.index(varied[0]) if varied else len(AXES)
        crossed = [a for a in AXES if a not in varied]
        before = [a for a in crossed if AXES.index(a) < position]
        after = [a for a in crossed if AXES.index(a) > position]

        def values(axis: str) -> Sequence[Any]:
            return self.objects if axis == "object" else self.axes[axis]

        rows: list[dict[str, Any]] = []
        groups = [dict(v) for v in self.variations] or [{}]
        for head in itertools.product(*(values(a) for a in before)):
            for group in groups:
                for tail in itertools.product(*(values(a) for a in after)):
                    rows.append(
                        {
                            **dict(zip(before, head, strict=True)),
                            **group,
                            **dict(zip(after, tail, strict=True)),
                        }
                    )
        if self.sample:
            chosen = np.random.default_rng(self.sample_seed).choice(len(rows), self.sample, replace=False)
            rows = [rows[i] for i in sorted(int(i) for i in chosen)]
        return [
            EpisodeParams(
                index=i,
                object=row["object"],
                protocol_name=row["protocol"],
                protocol=self.protocols[row["protocol"]],
                friction_scale=row["friction_scale"],
                mass_scale=row["mass_scale"],
                force_n=row["force_n"],
                thumb_force=row["thumb_force"],
                lambda_m_per_n=row["lambda_m_per_n"],
                zeta_m=row["zeta_m"],
                support=SupportMode(row["support"]),
                seed=row["seed"],
            )
            for i, row in enumerate(rows)
        ]


_TOP_KEYS = ("sweep", "axes", "variation", "protocols", "ray")
_SWEEP_KEYS = ("name", "sample", "sample_seed", "timeout_s", "success_deg")


def _check_value(axis: str, value: Any, where: str) -> Any:
    """One axis value, checked and in its canonical form (numbers as float, a thumb force as text)."""
    if axis in ("friction_scale", "mass_scale"):
        return as_float(value, where, minimum=SCALE_RANGE[0], maximum=SCALE_RANGE[1])
    if axis == "force_n":
        return as_float(value, where, minimum=FORCE_RANGE_N[0], maximum=FORCE_RANGE_N[1], unit="N")
    if axis == "thumb_force":
        if value == ThumbTarget.STATICS.value:
            return value
        if isinstance(value, str):
            raise ConfigError(f"{where}: expected 'statics' or a force [N], got {value!r}")
        return repr(as_float(value, where, minimum=FORCE_RANGE_N[0], maximum=FORCE_RANGE_N[1], unit="N"))
    if axis in ("lambda_m_per_n", "zeta_m"):
        number = as_float(value, where, minimum=0.0, maximum=0.01)
        if number <= 0:
            raise ConfigError(f"{where}: must be > 0, got {number:g}")
        return number
    if axis == "support":
        return as_enum(SupportMode, value, where).value
    if axis == "seed":
        return as_int(value, where, minimum=0, maximum=2**32 - 1)
    if not isinstance(value, str) or not value:
        raise ConfigError(f"{where}: expected a name or a file, got {value!r}")
    return value


def _objects(entries: Sequence[Any], base_dir: Path, where: str) -> tuple[ObjectSource, ...]:
    """The ``object`` axis: shipped names, TOML files (relative to the spec) and ``random:N:seed``."""
    out: list[ObjectSource] = []
    for i, entry in enumerate(entries):
        at = f"{where}[{i}]"
        if not isinstance(entry, str) or not entry:
            raise ConfigError(f"{at}: expected a shipped name, a TOML file or 'random:N:seed', got {entry!r}")
        if entry.startswith("random:"):
            parts = entry.split(":")
            if len(parts) != 3:
                raise ConfigError(f"{at}: write random objects as 'random:N:seed', got {entry!r}")
            try:
                count, seed = int(parts[1]), int(parts[2])
            except ValueError:
                raise ConfigError(
                    f"{at}: N and seed of 'random:N:seed' must be integers, got {entry!r}"
                ) from None
            as_int(count, f"{at} (N)", minimum=1, maximum=10_000)
            as_int(seed, f"{at} (seed)", minimum=0, maximum=2**32 - 1)
            out += [
                ObjectSource(f"random-{seed}-{k}", f"random:{seed}:{k}", None, (seed, k))
                for k in range(count)
            ]
            continue
        beside = base_dir / entry
        try:
            path = locate(
                beside if beside.exists() else entry, folder="objects", suffix=".toml", what="object"
            )
            spec = load_object(path)
        except ConfigError as exc:
            raise ConfigError(f"{at}: {exc}") from None
        digest = hashlib.sha256(read_bytes(path, what="object file")).hexdigest()
        out.append(ObjectSource(spec.name, digest, spec))
    labels = [o.label for o in out]
    doubled = sorted({n for n in labels if labels.count(n) > 1})
    if doubled:
        raise ConfigError(f"{where}: the object {doubled[0]!r} is named twice; give each object once")
    return tuple(out)


def _protocols(data: Any, names: Sequence[str], base_dir: Path, source: str) -> dict[str, tuple[Phase, ...]]:
    """Each protocol the ``protocol`` axis names: ``paper``, an inline ``[protocols.NAME]``, or a file."""
    from dexskill.control.protocol import load_protocol

    inline = data if isinstance(data, dict) else {}
    if not isinstance(data, dict) and data is not None:
        raise ConfigError(f"{source}: [protocols] must be a table of named protocols")
    out: dict[str, tuple[Phase, ...]] = {}
    for name in names:
        if name in inline:
            out[name] = protocol_from_dict(inline[name], source=f"{source}: protocols.{name}")
        elif name == "paper":
            out[name] = PAPER_PROTOCOL
        else:
            path = base_dir / name
            if not path.is_file():
                known = ", ".join(["paper", *sorted(inline)])
                raise ConfigError(
                    f"{source}: axes.protocol: {name!r} is no protocol of [protocols] nor a file; "
                    f"allowed: {known}"
                )
            out[name] = load_protocol(path)
    return out


def sweep_spec_from_dict(data: Mapping[str, Any], *, base_dir: Path, source: str) -> SweepSpec:
    """A sweep specification from parsed TOML.

    Args:
        data: the parsed file: ``[sweep]``, ``[axes]``, ``[[variation]]``, ``[protocols.NAME]``, ``[ray]``.
        base_dir: the folder relative object and protocol files are found in.
        source: what heads every message (the file's path).

    Returns:
        The checked spec.

    Raises:
        ConfigError: an unknown key, a value out of range, an unknown object or protocol,
            a variation naming an axis also listed in ``[axes]`` with several values;
            the message names the field and what is allowed.
    """
    reject_unknown(data, _TOP_KEYS, source)
    head = data.get("sweep", {})
    if not isinstance(head, dict):
        raise ConfigError(f"{source}: [sweep] must be a table")
    reject_unknown(head, _SWEEP_KEYS, f"{source}: [sweep]")
    given = data.get("axes")
    if isinstance(given, dict):
        reject_unknown(given, AXES, f"{source}: [axes]")
    if not isinstance(given, dict) or "object" not in given:
        raise ConfigError(
            f"{source}: [axes] needs 'object', a list of shipped names, files or 'random:N:seed'"
        )
    variations_in = data.get("variation", [])
    if not isinstance(variations_in, list) or not all(isinstance(v, dict) for v in variations_in):
        raise ConfigError(f"{source}: variation must be an array of tables ([[variation]])")
    axes: dict[str, tuple[Any, ...]] = {}
    for axis in AXES[1:]:
        raw = given.get(axis, DEFAULTS[axis])
        listed = raw if isinstance(raw, list) else [raw]
        if not listed:
            raise ConfigError(f"{source}: axes.{axis}: needs at least one value")
        axes[axis] = tuple(_check_value(axis, v, f"{source}: axes.{axis}[{i}]") for i, v in enumerate(listed))
    variations = []
    for i, table in enumerate(variations_in):
        where = f"{source}: variation {i + 1}"
        if not table:
            raise ConfigError(f"{where}: names no axis; allowed: {', '.join(AXES[1:])}")
        reject_unknown(table, AXES[1:], where)
        variations.append({a: _check_value(a, v, f"{where}: {a}") for a, v in table.items()})
    varied = {a for v in variations for a in v}
    for axis in sorted(varied):
        if len(axes[axis]) > 1:
            raise ConfigError(
                f"{source}: axes.{axis} lists {len(axes[axis])} values and [[variation]] sets it too; "
                "give the axis one value (the variations' default) or leave it to the variations"
            )
    variations = [{a: v.get(a, axes[a][0]) for a in sorted(varied, key=AXES.index)} for v in variations]
    objects_in = given["object"] if isinstance(given["object"], list) else [given["object"]]
    if not objects_in:
        raise ConfigError(f"{source}: axes.object: needs at least one object")
    objects = _objects(objects_in, base_dir, f"{source}: axes.object")
    protocol_names = sorted({*axes["protocol"], *(v["protocol"] for v in variations if "protocol" in v)})
    protocols = _protocols(data.get("protocols"), protocol_names, base_dir, source)
    ray = data.get("ray", {})
    if not isinstance(ray, dict):
        raise ConfigError(f"{source}: [ray] must be a table")
    reject_unknown(ray, ("runtime_env",), f"{source}: [ray]")
    runtime_env = ray.get("runtime_env", {})
    if not isinstance(runtime_env, dict):
        raise ConfigError(f"{source}: ray.runtime_env must be a table (Ray's runtime_env keys)")
    name = head.get("name", Path(source).stem)
    if not isinstance(name, str) or not name:
        raise ConfigError(f"{source}: sweep.name must be a non-empty string")
    spec = SweepSpec(
        name=name,
        source=source,
        axes=axes,
        variations=tuple(variations),
        objects=objects,
        protocols=protocols,
        sample=as_int(head.get("sample", 0), f"{source}: sweep.sample", minimum=0),
        sample_seed=as_int(head.get("sample_seed", 0), f"{source}: sweep.sample_seed", minimum=0),
        timeout_s=as_float(head.get("timeout_s", 300.0), f"{source}: sweep.timeout_s", minimum=1.0, unit="s"),
        success_deg=as_float(head.get("success_deg", 10.0), f"{source}: sweep.success_deg", minimum=0.0),
        runtime_env=runtime_env,
    )
    grid = spec.grid_size()
    if spec.sample > grid:
        raise ConfigError(f"{source}: sweep.sample ({spec.sample}) exceeds the grid's {grid} episodes")
    if grid > MAX_GRID_EPISODES:
        raise ConfigError(
            f"{source}: the grid holds {grid} episodes, at most {MAX_GRID_EPISODES} are listed; "
            "give the axes fewer values"
        )
    if (spec.sample or grid) > MAX_EPISODES:
        raise ConfigError(
            f"{source}: the sweep runs {spec.sample or grid} episodes, at most {MAX_EPISODES}; "
            "give the axes fewer values or set sweep.sample"
        )
    return spec


def load_sweep_spec(path: str | Path) -> SweepSpec:
    """Read a sweep specification file.

    Args:
        path: the TOML file.

    Returns:
        The checked spec; relative object and protocol files are found beside it.

    Raises:
        ConfigError: the file is unreadable or invalid; the message names the file and the field.
    """
    path = Path(path)
    return sweep_spec_from_dict(load_toml(path), base_dir=path.parent, source=str(path))
