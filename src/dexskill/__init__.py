"""dexskill: dexterous multi-fingered manipulation skills.

Grasp mechanics (`dexskill.grasp`), skills (`dexskill.skills`) and the
``dexskill`` command (`dexskill.cli`).
"""

__version__ = "0.1.0"
