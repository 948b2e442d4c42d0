"""The symbol grounding model (eq. 5 on Υ, eq. 6 on Υ*): a DCG over the task symbols Γ^S of a world model.

The symbol space of every phrase is `lpmtool.symbols.task_space(world_model.ids)`: objects, the constant
property/region/relation symbols, one pick per object and one place per ordered pair of objects and relation.
The same code runs on a complete world model Υ and an adaptive one Υ*; only the space's size differs, and that
is where the time goes (places are quadratic in the number of objects).

Candidate features beyond the engine's generic ones (`sg_features`): the object's perceived property values as
tokens (conjoined with the words: "blue" × colour=blue), properties the world model did not compute, the
object's extremeness along left/right, near/far and size among all objects, among those sharing its perceived
colour/geometry/label, among the objects the phrase's words describe and among the child phrases' objects
("the leftmost blue gear" is one NP: the leftmost of the blue cylinders), whether it is a child's object; for
picks and places, whether the arguments are the children's objects, and the current relation between them.

Description semantics (`sg_features.Semantics`, learned in `fit` from the gold object groundings of the NPs,
never from the guide): which perceived property values each word means, which words are superlatives along
which axis, and the distance under which "near" holds. At every phrase they give each object a "the words
describe me" / "I am the extreme of the described objects along the superlative's axis" / "I stand in the
PP's (or relative clause's) relation to its landmark or region" token, conjoined with the phrase's structural
tokens like every context token: the log-linear factor still decides, the tokens only compose what the words
learned to mean. Properties an adaptive world model did not compute are neither a match nor a mismatch.

If nothing in the world model matches a referent, the model expresses no object and no constraint, and
`Grounding.message` says so; it never invents a constraint.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from lpmtool.dcg import DCG, Example, SymbolSpace
from lpmtool.dcg import io as model_io
from lpmtool.dcg.factor import SplitRows
from lpmtool.dcg.hashing import PAD, token
from lpmtool.dcg.lexicon import Lexicon
from lpmtool.dcg.space import member
from lpmtool.language import Phrase, is_relative_wrapper
from lpmtool.language.known import read_as_known
from lpmtool.models.sg_features import (
    Semantics,
    object_arrays,
)
from lpmtool.models.sg_space import (
    _EXTREME_CHILD,
    _EXTREME_LEX,
    _LANDMARK_BINS,
    _SPLIT_FROM,
    _body_template,
    _child_info,
    _context_template,
    _extremes,
    _landmark_token_rows,
    _membership_tokens,
    _place_membership_index,
    _tok,
    grounding_space,  # noqa: F401 - re-exported: Γ^S of a world model
    world_model_space,
)
from lpmtool.world_model import WorldModel


class _DisjunctiveLexicon(Lexicon):
    """The DCG's lexicon, with the disjunctive meanings of the description semantics where it learned none.

    The lexicon learns what a word means when one value shows in nearly all its uses ("red": red, "cup": cup);
    a noun for one of a few kinds ("box": the crackers box or the pudding box; "ball": a ball or the soccer
    ball) shows no single value often enough, so it meant nothing there, and "the box" was grounded by weights
    learned for the word "box" inside "crackers box" and "pudding box" only. `Semantics` learns those
    disjunctions (`Semantics._disjunctive`, `Semantics._kinds`); such a noun (`kinds_`) now expects its values
    of that slot here too, when no other word of the phrase speaks of the slot ("the red box": red, and the
    crackers or pudding box; "the chips can": what "chips" means, as before, not also the master chef can),
    and a candidate holding one of them gets the lexicon's generic match token.
    """

    def __init__(self, semantics: Semantics | None = None, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.semantics = semantics
        self.kinds_: dict[str, tuple[str, np.ndarray]] = {}

    def fit(self, observations: Any, slot_vocabulary: dict[str, set[int]]) -> _DisjunctiveLexicon:
        super().fit(observations, slot_vocabulary)
        sem, self.semantics = self.semantics, None  # not kept: the model holds it already
        nouns = getattr(sem, "nouns_", frozenset())
        self.kinds_ = {}
        for w, meaning in sorted((sem.properties_ if sem is not None else {}).items()):
            # only a noun's kinds, values of one slot: a function word's rare "disjunction" of a small training
            # set ("all": red or white, from a few phrases) is noise, and two slots are a conjunction
            slots = {slot for slot, _ in meaning}
            if w not in self.meanings_ and w in nouns and len(meaning) > 1 and len(slots) == 1:
                self.kinds_[w] = (slots.pop(), np.array(sorted({v for _, v in meaning}), dtype=np.uint64))
        return self

    def expected(self, words: Any, space_values: Any = None) -> dict[str, np.ndarray]:
        words = list(words)
        out = super().expected(words, space_values)
        kinds = getattr(self, "kinds_", None)
        if kinds:
            for w in words:
                hit = kinds.get(w)
                if hit is None or hit[0] in out:
                    continue
                slot, values = hit
                keep = self.slot_values(slot, values.tolist(), space_values)
                if keep:
                    out[slot] = np.array(keep, dtype=np.uint64)
        return out


class _GroundingDomain:
    phrase_templates = ("type", "words", "pos", "rule", "child_types", "child_words", "child_groundings")
    summary_attributes = ("kind", "value", "rel")
    place_negative_rate = 0.1

    #: order among the described objects (``o:ex:<direction>:lex``) only in phrases with a superlative word
    #: (a JJS): without one, "the box" is not "the rightmost box", and an order learned from other phrases
    #: only tips which of several equal matches wins. Models fitted before features 8 lack the attribute and
    #: keep emitting the tokens on every phrase (their weights were learned so).
    ordered_only_by_superlatives = False

    def __init__(self, semantics: Semantics | None = None) -> None:
        self.semantics = semantics
        self.ordered_only_by_superlatives = True

    def lexicon_factory(self) -> Lexicon:
        """The DCG's lexicon (`DCG.fit`): `_DisjunctiveLexicon` over this domain's description semantics."""
        return _DisjunctiveLexicon(self.semantics)

    def space(self, context: WorldModel) -> SymbolSpace:
        return world_model_space(context)

    @staticmethod
    def release_space(space: SymbolSpace) -> None:
        """Drop what the SG built in a space on first use (context templates, per-word columns, distances):
        `DCG.fit` calls it when an example is done."""
        ex = space.extra
        for name in ("context_templates", "key_lists", "pair_distance", "place_membership"):
            ex.pop(name, None)
        ex["phrase_memo"] = {}

    @staticmethod
    def passes_through(phrase: Phrase) -> bool:
        """Relative-clause nodes ground to what their children ground to (`is_relative_wrapper`)."""
        return is_relative_wrapper(phrase)

    @staticmethod
    def _child_objects(space: SymbolSpace, children: list[tuple[Phrase, np.ndarray]]) -> list[tuple[str, np.ndarray]]:
        n = space.extra["n_objects"]
        out = []
        for c, idx in children:
            mask = np.zeros(n, dtype=bool)
            mask[idx[idx < n]] = True
            # a relative clause modifies its NP as a PP does (guide §2): the same tokens for its objects
            out.append(("PP" if c.type == "SBAR" else c.type, mask))
        return out

    def context_tokens(self, space: SymbolSpace, phrase: Phrase, children: list[tuple[Phrase, np.ndarray]],
                       lexical_ok: np.ndarray) -> np.ndarray:
        return self._context(space, phrase, children, lexical_ok, 0, 0)

    def dynamic_tokens(self, space: SymbolSpace, phrase: Phrase, children: list[tuple[Phrase, np.ndarray]],
                       lexical_ok: np.ndarray, sources: list[tuple[str, np.ndarray]], match_memo: dict | None,
                       tail: int) -> np.ndarray:
        """Inference's whole dynamic matrix in one: the engine's match blocks (`SymbolSpace.match_tokens` of
        `sources`), the context tokens, `tail` PAD columns; the columns of concatenating them."""
        lead = len(space.match_pairs) * len(sources)
        if tail < 1:
            out = self._context(space, phrase, children, lexical_ok, lead, tail)
            space.match_tokens(sources, memo=match_memo, out=out[:, :lead])
            return out
        # the object rows with every column, the others (constants, picks, places: match tokens and a few
        # membership columns) without the object columns (`SplitRows`)
        out = self._context(space, phrase, children, lexical_ok, lead, tail, split=True)
        if not isinstance(out, SplitRows):
            space.match_tokens(sources, memo=match_memo, out=out[:, :lead])
        elif lead:
            space.match_tokens(sources, memo=match_memo, out=(out.head[:, :lead], out.body[:, :lead]))
        return out

    def _context(self, space: SymbolSpace, phrase: Phrase, children: list[tuple[Phrase, np.ndarray]],
                 lexical_ok: np.ndarray, lead: int, tail: int, split: bool = False) -> np.ndarray | SplitRows:
        """The context tokens, in columns `lead` to the last but `tail` of a new matrix (zero elsewhere); with
        `split` (`tail` >= 1), that matrix as `SplitRows`: the object rows whole, the other rows' first `lead`
        columns, their context columns and the last one (their other columns are PAD)."""
        ex = space.extra
        n = ex["n_objects"]
        nc = ex["pick_rows"].start - n
        width = 1 + len(children)
        in_any, c_in, per_child, infos = _child_membership(space, children, n, nc)
        in_child = in_any[:, 0]
        lex_extremes, described = self._phrase_columns(space, phrase, lexical_ok)
        tok = _membership_tokens(tuple(t for t, _ in per_child))
        dyn = self._landmark_tokens(ex, per_child, [info[2] for _, info in infos])
        sem = getattr(self, "semantics", None)
        if sem is not None:
            dyn += described
            dyn += self._relation_tokens(space, sem, children, infos)
        some_child = any(info[2] for _, info in infos)  # = in_child.any(): some child expressed an object
        n_ext = lex_extremes.shape[1] * (2 if some_child else 1)
        static = ex["static"]
        s = static.shape[1]
        obj_width = s + width + n_ext + len(dyn)
        k = ex["pair"].shape[1]
        place_width = k + 2 * width
        # the same columns as stacking the object, pick and place blocks side by side, written in place on a
        # copy of the space's template (the object rows' static tokens and the places' pair tokens)
        template = _context_template(space, lead, max(obj_width, width, place_width), tail)
        # (split when the PAD entries it leaves out pay for its extra calls: not the smallest world models)
        if split and (len(space) - n) * (template.shape[1] - 1 - lead - max(width, place_width)) < _SPLIT_FROM:
            split = False
        if split:
            # the body's columns to a multiple of 8 (PAD: the lanes of `_virtual_row_sums` then read whole blocks)
            body_width = min(-(-(lead + max(width, place_width)) // 8) * 8, template.shape[1] - 1) - lead
            head = template[:n].copy()
            body = _body_template(space, lead, body_width).copy()
            full = SplitRows(head, body, template.shape[1])
            out = head[:, lead:head.shape[1] - tail]
            rest = body[:, lead:lead + body_width]  # rows from n on: constants, picks, places
            rows_from = n
        else:
            full = template.copy()
            out = full[:, lead:full.shape[1] - tail]
            rest = out
            rows_from = 0
        out[:n, s:s + width] = np.where(in_any, tok["object"], PAD)
        at = s + width
        if some_child:  # per direction: the extreme among the described objects, then among the children's
            out[:n, at:at + n_ext:2] = lex_extremes
            out[:n, at + 1:at + n_ext:2] = _extremes(space, in_child, _EXTREME_CHILD)
        else:
            out[:n, at:at + n_ext] = lex_extremes
        if dyn:
            out[:n, at + n_ext:obj_width] = np.array(dyn).T  # = np.stack(dyn, axis=1), one call
        picks, places = ex["pick_rows"], ex["place_rows"]
        rest[picks.start - rows_from:picks.stop - rows_from, :width] = np.where(in_any, tok["pick"], tok["pick_not"])
        if nc:
            rest[n - rows_from:n + nc - rows_from, :width] = np.where(c_in, tok["const"], PAD)
        # places: per membership column, the first argument's then the second's, by one gather
        pair = in_any.ravel()[_place_membership_index(ex, width)]
        rest[places.start - rows_from:places.stop - rows_from, k:place_width] = np.where(
            pair, tok["place"], tok["place_not"])
        return full

    def _phrase_columns(self, space: SymbolSpace, phrase: Phrase, lexical_ok: np.ndarray
                        ) -> tuple[np.ndarray, list[np.ndarray]]:
        """The object columns that depend on the phrase's words but not on its children: the extremes among the
        objects the words do not rule out, and the description semantics. Memoised in the space (one world
        model, one inference): every combination of child groundings of a phrase shares them."""
        ex = space.extra
        n, arrays = ex["n_objects"], ex["arrays"]
        words = [w for w, _ in phrase.words]
        lex_group = lexical_ok[:n]
        key = (tuple(words), lex_group.tobytes())
        hit = ex["phrase_memo"].get(key)
        if hit is None:
            if self.ordered_only_by_superlatives and not any(tag == "JJS" for _, tag in phrase.words):
                lex = np.zeros((n, _EXTREME_LEX.size), dtype=np.uint64)
            else:
                lex = _extremes(space, lex_group, _EXTREME_LEX)
            sem = getattr(self, "semantics", None)
            described = sem.describe(words, arrays) if sem is not None and words else []
            hit = ex["phrase_memo"][key] = (lex, described)
        return hit

    @staticmethod
    def _relation_tokens(space: SymbolSpace, sem: Semantics, children: list[tuple[Phrase, np.ndarray]],
                         infos: list[tuple[str, tuple]] | None = None) -> list[np.ndarray]:
        """For NP -> NP PP / NP SBAR: the inner NP's objects that stand in the PP's relation to its landmark
        objects (near: within the learned distance; on/in: over / inside the box) or region."""
        ex = space.extra
        n, arrays = ex["n_objects"], ex["arrays"]
        if infos is None:  # (phrase type, `_child_info`) per child
            infos = [(c.type, _child_info(space, idx)) for c, idx in children]
        # a child expresses a handful of symbols: plain Python until one matters
        if not any(info[4] for _, info in infos) or not any(t == "NP" and not info[4] and info[2]
                                                              for t, info in infos):
            return []  # no relation, or no NP's objects to relate
        np_mask = np.zeros(n, dtype=bool)
        constraints = []
        for ctype, (_, _, _, objects, rels, regions) in infos:
            if ctype == "NP" and not rels:
                np_mask[objects] = True
            elif rels:
                constraints.append((rels[0], np.array(objects, dtype=np.int64), regions))
        ok = np.ones(n, dtype=bool)
        unknown = np.zeros(n, dtype=bool)
        x, y, lo, hi = arrays["x"], arrays["y"], arrays["lo"], arrays["hi"]
        for rel, objs, regions in constraints:
            if regions:
                vals = arrays["region"]
                unknown |= vals == PAD
                ok &= member(vals, [token(r) for r in regions])  # (= np.isin: a region or two)
            elif objs.size == 0:
                ok[:] = False
            elif rel == "near":
                d = np.hypot(x[:, None] - x[None, objs], y[:, None] - y[None, objs])
                d[objs, np.arange(objs.size)] = np.inf
                unknown |= np.isnan(d).all(axis=1)
                ok &= (np.where(np.isnan(d), np.inf, d) <= sem.near_m_).any(axis=1)
            else:
                inside = ((x[:, None] >= lo[None, objs, 0] - 0.01) & (x[:, None] <= hi[None, objs, 0] + 0.01)
                          & (y[:, None] >= lo[None, objs, 1] - 0.01) & (y[:, None] <= hi[None, objs, 1] + 0.01))
                if rel == "on":
                    inside &= lo[:, 2][:, None] >= hi[None, objs, 2] - 0.03
                inside[objs, np.arange(objs.size)] = False
                unknown |= np.isnan(lo[:, 0]) | np.isnan(x)
                ok &= inside.any(axis=1)
        return [np.where(np_mask & ok, _tok("r:sel"),
                         np.where(np_mask & unknown, _tok("r:unknown"), np.where(np_mask, _tok("r:fail"), PAD)))]

    @staticmethod
    def _landmark_tokens(ex: dict, per_child: list[tuple[str, np.ndarray]], some: list[bool] | None = None
                         ) -> list[np.ndarray]:
        """For "the red object near the rightmost cube" (NP -> NP PP): among one child's objects, the one
        closest to another child's objects, and each one's distance bin to them."""
        xy = ex["xy"]
        n = xy.shape[0]
        out = []
        if some is None:  # per child: did it express an object?
            some = [bool(mask.any()) for _, mask in per_child]
        if sum(some) < 2:
            return out
        far = ex.get("pair_distance")
        if far is None:  # every object to every object, once per world model (NaN: unknown, as infinitely far)
            diff = xy[:, None, :] - xy[None, :, :]
            d = np.sqrt(np.add.reduce(diff * diff, axis=2))  # = np.linalg.norm(diff, axis=2), its own steps
            far = ex["pair_distance"] = np.where(np.isnan(d), np.inf, d)
        for i, (_, a_mask) in enumerate(per_child):
            for j, (tb, b_mask) in enumerate(per_child):
                if i == j or not some[i] or not some[j]:
                    continue
                dist = far[:, b_mask].min(axis=1)
                dist[~a_mask] = np.inf
                closest_tok, dist_toks = _landmark_token_rows(tb)
                closest = np.zeros(n, dtype=np.uint64)
                finite = np.isfinite(dist)
                if np.count_nonzero(finite) >= 2:
                    closest[int(np.argmin(dist))] = closest_tok
                out.append(closest)
                bins = _LANDMARK_BINS.searchsorted(dist, side="right")  # = np.digitize(dist, bins)
                out.append(np.where(a_mask & finite, dist_toks[np.minimum(bins, 3)], PAD))
        return out

    def training_weights(self, space: SymbolSpace, children: list[tuple[Phrase, np.ndarray]], y: np.ndarray,
                         rng: np.random.Generator) -> np.ndarray:
        """Keep every example except the easy place negatives (neither argument a child's object), of which a
        seeded `place_negative_rate` sample stands, importance-weighted, for the rest: places are quadratic in
        the objects and would otherwise dominate training time and memory without informing the model."""
        ex = space.extra
        w = np.ones(len(space))
        n = ex["n_objects"]
        in_child = np.zeros(n, dtype=bool)
        for _, mask in self._child_objects(space, children):
            in_child |= mask
        places = ex["places"]
        easy = ~y[places] & ~in_child[ex["a"][places]] & ~in_child[ex["b"][places]]
        keep = rng.random(places.size) < self.place_negative_rate
        w[places[easy]] = np.where(keep[easy], 1.0 / self.place_negative_rate, 0.0)
        return w


def _child_membership(space: SymbolSpace, children: list[tuple[Phrase, np.ndarray]], n: int, nc: int
                      ) -> tuple[np.ndarray, np.ndarray, list[tuple[str, np.ndarray]], list[tuple[str, tuple]]]:
    """Which objects (n) and constants (nc) each child expressed: column 0 in some child, then one column per
    child; with each child's (phrase type, object mask) and (type, `_child_info`)."""
    width = 1 + len(children)
    # column 0: in some child; then one column per child (its phrase type), for objects and for constants
    # (regions, relations, ...) a child expressed: "is on your left" (VP -> VBZ PP) passes its PP's region
    # and relation up as "is near the ball" passes its landmark and relation, whatever the kind
    in_any = np.empty((n, width), dtype=bool)
    c_in = np.empty((nc, width), dtype=bool)
    per_child = []
    infos = []
    for j, (c, idx) in enumerate(children, start=1):
        info = _child_info(space, idx)
        infos.append((c.type, info))
        mask, const = info[0], info[1]
        in_any[:, j] = mask
        c_in[:, j] = const
        # a relative clause modifies its NP as a PP does (guide §2): the same tokens for its objects
        per_child.append(("PP" if c.type == "SBAR" else c.type, mask))
    if width == 1:  # a leaf: in no child (np.any over no column)
        in_any[:, 0] = False
        c_in[:, 0] = False
    elif width == 2:  # one child: its columns, what np.any over one column gives (a copy, not a reduction)
        in_any[:, 0] = in_any[:, 1]
        c_in[:, 0] = c_in[:, 1]
    elif width == 3:  # two children: one OR
        np.logical_or(in_any[:, 1], in_any[:, 2], out=in_any[:, 0])
        np.logical_or(c_in[:, 1], c_in[:, 2], out=c_in[:, 0])
    else:
        np.any(in_any[:, 1:], axis=1, out=in_any[:, 0])
        np.any(c_in[:, 1:], axis=1, out=c_in[:, 0])
    return in_any, c_in, per_child, infos


def learn_semantics(examples: Sequence[tuple[Phrase, WorldModel, dict[str, list[str]]]]) -> Semantics:
    """Fit the description semantics (`Semantics`) on the gold object groundings of the NPs."""
    samples = []
    near: list[tuple[float, bool]] = []
    ordering: set[str] = set()
    nouns: set[str] = set()
    for phrases, wm, nodes in examples:
        index = {oid: i for i, oid in enumerate(wm.ids)}
        arrays = object_arrays(wm)
        n = len(index)

        def objects(address: str, nodes: dict[str, list[str]] = nodes, index: dict[str, int] = index,
                    n: int = n) -> np.ndarray:
            mask = np.zeros(n, dtype=bool)
            for s in nodes.get(address, []):
                if s.startswith("object:") and s[7:] in index:
                    mask[index[s[7:]]] = True
            return mask

        for p in phrases.walk():
            if p.type != "NP":
                continue
            gold = objects(p.address)
            words = [w for w, _ in p.words]
            ordering.update(w for w, t in p.words if t == "JJS")
            nouns.update(w for w, t in p.words if t in ("NN", "NNS"))
            if words and gold.any():
                samples.append((words, arrays, gold))
            if len(p.children) == 2 and p.children[0].type == "NP":
                land = nodes.get(p.children[1].address, [])
                if "relation:near" in land:
                    inner, marks = objects(p.children[0].address), objects(p.children[1].address)
                    if marks.any():
                        for i in np.flatnonzero(inner):
                            d = np.hypot(arrays["x"][i] - arrays["x"][marks], arrays["y"][i] - arrays["y"][marks])
                            d = d[np.flatnonzero(marks) != i]
                            if d.size:
                                near.append((float(np.nanmin(d)) if not np.isnan(d).all() else np.inf,
                                             bool(gold[i])))
    return Semantics().fit(samples, near, ordering, nouns)


@dataclass
class Grounding:
    """The SG result: root planning constraints, groundings per node, timings (seconds) and a message when
    nothing in the world model matched."""

    constraints: list[str]
    nodes: dict[str, list[str]]
    timings: dict[str, Any] = field(default_factory=dict)
    space_size: int = 0
    message: str | None = None


class SymbolGroundingModel:
    """Grounds an instruction in a world model: planning constraints at the root.

    Parameters
    ----------
    beam_width : beam of the DCG search.
    C : inverse regularisation strength of the log-linear factor (scikit-learn's `C`, passed through).
    random_state : seed of the solver and of the negative subsampling of place candidates.
    negative_budget : place candidates kept per phrase (see `DCG`), for large training sets.
    sg_world : what the training world models were (``complete``, ``adaptive`` or ``both``: `lpmtool train
        --sg-world`), recorded by `fit` as ``sg_world_``.
    """

    KIND = "sg"
    #: version of the SG's features, saved with the model and checked on load (and part of cached models' keys:
    #: `lpmtool.experiments.generalization`)
    FEATURES = 8

    def __init__(self, *, beam_width: int = 4, C: float = 1.0, random_state: int = 0,
                 negative_budget: int | None = None, sg_world: str | None = None) -> None:
        self.beam_width = beam_width
        self.C = C
        self.random_state = random_state
        self.negative_budget = negative_budget  # see `DCG`: per phrase, for large training sets
        self.sg_world = sg_world

    def fit(self, examples: Sequence[tuple[Phrase, WorldModel, dict[str, list[str]]]]) -> SymbolGroundingModel:
        """Train on `(phrases, world_model, task_nodes)` whose object ids are the world model's ids."""
        t0 = time.perf_counter()
        exs = [Example(p, wm, nodes) for p, wm, nodes in examples]
        self.semantics_ = learn_semantics(examples)
        self.dcg_ = DCG(_GroundingDomain(self.semantics_), beam_width=self.beam_width, C=self.C,
                        random_state=self.random_state,
                        negative_budget=getattr(self, "negative_budget", None)).fit(exs)
        self.features_version_ = self.FEATURES
        self.sg_world_ = self.sg_world
        self.training_time_s_ = time.perf_counter() - t0
        return self

    def ground(self, phrases: Phrase, world_model: WorldModel, *, beam_width: int | None = None) -> Grounding:
        if not hasattr(self, "dcg_"):
            raise RuntimeError("SymbolGroundingModel is not fitted; call fit() or load()")
        inf = self.dcg_.infer(_known_words(phrases, self.semantics_), world_model, beam_width=beam_width)
        constraints = [s for s in inf.root if s.startswith("constraint:")]
        message = None
        if not constraints:
            empty = [p.text for p in phrases.walk() if p.type == "NP"
                     and not any(s.startswith("object:") for s in inf.nodes[p.address])
                     and not any(s.startswith("region:") for s in inf.nodes[p.address])]
            what = f" {empty[-1]!r}" if empty else " the instruction"
            message = f"nothing in the world model matches{what}: no planning constraint"
        order = [p.address for p in phrases.bottom_up()]
        timings = {"total_s": inf.total_s, "per_phrase_s": [inf.per_phrase_s[a] for a in order],
                   "phrases": order}
        return Grounding(constraints=constraints, nodes=inf.nodes, timings=timings,
                         space_size=next(iter(inf.space_size.values())), message=message)

    def save(self, path: str | Path) -> Path:
        return model_io.save(path, self.KIND, self)

    @classmethod
    def load(cls, path: str | Path) -> SymbolGroundingModel:
        """The model saved in `path`; one trained with other features (`FEATURES`) is refused, not misread."""
        return model_io.load(path, cls.KIND, cls, cls.FEATURES, "symbol grounding model")



def _known_words(phrases: Phrase, semantics: Semantics) -> Phrase:
    """`phrases` as the factor reads them: each word the model learned no meaning for, outside the paper's
    lexicon, as the known word it borrows its meaning from (`lpmtool.language.known`, `Semantics.stem_of`)."""
    return read_as_known(phrases, semantics.properties_, semantics.superlatives_)
