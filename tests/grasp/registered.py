"""Test parameters over the back-end registry, so a force test runs on every registered back end."""

from __future__ import annotations

import pytest

from dexskill.grasp import BACKENDS

EVERY_BACKEND = [
    pytest.param(method, id=f"{method.value}-{getattr(factory, '__name__', 'backend')}")
    for method, factory in BACKENDS.items()
]
"""One ``pytest.param(method)`` per registered back end, named ``lp-HighsBackend`` and so on."""
