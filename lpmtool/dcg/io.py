"""Saving and loading the DCG models (LPM, SG): `lpmtool.model_files` (npz arrays + JSON, never a pickle).

A missing, unreadable, foreign or outdated file is a `BadInput` that says how to fix it, never a traceback.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from lpmtool import model_files
from lpmtool.errors import BadInput
from lpmtool.output import display_path


def save(path: str | Path, kind: str, payload: Any) -> Path:
    return model_files.save(path, kind, payload, features=getattr(payload, "features_version_", None))


def load(path: str | Path, kind: str, cls: type, features: int, what: str) -> Any:
    """The `cls` model saved in `path`, refused unless it was trained with feature version `features`."""
    model, header = model_files.load(path, kind)
    where = display_path(Path(path))
    if not isinstance(model, cls):
        raise BadInput(f"{where}: holds a {type(model).__name__}, not a {what}; run `lpmtool train`")
    version = getattr(model, "features_version_", None)
    if version != features or header.get("features") != features:
        raise BadInput(f"{where}: {what} trained with features version {version} (this lpmtool reads {features}); "
                       "run `lpmtool train`")
    return model
