"""A planned grasp as a value: `GraspPlan`, its JSON, and the cache it is kept in by content.

`plan_key` hashes what an object is made of; `cache_dir` is where plans are kept;
`Acceptance` is the shape of the further test a caller may give the planner.
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from dexskill.control import Closing
from dexskill.core.errors import ConfigError
from dexskill.hands import Finger
from dexskill.planning.setup import GraspSetup
from dexskill.planning.tripod import PadPlacement
from dexskill.sim.objects import ObjectSpec

PLANNER_VERSION = 12
"""Part of every cache key: a change to the planner that changes its plans bumps it."""


class Acceptance(Protocol):
    """A further test of a setup that holds, named for the plan cache."""

    @property
    def name(self) -> str:
        """The test's name, part of the plan cache's key."""
        ...

    def __call__(self, setup: GraspSetup) -> bool:
        """Whether ``setup`` passes."""
        ...


@dataclass(frozen=True)
class GraspPlan:
    """A planned initial grasp, or why the hand cannot hold the object.

    Attributes:
        object_name: the object's name.
        feasible: a tripod was found that holds.
        reason: why none was; None when feasible.
        setup: the preshape and the object's pose (None when infeasible).
        contacts: where each pad meets the object, index, middle, thumb.
        epsilon: the Ferrari–Canny ε of the planned contacts, at the worst friction.
        statics_floor_n: the smallest max |F − F_d| of index and middle that
            statics allows on them, thumb free, at the worst friction and mass [N].
        thumb_force_n: the thumb's force in that balance [N].
        seconds: how long planning took [s].
        cached: the plan came from the cache.
    """

    object_name: str
    feasible: bool
    reason: str | None
    setup: GraspSetup | None
    contacts: tuple[PadPlacement, ...] = ()
    epsilon: float = 0.0
    statics_floor_n: float = float("inf")
    thumb_force_n: float = float("nan")
    seconds: float = 0.0
    cached: bool = False

    def to_json(self) -> dict[str, Any]:
        """The document ``dexskill plan-grasp --json`` prints (metres, radians, newtons)."""
        setup = self.setup
        return {
            "object": self.object_name,
            "feasible": self.feasible,
            "reason": self.reason,
            "object_pos_m": setup.object_pos.tolist() if setup is not None else None,
            "object_quat_wxyz": setup.object_quat.tolist() if setup is not None else None,
            "q_preshape_rad": setup.q_preshape.tolist() if setup is not None else None,
            "closing": setup.closing.value if setup is not None else None,
            "epsilon": self.epsilon,
            "statics_floor_n": self.statics_floor_n if np.isfinite(self.statics_floor_n) else None,
            "thumb_force_n": self.thumb_force_n if np.isfinite(self.thumb_force_n) else None,
            "contacts": [
                {
                    "finger": c.finger.label,
                    "position_m": c.point_palm.tolist(),
                    "normal": c.normal_palm.tolist(),
                    "pad_offset_mm": (c.pad_offset_m * 1000.0).tolist(),
                    "gap_mm": c.gap_m * 1000.0,
                }
                for c in self.contacts
            ],
            "seconds": self.seconds,
            "cached": self.cached,
        }

    @classmethod
    def from_json(cls, doc: dict[str, Any]) -> GraspPlan:
        """The plan `to_json` wrote.

        Args:
            doc: the parsed document.

        Returns:
            The plan, marked cached. A document without ``closing`` (written before plans
            recorded it, as the shipped ``data/plans`` files) closes towards the thumb, the
            closing its trial used.

        Raises:
            ConfigError: a key is missing or malformed.
        """
        try:
            setup = None
            if doc["feasible"]:
                setup = GraspSetup(
                    np.array(doc["q_preshape_rad"], dtype=float),
                    np.array(doc["object_pos_m"], dtype=float),
                    np.array(doc["object_quat_wxyz"], dtype=float),
                    thumb_along_pad=True,
                    closing=Closing(doc.get("closing") or Closing.TOWARDS_THUMB.value),
                )
            contacts = tuple(
                PadPlacement(
                    Finger[c["finger"].upper()],
                    np.array(c["position_m"], dtype=float),
                    np.array(c["normal"], dtype=float),
                    np.array(c["pad_offset_mm"], dtype=float) / 1000.0,
                    float(c["gap_mm"]) / 1000.0,
                )
                for c in doc["contacts"]
            )
            floor = doc["statics_floor_n"]
            thumb = doc["thumb_force_n"]
            return cls(
                object_name=str(doc["object"]),
                feasible=bool(doc["feasible"]),
                reason=doc["reason"],
                setup=setup,
                contacts=contacts,
                epsilon=float(doc["epsilon"]),
                statics_floor_n=float("inf") if floor is None else float(floor),
                thumb_force_n=float("nan") if thumb is None else float(thumb),
                seconds=float(doc["seconds"]),
                cached=True,
            )
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            raise ConfigError(f"a cached grasp plan is malformed: {exc!r}") from None


def cache_dir() -> Path:
    """Where plans are cached: ``$DEXSKILL_CACHE/plans``, else ``~/.cache/dexskill/plans``."""
    root = os.environ.get("DEXSKILL_CACHE")
    return (Path(root) if root else Path.home() / ".cache" / "dexskill") / "plans"


def plan_key(
    spec: ObjectSpec,
    force_n: float,
    seed: int,
    accept: str = "",
    closing: Closing = Closing.TOWARDS_THUMB,
) -> str:
    """The cache key of a plan: a hash of the object's make, F_d, the seed, the closing and the planner.

    Args:
        spec: the object; its name and source do not enter the key, a mesh file's bytes do.
        force_n: F_d [N].
        seed: the planner's seed.
        accept: the name of the further acceptance test, if any.
        closing: the closing the trial and the further test close by (a plan judged by one
            closing says nothing of how another holds or turns it).

    Returns:
        24 hex digits.
    """
    h = hashlib.sha256()
    fields: list[Any] = [
        PLANNER_VERSION,
        spec.shape.value,
        spec.mass_kg,
        spec.friction,
        force_n,
        seed,
        accept,
        closing.value,
    ]
    fields += [np.asarray(spec.com_offset).tolist(), spec.radius, spec.height, spec.sides]
    for array in (spec.size, spec.profile):
        fields.append(None if array is None else np.asarray(array).tolist())
    h.update(json.dumps(fields).encode())
    if spec.mesh_path is not None:
        h.update(Path(spec.mesh_path).read_bytes())
    return h.hexdigest()[:24]
