"""How commands talk: one JSON document on stdout, everything else on stderr."""

from __future__ import annotations

import json
import math
import sys
from typing import Any

from rich.console import Console

err = Console(stderr=True)


def _clean(value: Any) -> Any:
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_clean(v) for v in value]
    return value


def print_json(document: dict[str, Any]) -> None:
    """Print one JSON document on stdout; NaN and inf become null."""
    sys.stdout.write(json.dumps(_clean(document), allow_nan=False) + "\n")
    sys.stdout.flush()
