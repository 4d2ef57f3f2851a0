"""Skills stored with the hand motion the assistant knows them by.

:func:`put_demonstration` stores a skill extracted from a demonstration together with
that demonstration's :class:`~dexskill.skills.motion_model.MotionModel`, merged with the
motion of the name's previous versions, so that the latest version's motion holds every
demonstration of the skill. :func:`add_demonstration` adds a demonstration's motion to a
stored version without a new skill, and :func:`load_motions` gives the recogniser its models.
"""

from __future__ import annotations

import numpy as np

from dexskill.skills.model import Skill
from dexskill.skills.motion_model import MotionModel
from dexskill.skills.store import SkillStore, StoredSkill


def put_demonstration(
    store: SkillStore, name: str, skill: Skill, motion: MotionModel, tags: dict[str, str] | None = None
) -> StoredSkill:
    """Store a new version of ``name`` with its demonstration's motion merged into the name's motion.

    A skill the latest version already holds (the same demonstration stored again) adds
    no version and no demonstration to its motion.

    Args:
        store: the skill store.
        name: the skill's name.
        skill: the extracted skill.
        motion: the demonstration's motion.
        tags: the skill's tags.

    Returns:
        The stored version.

    Raises:
        ConfigError: a name or a part is not allowed.
        StoreError: the store failed, or a stored motion is damaged.
    """
    meta, arrays = skill.to_parts()
    with store.batch():
        previous = store.motions().get(name)
        stored = store.put(name, meta, arrays, tags)
        if stored.added:
            merged = motion if previous is None else _model(previous[1], previous[0].ref).merged(motion)
            store.set_motion(stored.ref, merged.to_arrays())
        elif store.motion(stored.ref) is None:
            store.set_motion(stored.ref, motion.to_arrays())
    return stored


def add_demonstration(store: SkillStore, ref: str, motion: MotionModel) -> StoredSkill:
    """Merge a further demonstration's motion into a stored version's (no new skill version).

    Args:
        store: the skill store.
        ref: the version (``name`` for the latest).
        motion: the demonstration's motion.

    Returns:
        The version.

    Raises:
        StoreError: no such skill, or its motion is damaged.
    """
    with store.batch():
        stored = store.info(ref)
        current = store.motion(stored.ref)
        merged = motion if current is None else _model(current, stored.ref).merged(motion)
        return store.set_motion(stored.ref, merged.to_arrays())


def load_motions(store: SkillStore) -> dict[str, MotionModel]:
    """Each name's latest motion, for the recogniser.

    Args:
        store: the skill store.

    Returns:
        Name → model, in name order.

    Raises:
        StoreError: a stored motion is damaged.
    """
    return {name: _model(arrays, stored.ref) for name, (stored, arrays) in store.motions().items()}


def _model(arrays: dict[str, np.ndarray], ref: str) -> MotionModel:
    return MotionModel.from_arrays(arrays, where=f"the motion of {ref}")
