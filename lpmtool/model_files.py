"""Model files that cannot run code: numpy arrays plus plain JSON, read with ``allow_pickle=False``.

Trained models are shared between labs, and a pickle (joblib) runs whatever it holds when it is loaded. A model
file here is a numpy ``.npz`` archive holding

- ``__model__``: a UTF-8 JSON document (as a uint8 array): ``{"format", "version", "kind", "features",
  "state"}``, where ``state`` is the fitted model written as plain data (below);
- ``a0``, ``a1``, ...: the numeric arrays that the JSON refers to (never of dtype object).

`save` writes the model's attribute tree: JSON values as themselves, tuples, sets, frozensets, dicts (keys of
any of these kinds, order kept) and numpy scalars as small tagged JSON objects, arrays as entries of the archive,
and objects only of the classes in `TRUSTED` (each rebuilt on load with ``cls.__new__`` and its saved
``__dict__``, as unpickling would, but from data alone: no constructor, ``__reduce__`` or ``__setstate__`` runs).
Per-process caches stay out because the state is the object's ``__getstate__()`` where it defines one. Objects
and arrays referenced twice are written once and shared again on load, so a loaded model predicts bit for bit
like the one saved.

`load` refuses, with a one-line `BadInput` naming the file (exit 2): a file that is not an ``.npz`` archive (a
pickle is named as such and never unpickled), an archive whose entries unpack to more than `MAX_UNPACKED_BYTES`
(a decompression bomb), a foreign or older format, another kind of model, a class not in `TRUSTED`, and any
malformed entry. Files are written through `lpmtool.atomic` (unique temporary name, fsync, rename).
"""

from __future__ import annotations

import importlib
import io
import json
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from lpmtool.errors import BadInput
from lpmtool.output import display_path

#: how model-file messages name a file: the one `lpmtool.output.display_path` (perception's label loader calls it
#: by this name)
display = display_path

FORMAT = "lpmtool-model"
#: 2: npz + JSON (1 was a joblib pickle, refused since)
VERSION = 2
HEADER = "__model__"
#: An archive whose entries would unpack to more than this is refused before anything is read (the shipped
#: label network is 10 MB unpacked).
MAX_UNPACKED_BYTES = 512 * 1024 * 1024

#: The only classes a model file may name: tag written in the file -> "module:qualname". The tag, not the
#: module path, is what the file holds, so moving a class means changing this table, not retraining.
TRUSTED: dict[str, str] = {
    "lpm.LanguagePerceptionModel": "lpmtool.models.lpm:LanguagePerceptionModel",
    "lpm.PerceptualDomain": "lpmtool.models.lpm:_PerceptualDomain",
    "sg.SymbolGroundingModel": "lpmtool.models.sg:SymbolGroundingModel",
    "sg.GroundingDomain": "lpmtool.models.sg:_GroundingDomain",
    "sg.DisjunctiveLexicon": "lpmtool.models.sg:_DisjunctiveLexicon",
    "sg.Semantics": "lpmtool.models.sg_features:Semantics",
    "dcg.DCG": "lpmtool.dcg.model:DCG",
    "dcg.LogLinearFactor": "lpmtool.dcg.factor:LogLinearFactor",
    "dcg.Lexicon": "lpmtool.dcg.lexicon:Lexicon",
    "dcg.ExplainingLexicon": "lpmtool.dcg.lexicon:ExplainingLexicon",
    "dcg.TokenLexicon": "lpmtool.dcg.lexicon:TokenLexicon",
}

_PICKLE_HINT = "a pickle (an older lpmtool model, or not a model at all), which is never loaded because it can run code"


def _resolve(tag: str) -> type:
    module, _, name = TRUSTED[tag].partition(":")
    obj: Any = importlib.import_module(module)
    for part in name.split("."):
        obj = getattr(obj, part)
    return obj


def _tag_of(cls: type) -> str | None:
    target = f"{cls.__module__}:{cls.__qualname__}"
    return next((tag for tag, where in TRUSTED.items() if where == target), None)


class _Encoder:
    def __init__(self) -> None:
        self.arrays: dict[str, np.ndarray] = {}
        self.seen: dict[int, int] = {}  # id(object or array) -> reference number
        self.keep: list[Any] = []  # keeps ids stable while encoding

    def _ref(self, value: Any) -> int | None:
        return self.seen.get(id(value))

    def _remember(self, value: Any) -> int:
        n = self.seen[id(value)] = len(self.seen)
        self.keep.append(value)
        return n

    def encode(self, value: Any) -> Any:
        if value is None or isinstance(value, (bool, str)):
            return value
        if isinstance(value, np.ndarray):
            ref = self._ref(value)
            if ref is not None:
                return {"$ref": ref}
            if value.dtype.hasobject:
                raise TypeError(f"an array of dtype {value.dtype} cannot be saved without pickling")
            name = f"a{len(self.arrays)}"
            self.arrays[name] = value
            return {"$array": name, "$id": self._remember(value)}
        if isinstance(value, np.generic):  # before int/float: np.float64 is a float, and must stay np.float64
            name = f"a{len(self.arrays)}"
            self.arrays[name] = np.asarray(value)
            return {"$scalar": name}
        if isinstance(value, int):
            return value
        if isinstance(value, float):
            return value if np.isfinite(value) else {"$float": repr(value)}
        if isinstance(value, list):
            return [self.encode(v) for v in value]
        if isinstance(value, tuple):
            return {"$tuple": [self.encode(v) for v in value]}
        if isinstance(value, (set, frozenset)):
            items = sorted(value, key=lambda v: (type(v).__name__, repr(v)))  # a stable file for a set
            return {"$frozenset" if isinstance(value, frozenset) else "$set": [self.encode(v) for v in items]}
        if isinstance(value, dict):
            return {"$dict": [[self.encode(k), self.encode(v)] for k, v in value.items()]}
        tag = _tag_of(type(value))
        if tag is None:
            raise TypeError(f"{type(value).__module__}.{type(value).__qualname__} is not a trusted model class "
                            "(lpmtool.model_files.TRUSTED)")
        ref = self._ref(value)
        if ref is not None:
            return {"$ref": ref}
        number = self._remember(value)
        state = value.__getstate__() if hasattr(value, "__getstate__") else vars(value)
        if not isinstance(state, dict):
            raise TypeError(f"{tag}: its state is not a dict of attributes")
        return {"$object": tag, "$id": number, "state": {str(k): self.encode(v) for k, v in state.items()}}


class _Decoder:
    def __init__(self, arrays: Any, where: str) -> None:
        self.arrays = arrays
        self.where = where
        self.refs: dict[int, Any] = {}

    def fail(self, what: str) -> BadInput:
        return BadInput(f"{self.where}: not a valid model file ({what}); run `lpmtool train`")

    def _array(self, name: Any) -> np.ndarray:
        if not isinstance(name, str) or name == HEADER or name not in self.arrays:
            raise self.fail(f"array {name!r} is missing")
        return self.arrays[name]

    def _items(self, value: Any) -> list:
        if not isinstance(value, list):
            raise self.fail("a container that is not a list")
        return [self.decode(v) for v in value]

    def decode(self, value: Any) -> Any:
        if value is None or isinstance(value, (bool, str, int, float)):
            return value
        if isinstance(value, list):
            return [self.decode(v) for v in value]
        if not isinstance(value, dict) or len(value) == 0:
            raise self.fail("an untagged JSON object")
        if "$array" in value:
            out = self._array(value["$array"])
            self.refs[value.get("$id")] = out
            return out
        if "$scalar" in value:
            arr = self._array(value["$scalar"])
            if arr.shape != ():
                raise self.fail("a scalar that is not 0-dimensional")
            return arr[()]
        if "$ref" in value:
            if value["$ref"] not in self.refs:
                raise self.fail(f"reference {value['$ref']!r} before its object")
            return self.refs[value["$ref"]]
        if "$float" in value:
            if value["$float"] not in ("nan", "inf", "-inf"):
                raise self.fail(f"float {value['$float']!r}")
            return float(value["$float"])
        if "$tuple" in value:
            return tuple(self._items(value["$tuple"]))
        if "$set" in value:
            return set(self._hashable(self._items(value["$set"])))
        if "$frozenset" in value:
            return frozenset(self._hashable(self._items(value["$frozenset"])))
        if "$dict" in value:
            pairs = value["$dict"]
            if not isinstance(pairs, list) or not all(isinstance(p, list) and len(p) == 2 for p in pairs):
                raise self.fail("a dict that is not a list of pairs")
            out = {}
            for k, v in pairs:
                key = self.decode(k)
                self._hashable([key])
                out[key] = self.decode(v)
            return out
        if "$object" in value:
            tag = value["$object"]
            if tag not in TRUSTED:
                raise BadInput(f"{self.where}: names the class {str(tag)[:80]!r}, which is not a trusted model "
                               "class; refused (run `lpmtool train`)")
            state = value.get("state")
            if not isinstance(state, dict):
                raise self.fail(f"{tag} without its state")
            cls = _resolve(tag)
            obj = cls.__new__(cls)
            self.refs[value.get("$id")] = obj
            obj.__dict__.update({k: self.decode(v) for k, v in state.items()})
            return obj
        raise self.fail(f"an unknown tag {sorted(value)[0]!r}")

    def _hashable(self, items: list) -> list:
        for item in items:
            try:
                hash(item)
            except TypeError:
                raise self.fail("an unhashable set member or dict key") from None
        return items


def save(path: str | Path, kind: str, payload: Any, *, features: int | None = None) -> Path:
    """Write `payload` (a fitted model of a `TRUSTED` class, or plain data) as a model file of `kind`."""
    from lpmtool.atomic import atomic_write_bytes

    encoder = _Encoder()
    state = encoder.encode(payload)
    header = {"format": FORMAT, "version": VERSION, "kind": kind, "features": features, "state": state}
    text = json.dumps(header, separators=(",", ":"), allow_nan=False)
    buffer = io.BytesIO()
    np.savez_compressed(buffer, **{HEADER: np.frombuffer(text.encode("utf-8"), dtype=np.uint8)}, **encoder.arrays)
    return atomic_write_bytes(path, buffer.getvalue())


def check_archive(path: Path, hint: str = "run `lpmtool train`") -> None:
    """Refuse (BadInput) what is not an npz archive of bounded size, before numpy reads any of it."""
    where = display_path(path)
    try:
        with open(path, "rb") as fh:
            head = fh.read(4)
    except IsADirectoryError:
        raise BadInput(f"{where}: is a folder, not a model file; {hint}") from None
    except OSError as exc:
        raise BadInput(f"{where}: cannot read the model file ({exc.strerror}); {hint}") from None
    if head[:1] == b"\x80" or head[:1] in (b"(", b"}", b"]"):
        raise BadInput(f"{where}: {_PICKLE_HINT}; {hint}")
    if not head:
        raise BadInput(f"{where}: an empty file, not a model; {hint}")
    if head != b"PK\x03\x04":
        raise BadInput(f"{where}: not an lpmtool model file (not an .npz archive); {hint}")
    try:
        with zipfile.ZipFile(path) as archive:
            unpacked = sum(info.file_size for info in archive.infolist())
    except (zipfile.BadZipFile, OSError, EOFError, ValueError) as exc:
        raise BadInput(f"{where}: a damaged model file ({exc}); {hint}") from None
    if unpacked > MAX_UNPACKED_BYTES:
        raise BadInput(f"{where}: unpacks to {unpacked / 1e6:.0f} MB (more than {MAX_UNPACKED_BYTES / 1e6:.0f} MB "
                       f"allowed), refused; {hint}")


def _header(raw: Any, where: str, kind: str, hint: str) -> dict[str, Any]:
    if raw is None or raw.dtype != np.uint8 or raw.ndim != 1:
        raise BadInput(f"{where}: not an lpmtool model file (no {HEADER} entry); {hint}")
    try:
        header = json.loads(raw.tobytes().decode("utf-8"))
    except (UnicodeDecodeError, ValueError) as exc:
        raise BadInput(f"{where}: a damaged model file (its header: {exc}); {hint}") from None
    if not isinstance(header, dict) or header.get("format") != FORMAT:
        raise BadInput(f"{where}: not an lpmtool model file; {hint}")
    if header.get("version") != VERSION:
        raise BadInput(f"{where}: model format version {header.get('version')!r} (this lpmtool reads {VERSION}); "
                       f"{hint}")
    if header.get("kind") != kind:
        raise BadInput(f"{where}: holds a {header.get('kind')!r} model, not a {kind} model; {hint}")
    return header


def _read(path: Path, names: set[str] | None, where: str, hint: str) -> dict[str, np.ndarray]:
    try:
        with np.load(path, allow_pickle=False) as archive:
            return {name: archive[name] for name in archive.files if names is None or name in names}
    except Exception as exc:  # noqa: BLE001 - whatever numpy or zipfile raise, the file is damaged
        raise BadInput(f"{where}: a damaged model file ({type(exc).__name__}: {str(exc)[:80]}); {hint}") from None


def check_header(path: str | Path, kind: str, *, hint: str = "run `lpmtool train`") -> dict[str, Any]:
    """Check, without reading its arrays, that `path` is a model file of `kind` (BadInput otherwise)."""
    path = Path(path)
    where = display_path(path)
    if not path.exists():
        raise BadInput(f"{where}: no trained model; {hint}")
    check_archive(path, hint)
    return _header(_read(path, {HEADER}, where, hint).get(HEADER), where, kind, hint)


def load(path: str | Path, kind: str, *, hint: str = "run `lpmtool train`") -> tuple[Any, dict[str, Any]]:
    """The payload of the model file `path` of `kind`, and its header (``features``: the version it recorded)."""
    path = Path(path)
    where = display_path(path)
    if not path.exists():
        raise BadInput(f"{where}: no trained model; {hint}")
    check_archive(path, hint)
    arrays = _read(path, None, where, hint)
    header = _header(arrays.get(HEADER), where, kind, hint)
    decoder = _Decoder(arrays, where)
    try:
        payload = decoder.decode(header.get("state"))
    except RecursionError:
        raise decoder.fail("nested too deeply") from None
    return payload, {k: v for k, v in header.items() if k != "state"}
