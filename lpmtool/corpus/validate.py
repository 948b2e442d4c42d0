"""Reading JSONL with ``file:line`` errors, the JSON Schemas, and the checks that need the grammar and the scene.

Checks, in order, each reported as ``<file>:<line>: <what is wrong>`` (a `BadInput`, never a traceback):

1. the line is complete JSON (a torn last line is "truncated line"; a hand-broken one is "bad JSON");
2. the record has the shape of its schema (`lpmtool.corpus.records`);
3. instructions: ids are unique, `text` parses with the grammar and its parse is `tree` (the grammar or the
   parser's tie-break may have changed since the corpus was built);
4. node maps: the instruction exists, every phrase address of its parse is present and no other
   (``nodes['/0/7']: node address not in the parse tree``), every symbol is in its space
   (``nodes['/0/2']: unknown perceptual symbol 'cd:purple'``), every object id is one of the scene's.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Iterable, Iterator
from functools import cache, lru_cache
from itertools import chain
from pathlib import Path
from typing import Any

from lpmtool.errors import BadInput, LpmError
from lpmtool.output import display_path
from lpmtool.paths import DATA_DIR

SCHEMA_DIR = DATA_DIR / "schema"
SCHEMA_FILES = {"instructions": "instructions.schema.json", "gold": "gold.schema.json",
                "annotator": "annotator.schema.json"}


def read_jsonl(path: str | os.PathLike[str], kind: str = "") -> Iterator[tuple[str, Any]]:
    """Yield (``"file:line"``, parsed object) for each non-blank line; `BadInput` on the first broken line."""
    shown = display_path(path)
    try:
        data = Path(path).read_text(encoding="utf-8-sig")  # a leading BOM is accepted (as the annotator log is)
    except FileNotFoundError:
        raise BadInput(f"{shown}: no such file") from None
    except UnicodeDecodeError as exc:
        raise BadInput(f"{shown}: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    lines = data.split("\n")
    for i, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        where = f"{shown}:{i}"
        try:
            obj = _decode_line(line)
        except ValueError as exc:
            last = i == len(lines) and not data.endswith("\n")
            if last:
                raise BadInput(f"{where}: truncated line (the file ends in the middle of a record: an "
                               "interrupted save? opening it with lpmtool annotate drops it)") from None
            raise BadInput(f"{where}: bad JSON ({exc.args[0].split(':')[0]})") from None
        yield where, obj


_SCAN = json.JSONDecoder().scan_once


def _decode_line(line: str) -> Any:
    """`json.loads(line)`, a third faster on the usual line (one JSON value, no surrounding whitespace): the C
    scanner is called directly, without the wrapper's whitespace regexes. Anything else (leading or trailing
    whitespace, trailing garbage, invalid JSON) goes through `json.loads`, so its value or error is the same."""
    try:
        obj, end = _SCAN(line, 0)
    except (StopIteration, ValueError):
        return json.loads(line)
    return obj if end == len(line) else json.loads(line)


@cache
def load_schema(kind: str) -> dict[str, Any]:
    """The JSON Schema of ``instructions``, ``gold`` or ``annotator`` records (the one source)."""
    return json.loads((SCHEMA_DIR / SCHEMA_FILES[kind]).read_text(encoding="utf-8"))


@cache
def _schema_validator(kind: str):
    import jsonschema

    schema = load_schema(kind)
    cls = jsonschema.validators.validator_for(schema)
    cls.check_schema(schema)
    return cls(schema)


def schema_check(kind: str, obj: Any, where: str) -> None:
    """Validate with the JSON Schema itself (used by ``lpmtool corpus validate`` and the tests)."""
    err = next(iter(sorted(_schema_validator(kind).iter_errors(obj), key=lambda e: list(e.path))), None)
    if err is not None:
        loc = "".join(f"[{p!r}]" for p in err.path)
        raise BadInput(f"{where}: schema: {loc + ': ' if loc else ''}{err.message}")


# -- symbols -----------------------------------------------------------------------------------------------

@lru_cache(maxsize=1)
def _perceptual_names() -> frozenset[str]:
    from lpmtool.symbols import symbol_names

    return frozenset(symbol_names())


def check_perceptual_symbol(name: str) -> str | None:
    """None if `name` is in Γ^P, else the reason."""
    if name in _perceptual_names():
        return None
    from lpmtool.symbols import parse_symbol

    try:
        parse_symbol(name)
    except BadInput as exc:
        return str(exc)
    return None


@lru_cache(maxsize=65536)
def _task_symbol_objects(name: str) -> tuple[str, ...] | str:
    from lpmtool.symbols import parse_task_symbol

    try:
        sym = parse_task_symbol(name)
    except BadInput as exc:
        return str(exc)
    return tuple(sym.objects) if sym.kind in ("constraint",) else ((sym.value,) if sym.kind == "object" else ())


def check_task_symbol(name: str, object_ids: frozenset[str] | None) -> str | None:
    """None if `name` is in Γ^S and (given the scene's ids) refers only to objects of the scene."""
    res = _task_symbol_objects(name)
    if isinstance(res, str):
        return res
    if object_ids is not None:
        for oid in res:
            if oid not in object_ids:
                return f"task symbol {name!r} refers to object {oid!r}, which is not in the scene"
    return None


def check_node_map(nodes: dict[str, list[str]], space: str, addresses: Iterable[str],
                   object_ids: frozenset[str] | None, where: str) -> None:
    """A node map against its instruction's parse tree and scene (see the module docstring, check 4)."""
    expected = addresses if isinstance(addresses, list | tuple) else list(addresses)
    if len(nodes) != len(expected) or any(a not in nodes for a in expected):
        exp = set(expected)
        for addr in nodes:
            if addr not in exp:
                raise BadInput(f"{where}: nodes[{addr!r}]: node address not in the parse tree "
                               f"(its nodes are {', '.join(expected)})")
        for addr in expected:
            if addr not in nodes:
                raise BadInput(f"{where}: nodes: missing node {addr!r} (every phrase node needs a list, [] allowed)")
    perceptual = space == "perceptual"
    good = _perceptual_names() if perceptual else None
    for addr, syms in nodes.items():
        for s in syms:
            if perceptual:
                if s in good:  # type: ignore[operator]
                    continue
                why = check_perceptual_symbol(s)
            else:
                res = _task_symbol_objects(s)
                if type(res) is tuple and (object_ids is None or all(o in object_ids for o in res)):
                    continue
                why = check_task_symbol(s, object_ids)
            if why is not None:
                raise BadInput(f"{where}: nodes[{addr!r}]: {why}")


class FastNodeMapCheck:
    """A yes/no version of `lpmtool.corpus.records.check_nodes` + `check_node_map` for the loader's hot path.

    ``ok(nodes, space, addresses, object_ids)`` is True only when both checks would pass (exact phrase
    addresses, lists of distinct names of the space, task ids in the scene). It says nothing about *what* is
    wrong: on False the loader runs the full checks, which raise the usual ``file:line: ...`` message, so the
    errors are the same and only valid records take the short path. It is fast because a whole map costs a few
    C-level passes (types of the lists, every name against the names already accepted -- Γ^P's 124 names; per
    scene, the Γ^S names seen so far, each checked once by `check_task_symbol` -- and list lengths against set
    sizes for duplicates) instead of a Python loop per node and symbol.
    """

    def __init__(self) -> None:
        self._task_known: dict[frozenset[str] | None, set[str]] = {}

    def ok(self, nodes: Any, space: str, addresses: frozenset[str], object_ids: frozenset[str] | None) -> bool:
        if type(nodes) is not dict or nodes.keys() != addresses:
            return False
        lists = nodes.values()
        try:
            if not _ONLY_LISTS.issuperset(map(type, lists)):
                return False
            known = _perceptual_names() if space == "perceptual" else self._task_known.setdefault(object_ids, set())
            if not known.issuperset(chain.from_iterable(lists)) and (
                    space == "perceptual" or not self._learn_task(chain.from_iterable(lists), known, object_ids)):
                return False
            # no name twice on a node: the lists are as long as their sets
            return sum(map(len, lists)) == sum(map(len, map(set, lists)))
        except TypeError:  # an unhashable "symbol" (a list, an object): the full check names it
            return False

    @staticmethod
    def _learn_task(symbols: Iterable[Any], known: set[str], object_ids: frozenset[str] | None) -> bool:
        """Whether every name not yet `known` is in Γ^S with ids of this scene (then it is known from now on)."""
        for s in set(symbols) - known:
            if type(s) is not str or not s or check_task_symbol(s, object_ids) is not None:
                return False
            known.add(s)
        return True


_ONLY_LISTS = frozenset((list,))


# -- scenes ------------------------------------------------------------------------------------------------

SceneObjects = Callable[[str], frozenset[str]]


def default_scene_objects(corpus_dir: str | os.PathLike[str] | None = None, *, full_check: bool = False
                          ) -> SceneObjects:
    """Resolve a scene id to its true object ids: ``<corpus>/scenes/<id>.json`` first (generated corpora ship
    their scene specs), then the project's ``scenes/<id>.json``.

    By default only the spec's object ids are read (a full spec check places every footprint, ~50 ms a scene:
    too slow for a corpus over 1,000 generated scenes); a spec that is missing or has no readable ids goes
    through `lpmtool.world.load_spec`, whose error names what is wrong. `full_check` always uses it.
    """
    cache: dict[str, frozenset[str]] = {}

    def resolve(scene_id: str) -> frozenset[str]:
        if scene_id in cache:
            return cache[scene_id]
        local = Path(corpus_dir) / "scenes" / f"{scene_id}.json" if corpus_dir is not None else None
        if local is None or not local.exists():
            from lpmtool.paths import scenes_dir

            local = scenes_dir() / f"{scene_id}.json"
        ids = None if full_check else _spec_ids(local)
        if ids is None:
            try:
                from lpmtool import world
            except ImportError as exc:  # the world area is not installed in this checkout
                raise BadInput(f"cannot check scene {scene_id!r}: lpmtool.world is unavailable ({exc})") from None
            try:
                spec = world.load_spec(local if local.exists() else scene_id)
            except LpmError as exc:
                raise BadInput(f"unknown scene {scene_id!r}: {exc}") from None
            ids = frozenset(str(o.id) for o in spec.objects)
        cache[scene_id] = ids
        return ids

    return resolve


def _spec_ids(path: Path) -> frozenset[str] | None:
    try:
        raw = json.loads(path.read_text(encoding="utf-8"))
        ids = [o["id"] for o in raw["objects"]]
    except (OSError, ValueError, KeyError, TypeError):
        return None
    if not ids or not all(isinstance(i, str) for i in ids):
        return None
    return frozenset(ids)
