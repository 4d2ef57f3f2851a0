"""dexskill: dexterous multi-fingered manipulation skills.

Grasp mechanics (`dexskill.grasp`), the experiments that produce results
(`dexskill.experiments`), the room for the skill layer (`dexskill.skills`) and
the ``dexskill`` command (`dexskill.cli`).
"""

__version__ = "0.1.0"
