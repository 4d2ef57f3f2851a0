"""The ``dexskill`` command."""

from dexskill.cli.app import app, main

__all__ = ["app", "main"]
