"""Shared helpers for command output."""

from __future__ import annotations

import json
import sys
from typing import Any

from lpmtool.output import json_default

JSON_HELP = "Print one JSON object instead of text."


def emit_json(obj: Any) -> None:
    """Write `obj` as one JSON object on stdout."""
    json.dump(obj, sys.stdout, indent=2, default=json_default)
    sys.stdout.write("\n")
