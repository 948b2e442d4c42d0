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


def models_dir() -> Path:
    """Trained models: ``$LPMTOOL_MODELS``, else ``models/``, filled from the shipped models on first use."""
    env = os.environ.get("LPMTOOL_MODELS")
    if env:
        return Path(env)
    from lpmtool import shipped

    folder = project_root() / "models"
    shipped.seed(folder)  # a fresh clone: copy lpmtool/data/models/ (says so); else nothing
    return folder


def cache_dir() -> Path:
    """Renders and other regenerated artefacts (never committed)."""
    return Path(os.environ.get("LPMTOOL_CACHE", project_root() / ".cache"))
