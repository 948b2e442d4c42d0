"""The SG's symbol space of a world model, and the tables its features are built from.

`grounding_space(world_model)` is Γ^S of one world model (`lpmtool.symbols.task_space`: objects, the constant
property/region/relation symbols, one pick per object, one place per ordered pair and relation) with the
candidate-side tables the SG domain's tokens read (object arrays, extremes, place membership, layouts);
`world_model_space` keeps the last few spaces by world model, so the inferences of one observation share one.
The context templates and child summaries the domain combines per phrase are built here too. Split from
`lpmtool.models.sg` (the model, its lexicon and its domain), which re-exports the public functions.
"""

from __future__ import annotations

import functools
import weakref
from typing import Any

import numpy as np

from lpmtool.dcg import SymbolSpace
from lpmtool.dcg.hashing import token, token_array
from lpmtool.models.sg_features import (
    DIRECTIONS,
    PROPERTIES,
    object_arrays,
    pair_tokens,
    static_object_tokens,
)
from lpmtool.symbols import constant_symbols, task_space
from lpmtool.symbols.task import PLACE_RELATIONS
from lpmtool.world_model import WorldModel


@functools.lru_cache(maxsize=4096)
def _tok(s: str) -> np.uint64:
    """A token as a numpy scalar, memoised: context tokens are built per phrase and per combination."""
    return np.uint64(token(s))


@functools.lru_cache(maxsize=64)
def _landmark_token_rows(landmark_type: str) -> tuple[np.uint64, np.ndarray]:
    """The "closest to" token and the four distance-bin tokens towards a child of this phrase type."""
    bins = np.array([token(f"o:dist_to@{landmark_type}:{k}") for k in range(4)], dtype=np.uint64)
    bins.flags.writeable = False
    return _tok(f"o:closest_to@{landmark_type}"), bins


#: distance bins of a landmark (m): `np.digitize` is `searchsorted(..., side="right")` on increasing bins
_LANDMARK_BINS = np.array((0.1, 0.2, 0.35))
_EXTREME_LEX = np.array([token(f"o:ex:{d}:lex") for d, _, _ in DIRECTIONS], dtype=np.uint64)
_EXTREME_CHILD = np.array([token(f"o:ex:{d}:child") for d, _, _ in DIRECTIONS], dtype=np.uint64)


@functools.lru_cache(maxsize=256)
def _membership_tokens(types: tuple[str, ...]) -> dict[str, np.ndarray]:
    """Token rows of the membership columns (in some child, then in each child by phrase type) for objects,
    picks and places (a place: the first argument's column, then the second's), when true and when false."""
    def row(names: list[str]) -> np.ndarray:
        return np.array([token(s) if s else 0 for s in names], dtype=np.uint64)

    place = ["place:a_in_child", "place:b_in_child"] + [f"place:{x}_in@{t}" for t in types for x in "ab"]
    return {
        "object": row(["o:in_child"] + [f"o:in@{t}" for t in types]),
        "const": row(["c:in_child"] + [f"c:in@{t}" for t in types]),
        "pick": row(["pick:a_in_child"] + [f"pick:a_in@{t}" for t in types]),
        "pick_not": row(["pick:a_not_in_child"] + [""] * len(types)),
        "place": row(place),
        "place_not": row(["place:a_not_in_child", "place:b_not_in_child"] + [""] * (2 * len(types))),
    }


@functools.lru_cache(maxsize=64)
def _layout(ids: tuple[str, ...]) -> dict[str, Any]:
    """What Γ^S of a world model with these object ids is whatever the objects' properties: the names in
    `task_space` order, the kind/value/rel columns and their token hashes, the pick and place arguments.
    World models with the same ids share it (every Υ of a scene, an instruction's Υ* perceived again); its
    arrays are read-only."""
    n = len(ids)
    names = task_space(ids)
    consts = constant_symbols()
    m = len(names)
    kind: list[str | None] = ["object"] * n + [c.split(":")[0] for c in consts] + ["constraint"] * (m - n - len(consts))
    value: list[str | None] = [None] * n + [c.split(":")[1] for c in consts] + ["pick"] * n
    # places in `task_space` order: for a, for relation, for b != a (lists built whole, not appended to)
    n_rel, n_place = len(PLACE_RELATIONS), n * len(PLACE_RELATIONS) * max(n - 1, 0)
    value += ["place"] * n_place
    rel: list[str | None] = [None] * (n + len(consts) + n)
    rel += [r for r in PLACE_RELATIONS for _ in range(n - 1)] * n
    others = np.array([[b for b in range(n) if b != a] for a in range(n)], dtype=np.int64).reshape(n, max(n - 1, 0))
    lead = np.full(n + len(consts), -1, dtype=np.int64)
    a_arr = np.concatenate([lead, np.arange(n), np.repeat(np.arange(n), n_rel * max(n - 1, 0))])
    b_arr = np.concatenate([lead, np.full(n, -1, dtype=np.int64), np.repeat(others, n_rel, axis=0).ravel()])
    places = np.flatnonzero(b_arr >= 0)
    out = {
        "names": names, "kind": kind, "value": value, "rel": rel, "n_consts": len(consts),
        "hashed": {"name": token_array(names), "kind": token_array(kind), "value": token_array(value),
                   "rel": token_array(rel)},
        "a": a_arr, "b": b_arr, "places": places, "place_a": a_arr[places], "place_b": b_arr[places],
        "place_ab": np.stack([a_arr[places], b_arr[places]], axis=1),
        "picks": np.arange(n + len(consts), 2 * n + len(consts)),
    }
    for v in [*out["hashed"].values(), a_arr, b_arr, places, out["place_a"], out["place_b"], out["place_ab"],
              out["picks"]]:
        v.flags.writeable = False
    return out


def grounding_space(world_model: WorldModel) -> SymbolSpace:
    """Γ^S of a world model as a DCG symbol space (candidate order = `task_space`)."""
    ids = tuple(world_model.ids)
    n = len(ids)
    lay = _layout(ids)
    names = lay["names"]
    m, nc = len(names), lay["n_consts"]
    props: dict[str, list[str | None]] = {}
    hashed = dict(lay["hashed"])
    for p in PROPERTIES:
        col: list[str | None] = [None] * m
        for i, o in enumerate(world_model.objects):
            v = o.get(p)
            col[i] = str(v) if v is not None else None
        props[p] = col
        h = np.zeros(m, dtype=np.uint64)  # = token_array(col): the objects' values, None (PAD) elsewhere
        h[:n] = token_array(col[:n])
        hashed[p] = h
    arrays = object_arrays(world_model)
    places = lay["places"]
    extra = {
        "n_objects": n,
        "arrays": arrays,
        "static": static_object_tokens(arrays, n),
        "picks": lay["picks"],
        "places": places,
        "a": lay["a"],
        "b": lay["b"],
        "pair": pair_tokens(arrays, lay["place_a"], lay["place_b"]),
        # candidate order (objects, constants, picks, places) as slices: rows are written block by block
        "pick_rows": slice(n + nc, 2 * n + nc),
        "place_rows": slice(2 * n + nc, m),
        "place_a": lay["place_a"],
        "place_b": lay["place_b"],
        "place_ab": lay["place_ab"],
        "xy": np.stack([arrays["x"], arrays["y"]], axis=1),  # object positions (n, 2), for landmark distances
        # per direction, the coordinate signed so that the extreme is the largest, and whether it is known
        "keys": np.stack([arrays[key] if largest else -arrays[key] for _, key, largest in DIRECTIONS]
                         ).reshape(len(DIRECTIONS), n),
        "known_keys": ~np.isnan(np.stack([arrays[key] for _, key, _ in DIRECTIONS]).reshape(len(DIRECTIONS), n)),
        "phrase_memo": {},
    }
    return SymbolSpace(
        names=names,
        attributes={"name": names, "kind": lay["kind"], "value": lay["value"], "rel": lay["rel"], **props},
        token_attributes=("kind", "value", "rel", *PROPERTIES),
        match_pairs=(("name", "name"), ("kind", "kind"), ("value", "value"), ("rel", "value"),
                     *((p, "value") for p in PROPERTIES)),
        value_slots=(*PROPERTIES, "value"),  # "value": the constants' (region:left is spelled by "left")
        extra=extra,
        hashed=hashed,
    )


#: world model identity -> (weak reference, fingerprint, its space): see `world_model_space`
_SPACES: dict[int, tuple[weakref.ref, tuple, SymbolSpace]] = {}
_SPACES_KEPT = 16
#: at most this many context templates (one per matrix shape) are kept per space
_TEMPLATES_KEPT = 16


def _forget(ref: weakref.ref) -> None:
    """A kept world model was collected: drop its space (if the entry is still that world model's)."""
    for k, entry in list(_SPACES.items()):
        if entry[0] is ref:
            del _SPACES[k]


def _fingerprint(world_model: WorldModel) -> tuple:
    """What `grounding_space` reads of a world model, by identity: each object's id and its property values'
    identities. Replacing an object or a property value changes it (the space is rebuilt); mutating a value in
    place (writing into a position array) does not, which no code does: perception builds new values."""
    return tuple((o.id, id(o), tuple((k, id(v)) for k, v in o.properties.items())) for o in world_model.objects)


def world_model_space(world_model: WorldModel) -> SymbolSpace:
    """`grounding_space(world_model)`, built once per world model and kept for later inferences on it (the same
    object, `_fingerprint` unchanged): everything in it depends on the world model only (names, attribute
    tokens, the objects' static tokens, the places' pair tokens, the object-to-object distances). What depends
    on the words (`extra["phrase_memo"]`) lives for one inference: it is emptied here, at each inference's start.
    The last `_SPACES_KEPT` world models' spaces are kept, and a space is dropped when its world model is
    collected (a space holds no reference to its world model), so memory follows the live world models."""
    key = _fingerprint(world_model)
    hit = _SPACES.get(id(world_model))
    if hit is not None and hit[0]() is world_model and hit[1] == key:
        space = hit[2]
    else:
        space = grounding_space(world_model)
        if len(_SPACES) >= _SPACES_KEPT:
            for k in [k for k, (ref, _, _) in _SPACES.items() if ref() is None] or [next(iter(_SPACES))]:
                del _SPACES[k]
        _SPACES.pop(id(world_model), None)
        _SPACES[id(world_model)] = (weakref.ref(world_model, _forget), key, space)
    space.extra["phrase_memo"] = {}
    return space


def _extremes(space: SymbolSpace, members: np.ndarray, tokens: np.ndarray) -> np.ndarray:
    """`extreme_columns` of these member objects, memoised for the inference by the members (the phrases and
    child combinations of one instruction share a few object groups: all objects, a child's referents)."""
    key = ("extremes", members.tobytes(), int(tokens[0]))
    hit = space.memo.get(key)
    if hit is None:
        hit = space.memo[key] = _extreme_columns_small(space, members, tokens)
    return hit


def _extreme_columns_small(space: SymbolSpace, members: np.ndarray, tokens: np.ndarray) -> np.ndarray:
    """`extreme_columns(keys, known_keys, members, tokens)` in plain Python over the members (a handful of
    objects: a dozen numpy calls cost more): per direction the first member with the largest known key (what
    `argmax` picks), when at least two members have one. Equal to it (`tests/test_models_sg.py`)."""
    ex = space.extra
    lists = ex.get("key_lists")
    if lists is None:
        lists = ex["key_lists"] = (ex["keys"].tolist(), ex["known_keys"].tolist())
    keys, known = lists
    out = np.zeros((ex["n_objects"], len(keys)), dtype=np.uint64)
    idx = members.nonzero()[0].tolist()
    for d, (kd, vd) in enumerate(zip(keys, known, strict=True)):
        best, value, count = -1, 0.0, 0
        for i in idx:
            if vd[i]:
                count += 1
                if best < 0 or kd[i] > value:
                    best, value = i, kd[i]
        if count >= 2:
            out[best, d] = tokens[d]
    return out


def _child_info(space: SymbolSpace, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool, list[int], list[str],
                                                               list[str]]:
    """What the context tokens read of a child's groundings: its objects and constants as masks over the
    space's objects and constants, whether it expressed an object, its objects, the relations and the regions
    it expressed (in expressed order). Memoised for the inference (the combinations of a phrase, and the
    phrases above, share children)."""
    key = ("child", idx.tobytes())
    hit = space.memo.get(key)
    if hit is None:
        ex = space.extra
        n = ex["n_objects"]
        nc = ex["pick_rows"].start - n
        mask = np.zeros(n, dtype=bool)
        const = np.zeros(nc, dtype=bool)
        expressed = idx.tolist()  # a child expresses a handful: plain Python
        objects = [i for i in expressed if i < n]
        if objects:
            mask[objects] = True
        constants = [i - n for i in expressed if n <= i < n + nc]
        if constants:
            const[constants] = True
        names = [space.names[i] for i in expressed if i >= n] if len(objects) < len(expressed) else []
        rels = [s.split(":")[1] for s in names if s.startswith("relation:")]
        regions = [s.split(":")[1] for s in names if s.startswith("region:")]
        hit = space.memo[key] = (mask, const, bool(objects), objects, rels, regions)
    return hit


def _place_membership_index(ex: dict, width: int) -> np.ndarray:
    """Flat positions in an (objects, width) membership matrix of each place's (column c, first argument),
    (column c, second argument) for c < width, per place: ``in_any.ravel()[it]`` is
    ``in_any[place_ab].transpose(0, 2, 1).reshape(-1, 2 * width)`` by one gather (a table of the space)."""
    tables = ex.setdefault("place_membership", {})
    hit = tables.get(width)
    if hit is None:
        ab = ex["place_ab"]  # (places, 2) argument objects
        hit = (ab[:, None, :] * width + np.arange(width)[None, :, None]).reshape(ab.shape[0], 2 * width)
        hit.flags.writeable = False
        tables[width] = hit
    return hit


def _context_template(space: SymbolSpace, lead: int, width: int, tail: int) -> np.ndarray:
    """A (candidates, lead + width + tail) token matrix holding what depends on the world model only: from
    column `lead`, the objects' static tokens, the places' pair tokens (a table of the space, per shape)."""
    ex = space.extra
    templates = ex.setdefault("context_templates", {})
    out = templates.get((lead, width, tail))
    if out is None:
        if len(templates) >= _TEMPLATES_KEPT:  # (a template is a candidates x width matrix: bounded memory)
            templates.clear()
        n, static = ex["n_objects"], ex["static"]
        out = np.zeros((len(space), lead + width + tail), dtype=np.uint64)
        out[:n, lead:lead + static.shape[1]] = static
        out[ex["place_rows"], lead:lead + ex["pair"].shape[1]] = ex["pair"]
        out.flags.writeable = False
        templates[(lead, width, tail)] = out
    return out


#: `_GroundingDomain._context` splits its matrix (`SplitRows`) from this many PAD entries left out: a split costs
#: a dozen more numpy calls, which the entries not copied, scanned and summed repay from a few thousand
#: (interleaved on the corpus's Υ*, T3 against this threshold: 20,000 +3.5 to 5%, 10,000 +1.8%, 2,000 +3%,
#: splitting everything +1%; complete world models split at any of them)
_SPLIT_FROM = 5000


def _body_template(space: SymbolSpace, lead: int, width: int) -> np.ndarray:
    """`_context_template`'s rows from the constants on (constants, picks, places) as `SplitRows` bodies hold
    them: `lead` match columns, `width` context columns (the places' pair tokens first), the asked column."""
    ex = space.extra
    templates = ex.setdefault("context_templates", {})
    key = ("body", lead, width)
    out = templates.get(key)
    if out is None:
        if len(templates) >= _TEMPLATES_KEPT:
            templates.clear()
        n, places = ex["n_objects"], ex["place_rows"]
        out = np.zeros((len(space) - n, lead + width + 1), dtype=np.uint64)
        out[places.start - n:places.stop - n, lead:lead + ex["pair"].shape[1]] = ex["pair"]
        out.flags.writeable = False
        templates[key] = out
    return out
