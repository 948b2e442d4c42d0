"""The trained models shipped with the package, their fingerprint, and the staleness check.

Training the production models takes minutes (the label network on 80 rendered scenes, the LPM and the SG on
about 1,200 instructions with their perceived world models), so a fresh clone would wait ten minutes for its
first answer. The package therefore carries the trained files in ``lpmtool/data/models/`` (label network
9.6 MB, LPM 0.1 MB, SG 0.15 MB) with ``fingerprint.json``: what they were trained from.

- First use: when ``models/`` holds none of the model files (and ``$LPMTOOL_MODELS`` is not set), `seed`
  copies the shipped files there, saying so; from then on everything reads and writes ``models/`` as before.
- Staleness: `stale_reasons(folder)` compares a models folder's ``fingerprint.json`` with the fingerprint of
  the checkout as it is now: the corpus and the grammar (content hashes), the versions and training constants
  the models depend on (read from the source, nothing imported), and a hash of the feature code (files in
  `FEATURE_SOURCES`). The commands that load models print one note naming what changed and saying to run
  ``lpmtool train``; the models still load (they answer, perhaps worse).
- Shipping: ``lpmtool train --ship`` trains, then `ship` copies ``models/`` into the package with a fresh
  fingerprint (``lpmtool train --ship-only`` ships what ``models/`` holds). Commit ``lpmtool/data/models/``.

`lpmtool train` writes ``fingerprint.json`` beside the models it trains, so models trained here are checked too;
a folder without one (older models) is not checked.
"""

from __future__ import annotations

import hashlib
import json
import re
import sys
import time
from pathlib import Path
from typing import Any

from lpmtool.paths import DATA_DIR, PACKAGE_DIR

SHIPPED_DIR = DATA_DIR / "models"
MODEL_FILES = ("label_mlp.joblib", "lpm.joblib", "sg.joblib")
FINGERPRINT_FILE = "fingerprint.json"
FORMAT = 1

#: Training data: a change means the models learnt from something else.
DATA_FILES = ("instructions.jsonl", "gold.jsonl")  # in the corpus folder
#: (module file, constant): versions and training constants the trained files depend on.
CONSTANTS = (("dcg/io.py", "VERSION"), ("corpus/generated.py", "VERSION"), ("world/render.py", "RENDER_VERSION"),
             ("world/textures.py", "TEXTURE_VERSION"), ("perception/shape_models.py", "LIBRARY_VERSION"),
             ("training.py", "GENERATED_SCENES"), ("training.py", "SG_NEGATIVE_BUDGET"),
             ("evaluation/label_training.py", "DEFAULT_SCENES"))
#: The code that turns words, objects and pixels into features: a change means different inputs to the weights.
FEATURE_SOURCES = ("dcg/features.py", "dcg/hashing.py", "models/sg_features.py", "models/lpm.py",
                   "perception/label.py")


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _constant(relative: str, name: str) -> str | None:
    """The source text of ``NAME = value`` at the top level of a package module (None if absent)."""
    try:
        text = (PACKAGE_DIR / relative).read_text(encoding="utf-8")
    except OSError:
        return None
    match = re.search(rf"^{name}\s*(?::[^=]+)?=\s*(.+?)\s*(?:#.*)?$", text, flags=re.MULTILINE)
    return match.group(1) if match else None


def fingerprint() -> dict[str, Any]:
    """What models trained now would be trained from (no model is loaded, nothing heavy is imported)."""
    from lpmtool import paths

    corpus = paths.corpus_dir()
    data = hashlib.sha256()
    for name in DATA_FILES:
        data.update(name.encode() + b"\0" + ((corpus / name).read_bytes() if (corpus / name).exists() else b""))
    code = hashlib.sha256()
    for relative in FEATURE_SOURCES:
        path = PACKAGE_DIR / relative
        code.update(relative.encode() + b"\0" + (path.read_bytes() if path.exists() else b""))
    return {
        "format": FORMAT,
        "corpus": data.hexdigest(),
        "grammar": _sha256(DATA_DIR / "grammar.cfg"),
        "constants": {f"{rel}:{name}": _constant(rel, name) for rel, name in CONSTANTS},
        "feature_code": code.hexdigest(),
    }


_LABELS = {"corpus": "the corpus (corpus/instructions.jsonl, gold.jsonl)", "grammar": "the grammar",
           "feature_code": "the feature code (" + ", ".join(FEATURE_SOURCES) + ")"}


def stale_reasons(folder: Path) -> list[str] | None:
    """What changed since the models in `folder` were trained (empty: current); None when it has no
    fingerprint to compare with."""
    try:
        recorded = json.loads((Path(folder) / FINGERPRINT_FILE).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    now = fingerprint()
    reasons = [_LABELS[key] for key in ("corpus", "grammar", "feature_code") if recorded.get(key) != now[key]]
    old = recorded.get("constants", {})
    reasons += [f"{key} ({old.get(key)} -> {value})" for key, value in now["constants"].items()
                if old.get(key) != value]
    return reasons


def staleness_note(folder: Path) -> str | None:
    """The one-line note for a stale models folder (None when current or unknown)."""
    reasons = stale_reasons(folder)
    if not reasons:
        return None
    return (f"the models in {_display(folder)}/ are stale: {'; '.join(reasons)} changed since they were trained; "
            "run `lpmtool train` (minutes) to retrain them")


def write_fingerprint(folder: Path, **extra: Any) -> Path:
    """Record in `folder` what its models were trained from (and the model files' hashes)."""
    from lpmtool.atomic import atomic_write_text

    folder = Path(folder)
    record = fingerprint() | {"trained": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
                              "files": {name: _sha256(folder / name) for name in MODEL_FILES
                                        if (folder / name).exists()}} | extra
    return atomic_write_text(folder / FINGERPRINT_FILE, json.dumps(record, indent=2, sort_keys=True) + "\n")


def shipped_available() -> bool:
    return all((SHIPPED_DIR / name).exists() for name in MODEL_FILES)


def seed(folder: Path, log: Any = None) -> bool:
    """Fill an empty models folder from the shipped models (first use); True if it did.

    Only when `folder` holds none of `MODEL_FILES`: a folder with any trained model of its own is left alone.
    """
    folder = Path(folder)
    if not shipped_available() or any((folder / name).exists() for name in MODEL_FILES):
        return False
    from lpmtool.atomic import atomic_write_bytes

    log = log or (lambda message: print(f"lpmtool: {message}", file=sys.stderr, flush=True))
    info = _shipped_info()
    log(f"first use: {_display(folder)}/ has no trained models; copying the shipped ones ({info}) from "
        f"{_display(SHIPPED_DIR)} (`lpmtool train` retrains them)")
    for name in (*MODEL_FILES, FINGERPRINT_FILE):
        if (SHIPPED_DIR / name).exists():
            atomic_write_bytes(folder / name, (SHIPPED_DIR / name).read_bytes())
    return True


def _shipped_info() -> str:
    sizes = ", ".join(f"{name.removesuffix('.joblib')} {(SHIPPED_DIR / name).stat().st_size / 1e6:.1f} MB"
                      for name in MODEL_FILES)
    try:
        trained = json.loads((SHIPPED_DIR / FINGERPRINT_FILE).read_text(encoding="utf-8")).get("trained")
    except (OSError, ValueError):
        trained = None
    return sizes + (f"; trained {trained}" if trained else "")


def ship(folder: Path, log: Any = None) -> Path:
    """Copy the trained models of `folder` into the package (`SHIPPED_DIR`) with a fresh fingerprint."""
    from lpmtool.errors import BadInput

    folder = Path(folder)
    missing = [name for name in MODEL_FILES if not (folder / name).exists()]
    if missing:
        raise BadInput(f"{_display(folder)} has no {', '.join(missing)}: run `lpmtool train` first")
    reasons = stale_reasons(folder)
    if reasons:
        raise BadInput(f"the models in {_display(folder)} are stale ({'; '.join(reasons)} changed): "
                       "retrain them (`lpmtool train --ship`) before shipping")
    from lpmtool.atomic import atomic_write_bytes

    for name in MODEL_FILES:
        atomic_write_bytes(SHIPPED_DIR / name, (folder / name).read_bytes())
    try:
        trained = json.loads((folder / FINGERPRINT_FILE).read_text(encoding="utf-8"))["trained"]
    except (OSError, ValueError, KeyError):  # no record: when the SG model (trained last) was written
        trained = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime((folder / "sg.joblib").stat().st_mtime))
    path = write_fingerprint(SHIPPED_DIR, trained=trained)
    if log:
        log(f"shipped {', '.join(MODEL_FILES)} to {_display(SHIPPED_DIR)} ({path.name} written); commit that "
            "folder")
    return path


def _display(path: Path) -> str:
    try:
        return str(Path(path).resolve().relative_to(Path.cwd()))
    except ValueError:
        return str(path)
