"""Saving and loading trained models (joblib, with a format name and version).

A missing, unreadable, foreign or outdated file is a `BadInput` that says how to fix it, never a traceback.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import joblib

from lpmtool.errors import BadInput

FORMAT = "lpmtool-dcg"
VERSION = 1


def _display(path: Path) -> str:
    try:
        return str(path.resolve().relative_to(Path.cwd()))
    except ValueError:
        return str(path)


def save(path: str | Path, kind: str, payload: Any) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    joblib.dump({"format": FORMAT, "version": VERSION, "kind": kind, "payload": payload}, tmp, compress=3)
    tmp.replace(path)
    return path


def load(path: str | Path, kind: str) -> Any:
    path = Path(path)
    hint = "run `lpmtool train`"
    if not path.exists():
        raise BadInput(f"{_display(path)}: no trained model; {hint}")
    try:
        blob = joblib.load(path)
    except Exception as exc:  # noqa: BLE001 - any unpickling failure means a corrupt file
        raise BadInput(f"{_display(path)}: not a readable model file ({type(exc).__name__}); {hint}") from None
    if not isinstance(blob, dict) or blob.get("format") != FORMAT:
        raise BadInput(f"{_display(path)}: not an lpmtool model file; {hint}")
    if blob.get("version") != VERSION:
        raise BadInput(f"{_display(path)}: model format version {blob.get('version')} (expected {VERSION}); {hint}")
    if blob.get("kind") != kind:
        raise BadInput(f"{_display(path)}: holds a {blob.get('kind')} model, not a {kind} model; {hint}")
    return blob["payload"]
