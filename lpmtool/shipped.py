"""The trained models shipped with the package, their fingerprint, and the staleness check.

Training the production models takes minutes (the label network on 80 rendered scenes, the LPM and the SG on
about 1,200 instructions with their perceived world models), so a fresh clone would wait ten minutes for its
first answer. The package therefore carries the trained files in ``lpmtool/data/models/`` (label network
9.6 MB, LPM 0.1 MB, SG 0.15 MB) with ``fingerprint.json``: what they were trained from.

- The models folder: `models_folder` is the one step every command that loads models takes first. A folder
  named by ``--models`` or ``$LPMTOOL_MODELS`` must exist and hold every model file the command needs, else a
  one-line `BadInput` names what is missing and ``lpmtool train`` (exit 2): nothing trains behind a typo. The
  checkout's own ``models/``, when it holds none of the model files, gets the shipped ones copied in (`seed`,
  saying so: the explicit first-use step; `lpmtool.paths` only names the folder). Such a copy is a cache that
  verifies itself: a copied file that is no longer a readable model file (emptied, truncated, overwritten) is
  copied again once with a one-line note; one that cannot be (a folder in its place, a damaged shipped file) is
  a one-line error naming it.
- Model files are ``.npz`` arrays with JSON (`lpmtool.model_files`); older ``.joblib`` pickles are never read.
- Staleness: `stale_reasons(folder)` compares a models folder's ``fingerprint.json`` with the fingerprint of
  the checkout as it is now: the corpus and the grammar (content hashes), the versions and training constants
  the models depend on (read from the source, nothing imported), and a hash of the feature code (files in
  `FEATURE_SOURCES`). The commands that load models print one note naming what changed and saying to run
  ``lpmtool train``; the models still load (they answer, perhaps worse).
- Shipping: ``lpmtool train --ship`` trains, then `ship` copies ``models/`` into the package with a fresh
  fingerprint (``lpmtool train --ship-only`` ships what ``models/`` holds). Commit ``lpmtool/data/models/``.

`lpmtool train` writes ``fingerprint.json`` beside the models it trains, so models trained here are checked too;
a folder without one (older models) is not checked. A fingerprint that is not valid JSON of the expected shape is
a one-line `BadInput` naming the file (it is input like any other; it never silently turns the check off).
"""

from __future__ import annotations

import hashlib
import json
import re
import sys
import time
from pathlib import Path
from typing import Any

from lpmtool.output import display_path
from lpmtool.paths import DATA_DIR, PACKAGE_DIR

SHIPPED_DIR = DATA_DIR / "models"
LPM_FILE, SG_FILE = "lpm.npz", "sg.npz"  # the two DCG models' file names in a models folder
MODEL_FILES = ("label_mlp.npz", LPM_FILE, SG_FILE)
FINGERPRINT_FILE = "fingerprint.json"
FORMAT = 1

#: Training data: a change means the models learnt from something else.
DATA_FILES = ("instructions.jsonl", "gold.jsonl")  # in the corpus folder
#: (module file, constant): versions and training constants the trained files depend on.
CONSTANTS = (("model_files.py", "VERSION"), ("corpus/generated.py", "VERSION"), ("world/render.py", "RENDER_VERSION"),
             ("world/textures.py", "TEXTURE_VERSION"), ("perception/shape_models.py", "LIBRARY_VERSION"),
             ("training.py", "GENERATED_SCENES"), ("training.py", "SG_NEGATIVE_BUDGET"),
             ("evaluation/label_training.py", "DEFAULT_SCENES"), ("evaluation/label_training.py", "DEFAULT_CLUTTER"))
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


def read_fingerprint(folder: Path) -> dict[str, Any] | None:
    """The fingerprint recorded in `folder` (None when it has none); a malformed one is a `BadInput`."""
    from lpmtool.errors import BadInput

    path = Path(folder) / FINGERPRINT_FILE
    where = display_path(path)
    fix = "delete it or run `lpmtool train` to rewrite it"
    try:
        text = path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        return None
    except IsADirectoryError:
        raise BadInput(f"{where} is a folder, not a fingerprint file; {fix}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise BadInput(f"{where}: cannot be read ({getattr(exc, 'strerror', None) or exc}); {fix}") from None
    try:
        record = json.loads(text)
    except ValueError as exc:
        raise BadInput(f"{where}: not valid JSON ({exc}); {fix}") from None
    if not isinstance(record, dict):
        raise BadInput(f"{where}: must be a JSON object, not {type(record).__name__}; {fix}")
    for key in ("corpus", "grammar", "feature_code"):
        if key in record and not isinstance(record[key], str):
            raise BadInput(f"{where}: {key!r} must be a string, not {type(record[key]).__name__}; {fix}")
    constants = record.get("constants", {})
    if not isinstance(constants, dict) or not all(v is None or isinstance(v, str) for v in constants.values()):
        raise BadInput(f"{where}: 'constants' must be an object of strings; {fix}")
    files = record.get("files", {})
    if not isinstance(files, dict) or not all(isinstance(v, str) for v in files.values()):
        raise BadInput(f"{where}: 'files' must be an object of file hashes; {fix}")
    missing = [key for key in ("corpus", "grammar", "feature_code") if key not in record]
    if missing:
        raise BadInput(f"{where}: has no {', '.join(repr(k) for k in missing)}; {fix}")
    return record


def stale_reasons(folder: Path) -> list[str] | None:
    """What changed since the models in `folder` were trained (empty: current); None when it has no
    fingerprint to compare with (a malformed one is a `BadInput`)."""
    recorded = read_fingerprint(folder)
    if recorded is None:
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
    return (f"the models in {display_path(folder)}/ are stale: {'; '.join(reasons)} changed since they were trained; "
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


def _say(message: str) -> None:
    print(f"lpmtool: {message}", file=sys.stderr, flush=True)


def seed(folder: Path, log: Any = None) -> bool:
    """Fill an empty models folder from the shipped models (first use); True if it did.

    Only when `folder` holds none of `MODEL_FILES`: a folder with any trained model of its own is left alone.
    The copy's fingerprint records ``"copied_from": "shipped"`` (what `models_folder` verifies against).
    """
    folder = Path(folder)
    if not shipped_available() or any((folder / name).exists() for name in MODEL_FILES):
        return False
    log = log or _say
    info = _shipped_info()
    old = sorted(p.name for p in folder.glob("*.joblib")) if folder.is_dir() else []
    unread = f" ({', '.join(old)}: the old pickle format, never read)" if old else ""
    log(f"first use: {display_path(folder)}/ has no trained models{unread}; copying the shipped ones ({info}) from "
        f"{display_path(SHIPPED_DIR)} (`lpmtool train` retrains them)")
    _copy_shipped(folder, MODEL_FILES)
    return True


def _copy_shipped(folder: Path, names: tuple[str, ...]) -> None:
    from lpmtool.atomic import atomic_write_files

    record = read_fingerprint(SHIPPED_DIR) or {}
    record["copied_from"] = "shipped"
    files = {folder / name: (SHIPPED_DIR / name).read_bytes() for name in names}
    files[folder / FINGERPRINT_FILE] = (json.dumps(record, indent=2, sort_keys=True) + "\n").encode()
    atomic_write_files(files)


#: what a models folder's file holds (the `kind` of `lpmtool.model_files`)
KINDS = {"label_mlp.npz": "label", "lpm.npz": "lpm", "sg.npz": "sg"}
_RETRAIN = {"label": "retrain with `lpmtool perception train`", "lpm": "run `lpmtool train`",
            "sg": "run `lpmtool train`"}


def models_folder(folder: Path | str | None = None, needs: tuple[str, ...] = MODEL_FILES, *,
                  log: Any = None) -> Path:
    """The models folder a command loads from, checked: `folder` (``--models``), else ``$LPMTOOL_MODELS``, else
    ``models/`` (filled from the shipped models on first use). A folder given by name that is missing, a file,
    or without one of `needs` is a `BadInput` naming what is missing and ``lpmtool train`` (nothing trains here);
    a malformed ``fingerprint.json`` too. A damaged copy of a shipped file is copied again once, with a note."""
    import os

    from lpmtool import paths
    from lpmtool.errors import BadInput

    log = log or _say
    source = "--models" if folder is not None else "$LPMTOOL_MODELS" if os.environ.get("LPMTOOL_MODELS") else None
    chosen = Path(folder) if folder is not None else paths.models_dir()
    where = display_path(chosen)
    build = f"`lpmtool train{'' if source is None else f' --models {where}'}` builds it"
    if chosen.exists() and not chosen.is_dir():
        raise BadInput(f"{source or 'the models folder'} {where} is a file, not a folder of trained models")
    if source is None:
        seed(chosen, log=log)
    elif not chosen.exists():
        raise BadInput(f"{source} {where}: no such folder; {build} (or leave {source} out to use the shipped "
                       "models)")
    record = read_fingerprint(chosen)
    if record is not None and record.get("copied_from") == "shipped":
        _refresh_copies(chosen, record, log)
        _repair_copies(chosen, needs, log)
    missing = [name for name in needs if not (chosen / name).exists()]
    if missing:
        old = [name.replace(".npz", ".joblib") for name in missing
               if (chosen / name.replace(".npz", ".joblib")).exists()]
        unread = f" ({', '.join(old)} {'is' if len(old) == 1 else 'are'} the old pickle format, never read)" \
            if old else ""
        empty = not chosen.exists() or not any(chosen.iterdir())
        what = "is empty" if empty else f"has no {', '.join(missing)}"
        raise BadInput(f"{source or 'the models folder'} {where} {what}{unread}: run `lpmtool train"
                       f"{'' if source is None else f' --models {where}'}` to build the models")
    from lpmtool import model_files

    for name in needs:  # before any work: a folder, a pickle or a damaged file in its place is named now
        if (chosen / name).is_dir():
            raise BadInput(f"{display_path(chosen / name)} is a folder, not a model file: remove it and run "
                           "`lpmtool train`")
        if name in KINDS:
            model_files.check_header(chosen / name, KINDS[name], hint=_RETRAIN[KINDS[name]])
    return chosen


def _refresh_copies(folder: Path, record: dict[str, Any], log: Any) -> None:
    """When the shipped models changed since `folder` got its copy (a newer checkout), copy the new ones, once,
    in place of every file still as it was copied (one retrained in the folder since is kept)."""
    shipped_record = read_fingerprint(SHIPPED_DIR) if shipped_available() else None
    if not shipped_record or shipped_record == {k: v for k, v in record.items() if k != "copied_from"}:
        return
    copied, now = record.get("files", {}), shipped_record.get("files", {})
    names = tuple(name for name in MODEL_FILES if copied.get(name) != now.get(name) and (
        not (folder / name).exists() or (folder / name).is_file() and copied.get(name) == _sha256(folder / name)))
    if names:
        log(f"note: the shipped models changed since {display_path(folder)}/ got its copy; copying "
            f"{', '.join(names)} again")
    _copy_shipped(folder, names)  # (and the shipped fingerprint, when only it changed)


def _repair_copies(folder: Path, needs: tuple[str, ...], log: Any) -> None:
    """Copy again, once, each shipped file whose copy in `folder` is no longer a readable model file."""
    from lpmtool import model_files
    from lpmtool.errors import BadInput

    damaged = []
    for name in needs:
        path = folder / name
        if name not in KINDS or not path.exists() or path.is_dir():
            continue
        try:
            model_files.check_header(path, KINDS[name], hint=_RETRAIN[KINDS[name]])
        except BadInput as exc:
            damaged.append((name, str(exc)))
    if not damaged:
        return
    if not shipped_available():
        raise BadInput(damaged[0][1])
    for name, why in damaged:
        log(f"note: {why.split('; ')[0]}; copying the shipped {name} again")
    _copy_shipped(folder, tuple(name for name, _ in damaged))
    for name, _ in damaged:
        model_files.check_header(folder / name, KINDS[name], hint=_RETRAIN[KINDS[name]])  # damaged shipped file


def _shipped_info() -> str:
    sizes = ", ".join(f"{name.removesuffix('.npz')} {(SHIPPED_DIR / name).stat().st_size / 1e6:.1f} MB"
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
        raise BadInput(f"{display_path(folder)} has no {', '.join(missing)}: run `lpmtool train` first")
    reasons = stale_reasons(folder)
    if reasons:
        raise BadInput(f"the models in {display_path(folder)} are stale ({'; '.join(reasons)} changed): "
                       "retrain them (`lpmtool train --ship`) before shipping")
    from lpmtool.atomic import atomic_write_bytes

    for name in MODEL_FILES:
        atomic_write_bytes(SHIPPED_DIR / name, (folder / name).read_bytes())
    try:
        trained = json.loads((folder / FINGERPRINT_FILE).read_text(encoding="utf-8"))["trained"]
    except (OSError, ValueError, KeyError):  # no record: when the SG model (trained last) was written
        trained = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime((folder / "sg.npz").stat().st_mtime))
    path = write_fingerprint(SHIPPED_DIR, trained=trained)
    if log:
        log(f"shipped {', '.join(MODEL_FILES)} to {display_path(SHIPPED_DIR)} ({path.name} written); commit that "
            "folder")
    return path


