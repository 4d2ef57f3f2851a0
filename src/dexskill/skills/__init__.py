"""The skill layer of seed 000's IAS: the skill database so far.

`SkillStore` keeps versioned skills (meta, arrays, tags) in one SQLite file and
exchanges them as ``.skill.h5`` files. The skill model, transfer and the
assistant come here in later changes. The runs that produce results live in
`dexskill.experiments`.
"""

from dexskill.skills.skill_file import read_skill_file
from dexskill.skills.store import SkillData, SkillStore, StoredSkill, db_path, default_db_path, parse_ref

__all__ = [
    "SkillData",
    "SkillStore",
    "StoredSkill",
    "db_path",
    "default_db_path",
    "parse_ref",
    "read_skill_file",
]
