"""Which known skills fit the object in the operator's scene.

A skill is object-centric (docs/skills.md): it was demonstrated on an object, and the
assistant works in the virtual world, where the object in the operator's hand is known.
A stored skill is a candidate for the scene's object when their bounding boxes agree
within :data:`OBJECT_TOLERANCE` on every axis, sorted so that orientation does not matter:
wide enough for the other objects of ±20 % that transfer covers (docs/transfer.md). A skill
that records no object, or a scene without one, leaves every skill a candidate.
"""

from __future__ import annotations

import math

import numpy as np

from dexskill.core.config import parse_toml
from dexskill.core.errors import ConfigError
from dexskill.sim import load_object
from dexskill.sim.objects import ObjectSpec, object_from_dict
from dexskill.skills.store import SkillStore, StoredSkill

OBJECT_TOLERANCE = 0.3
"""A skill fits the scene's object when every sorted half extent is within ×(1 ± this) of its object's [-]."""


def fits_scene(
    skill_object: ObjectSpec | None, scene: ObjectSpec | None, tolerance: float = OBJECT_TOLERANCE
) -> bool:
    """Whether a skill demonstrated on ``skill_object`` is a candidate with ``scene`` in the hand.

    Args:
        skill_object: the skill's object (None: it records none, and fits every scene).
        scene: the object in the scene (None: no object, and every skill fits).
        tolerance: the relative size difference allowed per axis [-], > 0.

    Returns:
        True when the sorted bounding boxes agree within ``tolerance`` on every axis.

    Raises:
        ConfigError: ``tolerance`` is not positive.
    """
    if not tolerance > 0:
        raise ConfigError(f"the scene's object tolerance must be positive, got {tolerance}")
    if skill_object is None or scene is None:
        return True
    a = np.sort(skill_object.half_extents_m)
    b = np.sort(scene.half_extents_m)
    return bool(np.all(np.abs(np.log(a / b)) <= math.log1p(tolerance) + 1e-12))


def stored_object(stored: StoredSkill) -> ObjectSpec | None:
    """The object a stored skill was demonstrated on, from its provenance.

    Args:
        stored: the stored version.

    Returns:
        Its recorded description, else the shipped object it names; None when it records
        neither, or a description that no longer loads (the skill then fits every scene).
    """
    provenance = stored.meta.get("provenance", {})
    text, name = provenance.get("object_toml"), provenance.get("object")
    source = f"skill {stored.ref}: provenance object_toml"
    try:
        if isinstance(text, str):
            return object_from_dict(parse_toml(text, source=source), source=source)
        return load_object(str(name)) if name else None
    except ConfigError:
        return None


def skill_objects(store: SkillStore) -> dict[str, ObjectSpec | None]:
    """The object of each name's latest version with a motion: what the recogniser knows by name.

    Args:
        store: the skill store.

    Returns:
        Name → object (None: the skill records none), in name order.

    Raises:
        StoreError: SQLite failed, or a motion is damaged.
    """
    return {name: stored_object(stored) for name, (stored, _arrays) in store.motions().items()}
