"""The skill layer of seed 000's IAS: the skill model, its extraction from demonstrations, the database.

A `Skill` is what a demonstration leaves once the hand is taken away: the object's
path, the contacts on it with their roles, states and phases, the external wrench and
W(t), G(t), c(t). `extract` makes one from a world recording; `SkillStore` keeps
versioned skills in one SQLite file and exchanges them as ``.skill.h5`` files; the
starter library (`seed_library`) fills a store from scripted demonstrations; `transfer`
plans a skill for another hand and `execute` runs the plan in the world; the
`Assistant` (flow 3) recognises a skill from the glove stream (`Recogniser`, over each
skill's `MotionModel`), completes it, or learns a new one. The runs that reproduce the
papers' results live in `dexskill.experiments`.
"""

from dexskill.skills.assist_eval import Evaluation, evaluate
from dexskill.skills.assist_session import AssistedRun, SessionLog, learn_demonstration, run_assisted
from dexskill.skills.assistant import Assistant, AssistantConfig, Event, EventKind, Mode
from dexskill.skills.demonstration import Demonstration, demonstration_from_episode
from dexskill.skills.execute import ExecutionResult, execute
from dexskill.skills.extract import ExtractionSettings, extract, extract_demonstration
from dexskill.skills.hand_ik import HandIK, IKSolution
from dexskill.skills.model import Skill, SkillInstant
from dexskill.skills.motion_model import MotionModel, motion_from_recording, motion_from_stream
from dexskill.skills.operators import EmulatedOperator, Variability
from dexskill.skills.phases import (
    ContactState,
    Phase,
    PhaseContact,
    RestContact,
    RestSource,
    Role,
    SkillContact,
)
from dexskill.skills.plot import plot_skill
from dexskill.skills.recognise import Estimate, Recogniser, RecogniserConfig
from dexskill.skills.repertoire import repertoire
from dexskill.skills.run import SkillRun, hand_for, run_skill
from dexskill.skills.skill_file import read_skill_file
from dexskill.skills.skill_motions import add_demonstration, load_motions, put_demonstration
from dexskill.skills.starter import seed_library, starter_scripts
from dexskill.skills.store import SkillData, SkillStore, StoredSkill, db_path, default_db_path, parse_ref
from dexskill.skills.transfer import TransferPlan, assign_fingers, skill_object, transfer

__all__ = [
    "Assistant",
    "AssistantConfig",
    "AssistedRun",
    "ContactState",
    "Demonstration",
    "EmulatedOperator",
    "Estimate",
    "Evaluation",
    "Event",
    "EventKind",
    "ExecutionResult",
    "ExtractionSettings",
    "HandIK",
    "IKSolution",
    "Mode",
    "MotionModel",
    "Phase",
    "PhaseContact",
    "Recogniser",
    "RecogniserConfig",
    "RestContact",
    "RestSource",
    "Role",
    "SessionLog",
    "Skill",
    "SkillContact",
    "SkillData",
    "SkillInstant",
    "SkillRun",
    "SkillStore",
    "StoredSkill",
    "TransferPlan",
    "Variability",
    "add_demonstration",
    "assign_fingers",
    "db_path",
    "default_db_path",
    "demonstration_from_episode",
    "evaluate",
    "execute",
    "extract",
    "extract_demonstration",
    "hand_for",
    "learn_demonstration",
    "load_motions",
    "motion_from_recording",
    "motion_from_stream",
    "parse_ref",
    "plot_skill",
    "put_demonstration",
    "read_skill_file",
    "repertoire",
    "run_assisted",
    "run_skill",
    "seed_library",
    "skill_object",
    "starter_scripts",
    "transfer",
]
