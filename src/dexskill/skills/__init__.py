"""The skill layer of seed 000's IAS: the skill model, its extraction from demonstrations, the database.

A `Skill` is what a demonstration leaves once the hand is taken away: the object's
path, the contacts on it with their roles, states and phases, the external wrench and
W(t), G(t), c(t). `extract` makes one from a world recording; `SkillStore` keeps
versioned skills in one SQLite file and exchanges them as ``.skill.h5`` files; the
starter library (`seed_library`) fills a store from scripted demonstrations; `transfer`
plans a skill for another hand and `execute` runs the plan in the world. The runs
that reproduce the papers' results live in `dexskill.experiments`.
"""

from dexskill.skills.demonstration import Demonstration, demonstration_from_episode
from dexskill.skills.execute import ExecutionResult, execute
from dexskill.skills.extract import ExtractionSettings, extract, extract_demonstration
from dexskill.skills.hand_ik import HandIK, IKSolution
from dexskill.skills.model import Skill, SkillInstant
from dexskill.skills.phases import ContactState, Phase, PhaseContact, Role, SkillContact
from dexskill.skills.plot import plot_skill
from dexskill.skills.run import SkillRun, hand_for, run_skill
from dexskill.skills.skill_file import read_skill_file
from dexskill.skills.starter import seed_library, starter_scripts
from dexskill.skills.store import SkillData, SkillStore, StoredSkill, db_path, default_db_path, parse_ref
from dexskill.skills.transfer import TransferPlan, assign_fingers, skill_object, transfer

__all__ = [
    "ContactState",
    "Demonstration",
    "ExecutionResult",
    "ExtractionSettings",
    "HandIK",
    "IKSolution",
    "Phase",
    "PhaseContact",
    "Role",
    "Skill",
    "SkillContact",
    "SkillData",
    "SkillInstant",
    "SkillRun",
    "SkillStore",
    "StoredSkill",
    "TransferPlan",
    "assign_fingers",
    "db_path",
    "default_db_path",
    "demonstration_from_episode",
    "execute",
    "extract",
    "extract_demonstration",
    "hand_for",
    "parse_ref",
    "plot_skill",
    "read_skill_file",
    "run_skill",
    "seed_library",
    "skill_object",
    "starter_scripts",
    "transfer",
]
