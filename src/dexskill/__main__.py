"""``python -m dexskill`` runs the command-line interface."""

from dexskill.cli import main

main()
