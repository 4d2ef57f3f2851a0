"""Reading recordings: :func:`load_episode`, :func:`list_episodes` and :func:`inspect_recording`.

An incomplete episode (its writer was killed, crashed or raised before ending
it) loads as the steps the file holds, and :attr:`Episode.note` says so. A
recording/1 file has no true contacts: they load as NaN, and
:attr:`Episode.has_truth_contacts` is False. :meth:`Episode.object_spec` rebuilds
the object from the episode's attributes.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from dexskill.core.config import parse_toml
from dexskill.core.errors import ConfigError, StoreError
from dexskill.sim.objects import ObjectSpec, object_from_dict
from dexskill.sim.recording_file import SCHEMA_ATTR, episode_names, open_for_reading, python_attrs
from dexskill.sim.step_record import StepRecord
from dexskill.sim.step_schema import FIELD_NAMES, STEP_FIELDS, TRUTH_FIELDS, check_step_fields

_SCHEMAS_WITHOUT_TRUTH = ("recording/1",)
"""Schemas whose episodes lack :data:`TRUTH_FIELDS`; the reader gives them NaN."""


@dataclass(frozen=True)
class EpisodeInfo:
    """What a recording holds of one episode.

    Attributes:
        name: the episode group's name.
        n_steps: steps stored, the common length of its datasets.
        complete: the episode was ended (``end_episode``, ``close``, a
            ``with`` block left normally); False when its writer was killed or
            raised before ending it.
    """

    name: str
    n_steps: int
    complete: bool


@dataclass(frozen=True)
class RecordingInfo:
    """The state of a recording file, read without loading its steps (:func:`inspect_recording`).

    Attributes:
        path: the file.
        closed: its writer closed it. False for the leftover of a writer that
            was killed or crashed (or one that is still writing).
        episodes: its episodes, in recording order.
    """

    path: Path
    closed: bool
    episodes: tuple[EpisodeInfo, ...]

    @property
    def complete(self) -> bool:
        """The writer closed the file and ended every episode."""
        return self.closed and all(episode.complete for episode in self.episodes)

    def describe(self) -> str:
        """One line: complete or not, and how many steps each episode holds."""
        parts = [
            f"{e.name!r} {e.n_steps} steps" + ("" if e.complete else " (incomplete)") for e in self.episodes
        ]
        held = ", ".join(parts) if parts else "no episodes"
        if self.complete:
            return f"{self.path}: complete recording, {held}"
        why = (
            "its writer did not close it (killed or crashed?)"
            if not self.closed
            else "an episode was not ended"
        )
        return f"{self.path}: incomplete recording, {why}; it holds {held}"


def _episode_length(group: h5py.Group) -> int:
    """Steps an episode holds: the shortest of its datasets (a killed writer may have grown some first)."""
    lengths = [
        group[spec.name].shape[0] for spec in STEP_FIELDS if isinstance(group.get(spec.name), h5py.Dataset)
    ]
    return min(lengths, default=0)


def inspect_recording(path: str | Path) -> RecordingInfo:
    """Whether a recording is complete, and how many steps each episode holds, without loading them.

    Args:
        path: the recording.

    Returns:
        The file's state and each episode's length and completeness.

    Raises:
        StoreError: the file is missing, not HDF5, truncated or of another schema (as
            :func:`load_episode`).
    """
    file, p, closed = open_for_reading(path)
    with file:
        try:
            episodes = tuple(
                EpisodeInfo(
                    name=name,
                    n_steps=_episode_length(file[name]),
                    complete=bool(file[name].attrs.get("complete", False)),
                )
                for name in episode_names(file)
            )
        except (OSError, KeyError, RuntimeError) as exc:
            raise StoreError(f"cannot read the episodes of {p} (corrupt?): {exc}") from exc
    return RecordingInfo(path=p, closed=closed, episodes=episodes)


@dataclass(frozen=True, eq=False)
class Episode:
    """A loaded episode: one read-only array per field of :data:`STEP_FIELDS`, first axis = step.

    ``attrs`` holds the episode group's attributes as Python scalars,
    including ``n_steps`` and ``complete``, and, for a world's recording, what
    ``World.episode_attrs`` wrote (``object``, ``object_toml``, ``hand``, ``mu``).
    For an incomplete episode (its writer was killed or raised before ending it)
    ``attrs["n_steps"]`` is the number of steps the file holds, and :attr:`note`
    says so. An episode of a recording/1 file holds NaN in the truth fields.
    """

    name: str
    attrs: dict[str, Any]
    t_s: np.ndarray
    q_cmd: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    tau: np.ndarray
    tactile_counts: np.ndarray
    contact_point_palm: np.ndarray
    contact_force_n: np.ndarray
    truth_point_world: np.ndarray
    truth_normal_world: np.ndarray
    truth_force_n: np.ndarray
    object_pos: np.ndarray
    object_quat: np.ndarray
    object_vel: np.ndarray

    def __post_init__(self) -> None:
        n = np.shape(self.t_s)[0] if np.ndim(self.t_s) == 1 else -1
        for spec in STEP_FIELDS:
            array = np.asarray(getattr(self, spec.name), dtype=spec.dtype)
            if n < 0 or array.shape != (n, *spec.shape):
                raise ConfigError(
                    f"Episode.{spec.name} must have shape (n_steps, *{spec.shape}) with n_steps "
                    f"from t_s, got {array.shape}"
                )
            array.flags.writeable = False
            object.__setattr__(self, spec.name, array)

    @property
    def n_steps(self) -> int:
        """The steps the episode holds."""
        return int(self.t_s.shape[0])

    @property
    def complete(self) -> bool:
        """The episode was ended by its recorder; False for what a killed or failed run left."""
        return bool(self.attrs.get("complete", False))

    @property
    def note(self) -> str | None:
        """None for a complete episode; otherwise one line saying what the file holds of it."""
        if self.complete:
            return None
        until = f", t_s up to {self.t_s[-1]:.3f} s" if self.n_steps else ""
        return (
            f"episode {self.name!r} is incomplete: its recorder never ended it (killed, crashed or "
            f"raised); it holds {self.n_steps} steps{until}"
        )

    @property
    def has_truth_contacts(self) -> bool:
        """The episode holds the pads' true contacts: ``truth_force_n`` is finite at every step.

        False for an episode of a recording/1 file (written before the truth fields,
        which then read as NaN) and for an episode without steps.
        """
        return self.n_steps > 0 and bool(np.isfinite(self.truth_force_n).all())

    def object_spec(self) -> ObjectSpec | None:
        """The object the episode was recorded with, rebuilt from its ``object_toml`` attribute.

        A mesh object's TOML names its mesh file by absolute path: the file must still be
        there.

        Returns:
            The spec, its ``source`` naming the episode; None when the episode has no
            ``object_toml`` (the hand alone, or a recording not made by a World).

        Raises:
            ConfigError: the attribute is not TOML text or not a valid object; the message
                names the episode.
        """
        text = self.attrs.get("object_toml")
        if text is None:
            return None
        source = f"episode {self.name!r}: attribute object_toml"
        if not isinstance(text, str):
            raise ConfigError(f"{source}: expected TOML text, got {type(text).__name__}")
        return object_from_dict(parse_toml(text, source=source), source=source)

    def __len__(self) -> int:
        return self.n_steps

    def step(self, i: int) -> StepRecord:
        """Step ``i`` as a StepRecord (for replay).

        Args:
            i: the step's index; negative counts from the end.

        Returns:
            The step, validated.

        Raises:
            ConfigError: ``i`` outside the episode.
        """
        if not -self.n_steps <= i < self.n_steps:
            raise ConfigError(f"step index must lie in 0…{self.n_steps - 1}, got {i}")
        return StepRecord(**{name: getattr(self, name)[i] for name in FIELD_NAMES})


check_step_fields(Episode, before=("name", "attrs"))


def list_episodes(path: str | Path) -> list[str]:
    """Episode names in the recording, in the order they were recorded.

    Args:
        path: the recording.

    Returns:
        The names.

    Raises:
        StoreError: the file is missing, not a readable recording, or its episodes cannot
            be read.
    """
    file, p, _ = open_for_reading(path)
    with file:
        try:
            return episode_names(file)
        except (OSError, KeyError) as exc:
            raise StoreError(f"cannot read the episodes of {p}: {exc}") from exc


def load_episode(path: str | Path, name: str | None = None) -> Episode:
    """Read one episode.

    An incomplete episode (``complete = False``: a writer killed, crashed or
    raised before ending it) loads as the steps the file holds, the shortest of
    its datasets, and :attr:`Episode.note` says so; :func:`inspect_recording`
    tells the same without loading.

    Args:
        path: the recording.
        name: the episode; None reads the first (usually the only) one.

    Returns:
        The episode's steps, field by field, and its attributes.

    Raises:
        StoreError: the file is missing, not HDF5, truncated, of another schema, lacks the
            episode (the message lists those it holds), or a dataset has the wrong shape or
            dtype (or, in a complete episode, length).
    """
    file, p, _ = open_for_reading(path)
    with file:
        try:
            names = episode_names(file)
            if not names:
                raise StoreError(f"{p} holds no episodes")
            if name is None:
                name = names[0]
            elif name not in names:
                raise StoreError(f"no episode {name!r} in {p}; it holds: {', '.join(names)}")
            group = file[name]
            without_truth = _schema(file) in _SCHEMAS_WITHOUT_TRUTH
            arrays: dict[str, np.ndarray] = {}
            for spec in STEP_FIELDS:
                dataset = group.get(spec.name)
                if dataset is None and without_truth and spec.name in TRUTH_FIELDS:
                    continue  # filled with NaN below, once the episode's length is known
                if not isinstance(dataset, h5py.Dataset):
                    raise StoreError(f"episode {name!r} in {p} has no dataset {spec.name!r}")
                if dataset.ndim != 1 + len(spec.shape) or dataset.shape[1:] != spec.shape:
                    raise StoreError(
                        f"episode {name!r} in {p}: {spec.name} has shape {dataset.shape}, "
                        f"expected (n_steps, *{spec.shape})"
                    )
                if dataset.dtype != spec.dtype:
                    raise StoreError(
                        f"episode {name!r} in {p}: {spec.name} has dtype {dataset.dtype}, "
                        f"expected {spec.dtype}"
                    )
                arrays[spec.name] = dataset[()]
            lengths = {field_name: a.shape[0] for field_name, a in arrays.items()}
            attrs = python_attrs(group.attrs)
            if not attrs.get("complete", False):
                # A killed writer may have grown some datasets before the others.
                n = min(lengths.values())
                arrays = {field_name: a[:n] for field_name, a in arrays.items()}
                attrs["n_steps"] = n
            elif len(set(lengths.values())) != 1:
                raise StoreError(f"episode {name!r} in {p}: datasets differ in length: {lengths}")
            n_steps = min(lengths.values())
            for spec in STEP_FIELDS:
                if spec.name not in arrays:
                    arrays[spec.name] = np.full((n_steps, *spec.shape), np.nan)
        except (OSError, KeyError, RuntimeError) as exc:
            raise StoreError(f"cannot read episode {name!r} from {p} (corrupt?): {exc}") from exc
    return Episode(name=name, attrs=attrs, **arrays)


def _schema(file: h5py.File) -> str:
    """The schema the file's root names (`open_for_reading` has accepted it)."""
    version = file.attrs[SCHEMA_ATTR]
    return version.decode() if isinstance(version, bytes) else str(version)
