"""Where lpmtool finds its data and writes its caches.

The repository layout (``scenes/``, ``corpus/``, ``models/``) is the default; every location can be moved with an
environment variable so an installed wheel and the tests can point elsewhere.
"""

from __future__ import annotations

import os
from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parent
DATA_DIR = PACKAGE_DIR / "data"


def project_root() -> Path:
    """The checkout's root (the folder holding ``pyproject.toml``), or the working directory if not in one."""
    env = os.environ.get("LPMTOOL_ROOT")
    if env:
        return Path(env)
    for parent in [PACKAGE_DIR.parent, *PACKAGE_DIR.parents]:
        if (parent / "pyproject.toml").exists() and (parent / "lpmtool").is_dir():
            return parent
    return Path.cwd()


def scenes_dir() -> Path:
    return Path(os.environ.get("LPMTOOL_SCENES", project_root() / "scenes"))


def corpus_dir() -> Path:
    return Path(os.environ.get("LPMTOOL_CORPUS", project_root() / "corpus"))


def default_models_dir() -> Path:
    """The checkout's own models folder, ``models/`` (what `lpmtool.shipped.models_folder` fills on first use)."""
    return project_root() / "models"


def models_dir() -> Path:
    """Trained models: ``$LPMTOOL_MODELS``, else ``models/``. Only a location: nothing is copied or trained here
    (`lpmtool.shipped.models_folder` checks a folder and copies the shipped models into an empty ``models/``)."""
    env = os.environ.get("LPMTOOL_MODELS")
    return Path(env) if env else default_models_dir()


def cache_dir() -> Path:
    """Renders and other regenerated artefacts (never committed); a file in its place is a `BadInput`."""
    folder = Path(os.environ.get("LPMTOOL_CACHE", project_root() / ".cache"))
    if folder.exists() and not folder.is_dir():
        from lpmtool.errors import BadInput

        raise BadInput(f"the cache folder {folder} is a file, not a folder: move it away (or set $LPMTOOL_CACHE)")
    return folder
