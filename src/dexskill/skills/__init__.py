"""The skill layer of seed 000's IAS, still empty.

The skill model, its database, transfer and the assistant come here in later
changes. The runs that produce results live in `dexskill.experiments`.
"""

__all__: list[str] = []
