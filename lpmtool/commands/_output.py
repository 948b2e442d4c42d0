"""Shared helpers for command output."""

from __future__ import annotations

import json
import sys
from typing import Any

JSON_HELP = "Print one JSON object instead of text."


def emit_json(obj: Any) -> None:
    """Write `obj` as one JSON object on stdout."""
    json.dump(obj, sys.stdout, indent=2, default=_default)
    sys.stdout.write("\n")


def _default(o: Any) -> Any:
    import numpy as np

    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, tuple):
        return list(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")
