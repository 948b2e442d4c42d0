"""World-model features of the symbol grounding model, vectorised over the objects of a world model.

Everything here is computed with numpy on per-object arrays; candidate rows (objects, picks, places) gather
from them by argument index. Nothing loops over candidates in Python, so the cost of a phrase grows with the
size of the symbol space (places are quadratic in the objects) -- the effect the paper measures on Υ vs Υ*.
"""

from __future__ import annotations

import math

import numpy as np

from lpmtool.dcg.hashing import PAD, token
from lpmtool.world_model import WorldModel

PROPERTIES = ("color", "geometry", "label", "region")
#: order directions: (name, coordinate key, largest first?) -- robot frame: +y left, +x away from the robot
DIRECTIONS = (("left", "y", True), ("right", "y", False), ("near", "x", False), ("far", "x", True),
              ("big", "size", True), ("small", "size", False))
#: groups of objects an order is taken among: all, or the objects sharing these perceived properties
STATIC_GROUPS = (("all", ()), ("color", ("color",)), ("geometry", ("geometry",)), ("label", ("label",)),
                 ("color+geometry", ("color", "geometry")), ("color+label", ("color", "label")))
DISTANCE_BINS = (0.08, 0.15, 0.3)
#: A value joins a word's disjunctive meaning only when at least this share of the word's uses show it (so that
#: a few mislabelled referents do not make "cup" mean "cup or ball").
MEMBER_SHARE = 0.1
#: A second or third kind joins a noun's meaning ("box": the crackers box or the pudding box, about half each)
#: only when at least this share of the noun's uses show it: below, the uses are perceived referents with a wrong
#: label, and "cup" must not come to mean "cup or ball" (`Semantics._kinds`).
KIND_SHARE = 0.25
#: ... and the kinds a noun names must cover at least this share of its uses when the rest are such rare labels
MOSTLY = 0.75


def object_arrays(world_model: WorldModel) -> dict[str, np.ndarray]:
    """Per-object coordinates (NaN when not perceived) and property hashes (0 when not computed)."""
    n = len(world_model.objects)
    xyz = np.full((n, 3), np.nan)
    lo = np.full((n, 3), np.nan)
    hi = np.full((n, 3), np.nan)
    size = np.full(n, np.nan)
    props = {p: np.zeros(n, dtype=np.uint64) for p in PROPERTIES}
    for i, o in enumerate(world_model.objects):
        if o.has("position"):
            xyz[i] = np.asarray(o.get("position"), dtype=float)[:3]
        elif o.has("obb"):
            xyz[i] = np.asarray(o.get("obb")[0], dtype=float)
        elif o.has("aabb"):
            a, b = (np.asarray(v, dtype=float) for v in o.get("aabb"))
            xyz[i] = (a + b) / 2
        if o.has("aabb"):
            lo[i], hi[i] = (np.asarray(v, dtype=float) for v in o.get("aabb"))
        elif o.has("obb"):
            c, ext, rot = (np.asarray(v, dtype=float) for v in o.get("obb"))
            half = np.abs(rot.reshape(3, 3)) @ (ext / 2)
            lo[i], hi[i] = c - half, c + half
        # an object's size: its own (oriented) box's volume, what a size superlative's `bd:oriented` gives Υ*
        # (an axis-aligned box overstates an object turned on the table); the axis-aligned one otherwise
        if o.size is not None:
            size[i] = o.size
        for p in PROPERTIES:
            v = o.get(p)
            if v is not None:
                props[p][i] = token(str(v))
    return {"x": xyz[:, 0], "y": xyz[:, 1], "size": size, "lo": lo, "hi": hi, **props}


def extreme_columns(keys: np.ndarray, known: np.ndarray, members: np.ndarray, tokens: np.ndarray) -> np.ndarray:
    """(n, D) token columns: per direction d, `tokens[d]` on the member with the largest `keys[d]` (the
    coordinate signed so that the extreme is the largest), none when fewer than two members have a known
    value (being the extreme of one says nothing). Ties: the lower index wins (the first maximum), as in
    `group_extremes`. `known` is ``~np.isnan(keys)``, computed once per world model."""
    n = keys.shape[1]
    out = np.zeros((n, keys.shape[0]), dtype=np.uint64)
    if n == 0:
        return out
    valid = known & members[None, :]
    winner = np.argmax(np.where(valid, keys, -np.inf), axis=1)
    some = np.flatnonzero(np.count_nonzero(valid, axis=1) >= 2)
    out[winner[some], some] = tokens[some]
    return out


def same_group(arrays: dict[str, np.ndarray], props: tuple[str, ...], n: int) -> np.ndarray:
    """(n, n): objects i and j share their perceived values of `props` (an unknown value is a value of its
    own: the objects lacking it form one group)."""
    same = np.ones((n, n), dtype=bool)
    for p in props:
        v = arrays[p]
        same &= v[:, None] == v[None, :]
    return same


def group_extremes(arrays: dict[str, np.ndarray], same: np.ndarray) -> np.ndarray:
    """(G, D, n) masks: object i is the extreme along direction d (`DIRECTIONS`) of its group under grouping g
    (`same[g]`, from `same_group`).

    Objects with an unknown value (NaN) or alone in their group are never extreme; ties go to the lower index.
    All groupings and directions at once, by comparing every pair of objects: i wins when it beats each other
    known member of its group. World models hold tens of objects, so the (G, D, n, n) comparison is small and
    one numpy pass replaces a sort per grouping and direction.
    """
    keys = np.stack([arrays[k] if largest else -arrays[k] for _, k, largest in DIRECTIONS])  # (D, n)
    n = keys.shape[1]
    known = ~np.isnan(keys)
    peers = same[:, None, :, :] & known[None, :, None, :]  # (G, D, i, j): j is a known member of i's group
    idx = np.arange(n)
    ki, kj = keys[:, :, None], keys[:, None, :]
    beats = (ki > kj) | ((ki == kj) & (idx[:, None] <= idx[None, :]))  # (D, i, j); i "beats" itself
    return known[None] & (peers.sum(axis=3) >= 2) & (~peers | beats[None]).all(axis=3)


#: (G, D) tokens of the static extremes, ``o:ex:<direction>:<group>``
_EXTREME_TOKENS = np.array([[token(f"o:ex:{d}:{g}") for d, _, _ in DIRECTIONS] for g, _ in STATIC_GROUPS],
                           dtype=np.uint64)


def static_object_tokens(arrays: dict[str, np.ndarray], n: int) -> np.ndarray:
    """(n, k) tokens that depend on the world model only: order among objects sharing perceived properties
    (one column per group and direction, group-major), properties an adaptive world model did not compute."""
    same = np.stack([same_group(arrays, props, n) for _, props in STATIC_GROUPS])
    wins = group_extremes(arrays, same)
    cols = [np.where(wins, _EXTREME_TOKENS[:, :, None], PAD).reshape(_EXTREME_TOKENS.size, n).T]
    unknown = [np.where(arrays[p] == PAD, np.uint64(token(f"o:{p}:unknown")), PAD) for p in PROPERTIES]
    unknown += [np.where(np.isnan(arrays[key]), np.uint64(token(f"o:{key}:unknown")), PAD) for key in ("y", "size")]
    cols.append(np.stack(unknown, axis=1))
    return np.concatenate(cols, axis=1).astype(np.uint64)


def pair_tokens(arrays: dict[str, np.ndarray], a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(m, 2) tokens of the current spatial relation between place arguments a and b: distance bin, a inside
    or on top of b's box."""
    dx = arrays["x"][a] - arrays["x"][b]
    dy = arrays["y"][a] - arrays["y"][b]
    dist = np.hypot(dx, dy)
    bins = np.digitize(np.nan_to_num(dist, nan=np.inf), DISTANCE_BINS)
    dist_tok = np.array([token(f"pair:dist{i}") for i in range(len(DISTANCE_BINS) + 1)], dtype=np.uint64)[bins]
    dist_tok = np.where(np.isnan(dist), np.uint64(token("pair:dist?")), dist_tok)
    lo, hi = arrays["lo"], arrays["hi"]
    inside_xy = np.all((lo[a, :2] >= lo[b, :2] - 0.01) & (hi[a, :2] <= hi[b, :2] + 0.01), axis=1)
    above = lo[a, 2] >= hi[b, 2] - 0.02
    rel = np.where(inside_xy & above, np.uint64(token("pair:on")),
                   np.where(inside_xy, np.uint64(token("pair:in")), PAD))
    return np.stack([dist_tok, rel], axis=1).astype(np.uint64)


# ---- learned description semantics -------------------------------------------------------------------------
#: the perceived properties a word of a description may mean (regions come through PPs and region NPs)
WORD_SLOTS = ("color", "geometry", "label")


class Semantics:
    """What the words of a description mean in a world model, learned from the Γ^S annotations.

    - property words: word `w` means (slot, value) when, over the training NPs with `w` among their own words
      and gold objects, the gold objects' perceived value of that slot is `value` in at least `min_fraction` of
      them (and `min_count` times), and the value is not one nearly every description has;
    - superlative words: word `w` orders along (coordinate, largest first?) when, over the single-referent NPs
      with `w` whose words describe at least two objects, the referent is the extreme along that direction
      among the described objects in at least `sup_fraction` of them (lower than `min_fraction`: perceived
      boxes and positions are noisy, and a superlative word is rare);
    - relations: the distance below which "near" holds, learned from the NPs with a `near` landmark.

    At inference `describe` marks, per object, whether it matches every property the words mean (unknown
    values, which an adaptive world model did not compute, are neither a match nor a mismatch) and whether it
    is the extreme of the described objects along the superlative's direction.
    """

    def __init__(self, *, min_count: int = 2, min_fraction: float = 0.9, sup_fraction: float = 0.65) -> None:
        self.min_count = min_count
        self.min_fraction = min_fraction
        self.sup_fraction = sup_fraction
        self.properties_: dict[str, list[tuple[str, int]]] = {}
        self.superlatives_: dict[str, tuple[str, bool]] = {}
        self.near_m_: float = 0.16

    # -- learning
    def fit(self, samples: list[tuple[list[str], dict[str, np.ndarray], np.ndarray]],
            near: list[tuple[float, bool]], ordering: set[str] | None = None,
            nouns: set[str] | None = None) -> Semantics:
        """`samples`: (own words of an NP, its world model's object arrays, gold object mask) for NPs with
        gold objects; `near`: (distance of an object of the inner NP to the landmark, is it a referent);
        `ordering`: the words that may be superlatives (the parser's JJS words; None: any word), so that a
        noun that happens to pick the nearest of its kind ("can") does not become one; `nouns`: the parser's
        NN/NNS words, which the size principle may narrow to the labels they name (`_kinds`)."""
        from collections import defaultdict

        self.__dict__.pop("_meanings_memo", None)  # the meanings change (`meanings`)
        self.nouns_ = frozenset(nouns or ())
        shared = []
        for words, arrays, gold in samples:
            values = set()
            for slot in WORD_SLOTS:
                v = arrays[slot][gold]
                v = v[v != PAD]
                if v.size and (v == v[0]).all():
                    values.add((slot, int(v[0])))
            shared.append((set(words), values))
        # Two passes: the second explains a value away when another word of the phrase, one with a single
        # meaning ("orange"), already means it, so "cubes" does not come to mean orange from "the orange cubes".
        # Only a word of several meanings is open to explaining away (two one-meaning words of a compound,
        # "sugar packet", would explain each other away).
        first = self._property_pass(shared, {})
        second = self._property_pass(shared, {w: m[0] for w, m in first.items() if len(m) == 1})
        self.properties_ = {w: (second.get(w, []) if len(m) > 1 else m) for w, m in first.items()}
        self.properties_ = {w: m for w, m in self.properties_.items() if m}
        self.properties_.update(self._disjunctive(shared))
        if nouns:
            self.properties_.update(self._kinds(samples, nouns))
        # superlatives
        hits: dict[tuple[str, str, bool], int] = defaultdict(int)
        seen1: dict[str, int] = defaultdict(int)
        for words, arrays, gold in samples:
            if gold.sum() != 1:
                continue
            for w in set(words):
                if ordering is not None and w not in ordering:
                    continue
                others = [x for x in words if x != w]
                described = self.matches(others, arrays)[0]
                if described.sum() < 2 or not described[gold].all():
                    continue
                seen1[w] += 1
                for _, key, largest in DIRECTIONS:
                    win = self._winner(arrays[key], described, largest)
                    if win is not None and gold[win]:
                        hits[(w, key, largest)] += 1
        sups: dict[str, tuple[int, str, bool]] = {}
        for (w, key, largest), c in sorted(hits.items()):
            if c >= self.min_count and c >= self.sup_fraction * seen1[w] and w not in self.properties_:
                if w not in sups or c > sups[w][0]:
                    sups[w] = (c, key, largest)
        self.superlatives_ = {w: (k, lg) for w, (_, k, lg) in sups.items()}
        pos = [d for d, y in near if y and np.isfinite(d)]
        neg = [d for d, y in near if not y and np.isfinite(d)]
        if pos:
            hi = max(pos)
            above = [d for d in neg if d > hi]
            self.near_m_ = (hi + min(above)) / 2 if above else hi * 1.1
        self.__dict__.pop("_meanings_memo", None)  # filled while the superlatives were not yet known
        return self

    def _disjunctive(self, shared: list[tuple[set[str], set[tuple[str, int]]]], most: int = 3
                     ) -> dict[str, list[tuple[str, int]]]:
        """Words that mean one of a few values of a property ("box": a crackers box or a pudding box).

        For a word without a meaning, the phrases where no other word means anything of a property: if at most
        `most` values of that property, each seen `min_count` times, account for `min_fraction` of them, the
        word means any of those values (matching takes the union)."""
        from collections import Counter, defaultdict

        out: dict[str, list[tuple[str, int]]] = {}
        words_seen = {w for words, _ in shared for w in words}
        for w in sorted(words_seen - set(self.properties_)):
            per_slot: dict[str, Counter] = defaultdict(Counter)
            totals: Counter = Counter()
            for words, values in shared:
                if w not in words:
                    continue
                for slot in WORD_SLOTS:
                    if any(s == slot for x in words if x != w for s, _ in self.properties_.get(x, [])):
                        continue
                    totals[slot] += 1
                    for s, v in values:
                        if s == slot:
                            per_slot[slot][v] += 1
            for slot, counts in per_slot.items():
                top = []  # the fewest values (most seen first) that account for `min_fraction` of the phrases
                for v, c in counts.most_common(most):
                    if c < max(self.min_count, MEMBER_SHARE * totals[slot]):
                        break
                    top.append((v, c))
                    if sum(x for _, x in top) >= self.min_fraction * totals[slot]:
                        break
                if len(top) >= 2 and sum(c for _, c in top) >= self.min_fraction * totals[slot]:
                    out[w] = [(slot, v) for v, _ in sorted(top)]
                    break
        return out

    def _kinds(self, samples: list[tuple[list[str], dict[str, np.ndarray], np.ndarray]], nouns: set[str],
               most: int = 3) -> dict[str, list[tuple[str, int]]]:
        """The size principle for nouns of a shape: "box" means the crackers box or the pudding box, not
        every cuboid.

        A noun whose learned meaning is a geometry but no label ("box": cuboid) is narrowed to the labels its
        referents had, when the fewest labels (at most `most`, each seen `min_count` times, the second and third
        in `KIND_SHARE` of the uses) that account for `min_fraction` of the phrases with the noun (`MOSTLY` when
        the other labels are rarer than that) exist, and the objects of those labels do have that geometry (in `min_fraction` of
        the training world models' objects): the smallest meaning consistent with every use is the one a
        learner should take. A noun that learned no meaning at all (every use of "can" says which can; a use
        of "box" with several boxes shares no label) is given the labels of its uses by the same rule. A noun used for every kind of its shape keeps the geometry (more than `most`
        labels); other words explain nothing away here ("crackers box" is a use of "box" for a crackers box).
        """
        from collections import Counter, defaultdict

        uses: dict[str, list[frozenset[int]]] = defaultdict(list)
        geometry_of: dict[int, Counter] = defaultdict(Counter)
        seen_arrays: set[int] = set()
        for words, arrays, gold in samples:
            if id(arrays) not in seen_arrays:
                seen_arrays.add(id(arrays))
                for lab, geo in zip(arrays["label"].tolist(), arrays["geometry"].tolist(), strict=True):
                    if lab != PAD and geo != PAD:
                        geometry_of[int(lab)][int(geo)] += 1
            labs = arrays["label"][gold]
            labs = labs[labs != PAD]
            if not labs.size:
                continue
            for w in set(words) & nouns:
                uses[w].append(frozenset(int(v) for v in labs.tolist()))
        out: dict[str, list[tuple[str, int]]] = {}
        for w, used in sorted(uses.items()):
            meaning = self.properties_.get(w, [])
            geos = [v for slot, v in meaning if slot == "geometry"]
            if any(slot == "label" for slot, _ in meaning) or len(geos) > 1 or meaning and not geos:
                continue
            counts = Counter(v for u in used for v in u)
            top: set[int] = set()  # the fewest labels (most used first) that cover `min_fraction` of the uses
            for v, c in counts.most_common(most):
                if c < max(self.min_count, (KIND_SHARE if top else MEMBER_SHARE) * len(used)):
                    break
                top.add(v)
                if sum(u <= top for u in used) >= self.min_fraction * len(used):
                    break
            covered = sum(u <= top for u in used)
            # short of `min_fraction` only because the other labels are each too rare to be a kind the noun
            # names (mislabelled referents: 15% of "cup"s perceived as balls), the noun means its kinds when
            # they still cover `MOSTLY` of its uses
            if not top or covered < MOSTLY * len(used):
                continue
            shaped = not geos or all(geometry_of[v][geos[0]] >= self.min_fraction * sum(geometry_of[v].values())
                                     for v in top)
            if shaped:
                out[w] = [*meaning, *(("label", v) for v in sorted(top))]
        return out

    def _property_pass(self, shared: list[tuple[set[str], set[tuple[str, int]]]],
                       explains: dict[str, tuple[str, int]]) -> dict[str, list[tuple[str, int]]]:
        from collections import defaultdict

        seen: dict[tuple[str, str, int], int] = defaultdict(int)
        seen_w: dict[str, int] = defaultdict(int)
        together: dict[tuple[str, str, int], int] = defaultdict(int)
        base: dict[tuple[str, int], int] = defaultdict(int)
        for words, values in shared:
            for sv in values:
                base[sv] += 1
            for w in words:
                seen_w[w] += 1
                explained = {explains[x] for x in words if x != w and x in explains}
                for slot, v in values:
                    if (slot, v) not in explained:
                        together[(w, slot, v)] += 1
                for sv in explained:
                    seen[(w, *sv)] -= 1
        n = max(len(shared), 1)
        props: dict[str, list[tuple[str, int]]] = defaultdict(list)
        for (w, slot, v), c in sorted(together.items()):
            denominator = seen_w[w] + seen[(w, slot, v)]
            if c >= self.min_count and c >= self.min_fraction * denominator and base[(slot, v)] < 0.6 * n:
                props[w].append((slot, v))
        return dict(props)

    @staticmethod
    def _winner(values: np.ndarray, members: np.ndarray, largest: bool) -> int | None:
        valid = members & ~np.isnan(values)
        if valid.sum() < 1:
            return None
        key = np.where(valid, values if largest else -values, -np.inf)
        return int(np.argmax(key))

    # -- inference
    def meanings(self, word: str) -> list[tuple[str, int]]:
        """The learned properties of a word; a word without any borrows those of a known word that shares its
        stem, one extending the other by at most two letters ("balls" and "ball")."""
        memo = self.__dict__.setdefault("_meanings_memo", {})  # a function of the fitted semantics only
        hit = memo.get(word)
        if hit is None:
            if word in self.properties_ or word in self.superlatives_:
                hit = self.properties_.get(word, [])
            else:
                stem = self.stem_of(word)
                hit = self.properties_[stem] if stem is not None else []
            if len(memo) > 4096:
                memo.clear()
            memo[word] = hit
        return hit

    def stem_of(self, word: str) -> str | None:
        """The known word a word without a learned meaning borrows it from (`meanings`): one with a meaning that
        shares its stem, one extending the other by at most two letters ("gears" -> "gear"); None if none does
        (or the word has a meaning of its own)."""
        from lpmtool.language.known import stem_partner

        if word in self.properties_ or word in self.superlatives_:
            return None
        return stem_partner(word, self.properties_)

    def __getstate__(self) -> dict:
        state = dict(self.__dict__)
        state.pop("_meanings_memo", None)  # a per-process memo, not part of the model
        return state

    def _mismatches(self, words: list[str], arrays: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray, bool]:
        n = arrays["x"].size
        unknown = np.zeros(n, dtype=bool)
        # a word's values of one slot are a disjunction ("box": crackers box or pudding box); the words of a
        # phrase are a conjunction, so each slot keeps the values every word that speaks of it allows
        # ("crackers box": the crackers box; "chips can": the chips can, not the master chef can)
        wanted: dict[str, set[int]] = {}
        for w in words:
            mine: dict[str, set[int]] = {}
            for slot, v in self.meanings(w):
                mine.setdefault(slot, set()).add(v)
            for slot, vs in mine.items():
                wanted[slot] = wanted[slot] & vs if slot in wanted else vs
        mismatches = np.zeros(n, dtype=np.int64)
        for slot, vs in wanted.items():
            vals = arrays[slot]
            unk = vals == PAD
            if vs:  # a word means a handful of values: equality tests, what np.isin gives
                held = np.zeros(n, dtype=bool)
                for v in sorted(vs):
                    held |= vals == np.uint64(v)
                mismatches += ~(unk | held)
            else:
                mismatches += ~unk
            unknown |= unk
        return mismatches, unknown, bool(wanted)

    def matches(self, words: list[str], arrays: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray, bool]:
        """(no known mismatch, some property unknown, the words mean some property) per object."""
        mismatches, unknown, any_prop = self._mismatches(words, arrays)
        return mismatches == 0, unknown, any_prop

    def describe(self, words: list[str], arrays: dict[str, np.ndarray]) -> list[np.ndarray]:
        """Per-object token columns for a phrase's own words."""
        n = arrays["x"].size
        if n <= _SMALL_WORLD:
            small = self._describe_small(words, arrays, n)
            if small is not None:
                return small
        ok, unknown, any_prop = self.matches(words, arrays)
        sups = [self.superlatives_[w] for w in words if w in self.superlatives_]
        cols = []
        if any_prop:
            # (No fallback to the objects that miss fewest properties when none matches: "the gear" with no
            # gear on the table means nothing, not the nearest fit; reference semantics then says so.)
            cols.append(np.where(ok & ~unknown, _T["d:match"], np.where(ok, _T["d:unknown"], _T["d:mismatch"])))
        selected = ok.copy()
        if sups:
            key, largest = sups[0]
            values = arrays[key]
            win = self._winner(values, ok, largest)
            winner = np.zeros(n, dtype=bool)
            if win is not None:
                winner[win] = True
            cols.append(np.where(winner, _T["d:sup:win"],
                                 np.where(ok & np.isnan(values), _T["d:sup:unknown"],
                                          np.where(ok, _T["d:sup:lose"], PAD))))
            selected &= winner
        if any_prop or sups:
            cols.append(np.where(selected, _T["d:sel"], _T["d:notsel"]))
            cols.append(np.where(selected, _T[f"d:sel:{int(min(selected.sum(), 3))}"], PAD))
        return cols


    def _wanted(self, words: list[str]) -> dict[str, set[int]]:
        """Per slot, the values every word that speaks of it allows (`_mismatches`)."""
        wanted: dict[str, set[int]] = {}
        for w in words:
            mine: dict[str, set[int]] = {}
            for slot, v in self.meanings(w):
                mine.setdefault(slot, set()).add(int(v))
            for slot, vs in mine.items():
                wanted[slot] = wanted[slot] & vs if slot in wanted else vs
        return wanted

    def _describe_small(self, words: list[str], arrays: dict[str, np.ndarray], n: int) -> list[np.ndarray] | None:
        """`describe` over a handful of objects (Υ*'s) in plain Python: the same columns (each object's
        mismatches and unknown properties, the superlative's winner: the first of the largest known values, as
        `np.argmax` picks), without numpy's per-call cost on arrays of a few values. None in the one case it does
        not decide as `_winner` does (an infinite best value)."""
        wanted = self._wanted(words)
        mism = [0] * n
        unknown = [False] * n
        for slot, vs in wanted.items():
            for i, v in enumerate(arrays[slot].tolist()):
                if v == 0:  # PAD: not computed
                    unknown[i] = True
                elif v not in vs:
                    mism[i] += 1
        ok = [m == 0 for m in mism]
        any_prop = bool(wanted)
        sups = [self.superlatives_[w] for w in words if w in self.superlatives_]
        cols = []
        if any_prop:
            cols.append(np.array([_T["d:match"] if o and not u else _T["d:unknown"] if o else _T["d:mismatch"]
                                  for o, u in zip(ok, unknown, strict=True)], dtype=np.uint64))
        selected = ok
        if sups:
            key, largest = sups[0]
            values = arrays[key].tolist()
            win, best = None, 0.0
            for i, (o, v) in enumerate(zip(ok, values, strict=True)):
                if o and v == v:  # (v == v: not NaN)
                    kv = v if largest else -v
                    if win is None or kv > best:
                        win, best = i, kv
            if win is not None and best == -math.inf:
                return None
            cols.append(np.array([_T["d:sup:win"] if i == win else _T["d:sup:unknown"] if o and v != v
                                  else _T["d:sup:lose"] if o else PAD
                                  for i, (o, v) in enumerate(zip(ok, values, strict=True))], dtype=np.uint64))
            selected = [o and i == win for i, o in enumerate(ok)]
        if any_prop or sups:
            count = _T[f"d:sel:{min(sum(selected), 3)}"]
            cols.append(np.array([_T["d:sel"] if x else _T["d:notsel"] for x in selected], dtype=np.uint64))
            cols.append(np.array([count if x else PAD for x in selected], dtype=np.uint64))
        return cols


#: `Semantics.describe` runs in plain Python up to this many objects (`_describe_small`)
_SMALL_WORLD = 24

_T = {s: np.uint64(token(s)) for s in ("d:match", "d:unknown", "d:mismatch", "d:sup:win", "d:sup:unknown",
                                      "d:sup:lose", "d:sel", "d:notsel", "d:sel:0", "d:sel:1", "d:sel:2",
                                      "d:sel:3")}
