"""The language–perception model (eq. 8): a DCG over the 124 perceptual symbols Γ^P, with no world model.

Its root-level groundings are the perception configuration: which elements run, on which objects. It learns
from the Γ^P annotations (``Instruction.perceptual``) and never looks at a scene.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from lpmtool.dcg import DCG, Example, Inference, SymbolSpace
from lpmtool.dcg import io as model_io
from lpmtool.dcg.hashing import PAD, mix, token
from lpmtool.dcg.lexicon import ExplainingLexicon
from lpmtool.language import Phrase, is_relative_wrapper
from lpmtool.language.known import read_as_known
from lpmtool.symbols import perceptual_space

_ATTRS = ("name", "family", "element", "condition", "element_family", "condition_family", "element_value",
          "condition_value")

#: attributes that become features: the parts a symbol is made of, not its whole name (and not element/condition,
#: which are family+value again): "green" × condition_value=green generalises to gd:*|cd:green never seen.
_TOKEN_ATTRS: tuple[str, ...] = ()  # the family is a leaf-only token (`_Structure.value_tokens`)


@lru_cache(maxsize=2)
def perceptual_symbol_space(space: str = "full") -> SymbolSpace:
    """Γ^P of a perceptual space (``full``, 160 symbols, or ``paper``, 124) as a DCG symbol space (the same for
    every phrase).

    No generic match pairs: the LPM's child-grounding tokens are the structured ones of `_Structure`.
    """
    cols: dict[str, list[str | None]] = {a: [] for a in _ATTRS}
    for s in perceptual_space(space):
        c = s.condition
        cols["name"].append(s.name)
        cols["family"].append(s.family)
        cols["element"].append(s.element.name)
        cols["condition"].append(c.name if c else None)
        cols["element_family"].append(s.element.family)
        cols["condition_family"].append(c.family if c else None)
        cols["element_value"].append(s.element.value)
        cols["condition_value"].append(c.value if c else None)
    return SymbolSpace(names=[s.name for s in perceptual_space(space)], attributes=cols,
                       token_attributes=_TOKEN_ATTRS, value_slots=("element_value", "condition_value"))


#: how many times the explanation tokens are emitted. The factor sums a row's duplicate features, so this is a
#: feature value: under one L2 penalty the weight of a rule that holds for every family and word ("a symbol that
#: explains all the words, not dominated by another, is expressed") is shrunk 9x less than that of a coincidence
#: of one word and one symbol, which is what lets the rule win from 20 training instructions (20 % accuracy
#: 0.59 with 1 copy, 0.66 with 2, 3 or 5, `benchmarks/lpm_accuracy.py`; docs/MODELS.md).
_EXPLANATION_WEIGHT = 3


def _dominated(covers: np.ndarray, complete: np.ndarray) -> np.ndarray:
    """Candidates whose cover (a bit set of meanings or words) is a strict subset of a complete candidate's."""
    dominated = np.zeros(len(covers), dtype=bool)
    for m in np.unique(covers[complete]).tolist():
        dominated |= ((covers & m) == covers) & (covers != m)
    return dominated


class _Structure:
    """How the symbols of Γ^P are built from one another, derived from the space itself (no word or symbol
    table): each symbol's element and condition as independent symbols, which element families can condition
    others, and which are "poses" (the element of a joint symbol whose family never conditions anything).

    From the groundings a child expressed it derives, per candidate, whether the candidate *is* one of them
    (copied upwards), whether its condition is the condition of the child's (head) referent, and the state of the
    guide's reductions over the union of the children (a pose on my condition, another pose on the same
    condition, my element's family running on every object)."""

    def __init__(self, space: SymbolSpace) -> None:
        a = space.attributes
        n = len(space)
        index = space.index
        self.n = n
        self.elem = np.array([index.get(e, -1) for e in a["element"]])
        self.cond = np.array([index.get(c, -1) if c else -1 for c in a["condition"]])
        self.joint = self.cond >= 0
        cond_fams = {f for f in a["condition_family"] if f}
        joint_elem_fams = {f for f, c in zip(a["element_family"], a["condition"], strict=True) if c}
        pose_fams = joint_elem_fams - cond_fams
        self.pose = np.array([f in pose_fams for f in a["element_family"]])
        self.identifying = np.array([f in cond_fams for f in a["element_family"]]) & ~self.joint
        #: the condition a symbol puts on its objects: its condition, or itself for an identifying element
        self.target = np.where(self.joint, self.cond, np.where(self.identifying, np.arange(n), -1))
        self.target_list = self.target.tolist()
        self._head_lexicon: Any = None
        self._head_memo: dict = {}
        fams = sorted(set(a["element_family"]))
        fam_id = {f: i for i, f in enumerate(fams)}
        self.efam = np.array([fam_id[f] for f in a["element_family"]])
        self.cfam = np.array([fam_id[f] if f else -1 for f in a["condition_family"]])
        self.n_fams = len(fams)
        key = [e if p else f for e, f, p in zip(a["element"], a["family"], self.pose, strict=True)]
        self.key_tok = np.array([token(k) for k in key], dtype=np.uint64)
        self.value_family = {}
        for v, f in zip(space.values["element_value"].tolist(), self.efam.tolist(), strict=True):
            self.value_family.setdefault(int(v), f)
        vals = np.stack([np.where(space.values[a] == PAD, PAD, mix(token("attr:" + a), space.values[a]))
                         for a in ("element_value", "condition_value")], axis=1)
        fam = np.array([mix(token("attr:family"), token(f)) for f in a["family"]], dtype=np.uint64)
        self.values_leaf = np.concatenate([fam[:, None], vals], axis=1)
        self.values_inner = np.zeros_like(self.values_leaf)
        self.new_tok = np.uint64(token("lpm:new"))
        self.parts_tok = np.uint64(token("lpm:parts"))
        self.cover_tok = np.uint64(token("lpm:cover"))
        self.explain_tok = np.uint64(token("lpm:explains"))
        self.word_explain_tok = np.uint64(token("lpm:explains_words"))
        self.unused_tok = np.uint64(token("lpm:unused"))
        self.copy_tok = np.uint64(token("lpm:copy"))
        self._memo: dict = {}
        self._label_bases: dict = {}
        self.posehead_tok = np.uint64(token("lpm:pose_on_head"))
        self.posecond_tok = np.uint64(token("lpm:pose_on_child"))
        self.elem_value = np.asarray(space.values["element_value"], dtype=np.uint64)
        self.free_pose = self.pose & ~self.joint  # pd:3dof, pd:6dof (and any pose family's unconditioned symbols)
        self.free_tok = np.uint64(token("lpm:pose_on_nothing"))

    def head_of_words(self, lexicon: Any, lookup: Any, words: list[str]) -> np.ndarray | None:
        """`meant_head` of what `words` mean (`lookup`, the lexicon's), or None when no word means anything.
        Memoised per lexicon and words (a function of the two; a referent's words recur across the
        combinations, phrases and instructions)."""
        if self._head_lexicon is not lexicon:  # (held, so no other lexicon can take its id)
            self._head_lexicon, self._head_memo = lexicon, {}
        memo = self._head_memo
        key = tuple(words)
        if key in memo:
            return memo[key]
        if len(memo) > 4096:
            memo.clear()
        parts = [m for m in map(lookup, words) if m is not None]
        hit = memo[key] = self.meant_head(np.unique(np.concatenate(parts))) if parts else None
        if hit is not None:
            hit.flags.writeable = False
        return hit

    def meant_head(self, meant: np.ndarray) -> np.ndarray:
        """The identifying symbols (`cd:green`, `gd:sphere`, `ld:cup`: the ones that condition others) whose
        value the words of a referent mean: its head, read from its words (`_PerceptualDomain.context_tokens`)."""
        return np.flatnonzero(self.identifying & np.isin(self.elem_value, meant)).astype(np.int64)

    def lexical_tokens(self, space: SymbolSpace, words, lexicon, spelled: np.ndarray) -> np.ndarray:
        """(n, 3 + 2 * `_EXPLANATION_WEIGHT`) tokens of a candidate against what the phrase's own words mean (learned lexicon, or spelled):
        which of its parts (element, condition) some word means, per family, the families of the meanings
        it leaves unused ("the leftmost white cup": pd:3dof|cd:white leaves the geometry unused), the same
        family-agnostic, and how it explains the meanings and the words (`_explanation`, `_word_explanation`)."""
        lookup = getattr(lexicon, "meaning", lexicon.meanings_.get)
        parts = [m for m in map(lookup, words) if m is not None]
        meant = np.unique(np.concatenate(parts)) if parts else np.zeros(0, dtype=np.uint64)
        ev, cv = space.values["element_value"], space.values["condition_value"]
        e_meant = np.isin(ev, meant) | (spelled[:, 0] != PAD)
        c_meant = (np.isin(cv, meant) | (spelled[:, 1] != PAD)) & (cv != PAD)
        # the meanings of the words as families (a value -> the element family it belongs to)
        spelled_vals = np.unique(np.concatenate([ev[spelled[:, 0] != PAD], cv[spelled[:, 1] != PAD]]))
        allm = np.union1d(meant, spelled_vals)
        fam_of = self.value_family
        mfams = np.array([fam_of.get(int(v), -1) for v in allm.tolist()], dtype=np.int64)
        known = mfams >= 0
        allm, mfams = allm[known], mfams[known]
        unused = np.zeros(self.n, dtype=np.int64)
        for v, f in zip(allm.tolist(), mfams.tolist(), strict=True):
            miss = (ev != np.uint64(v)) & (cv != np.uint64(v))
            unused |= np.where(miss, 1 << int(f), 0)
        code = self.efam * 4 + e_meant * 2 + (self.cfam + 1) * 64 + c_meant
        out = np.zeros((self.n, 3 + 2 * _EXPLANATION_WEIGHT), dtype=np.uint64)
        some = e_meant | c_meant  # the others are no evidence either way (and stay inert in training)
        out[some, 0] = mix(self.parts_tok, code[some].astype(np.uint64))
        out[some, 1] = mix(mix(self.unused_tok, code[some].astype(np.uint64)), unused[some].astype(np.uint64))
        # family-agnostic: which parts are meant, whether it is joint, which meanings it leaves unused
        shape = e_meant * 2 + c_meant + 4 * self.joint + 8 * self.pose
        out[some, 2] = mix(mix(self.cover_tok, shape[some].astype(np.uint64)), unused[some].astype(np.uint64))
        by_value = mix(self.explain_tok, self._explanation(ev, cv, allm).astype(np.uint64))
        by_word, explains_some = self._word_explanation(space, words, lookup, ev, cv)
        by_word = mix(self.word_explain_tok, by_word.astype(np.uint64))
        r = _EXPLANATION_WEIGHT
        out[some, 3:3 + r] = by_value[some, None]
        out[explains_some, 3 + r:] = by_word[explains_some, None]
        return out

    def _explanation(self, ev: np.ndarray, cv: np.ndarray, meanings: np.ndarray) -> np.ndarray:
        """Per candidate, how it explains the phrase's meanings, family- and shape-agnostic (a 3-bit code):
        every part of it is meant (4), some meaning is left to other symbols (2), and it is *dominated*: another
        candidate whose every part is meant explains a strict superset of its meanings (1).

        This is the guide's minimality in a form that generalises from a handful of phrases: "the green cube"
        makes `cd:green` dominated by `gd:cuboid|cd:green`; in "the biggest ball" neither `bd:non_oriented` nor
        `gd:sphere` is dominated (no symbol joins them), so both are needed; and a label or colour never seen in
        a joint symbol still yields the joint symbol that explains every word ("the orange pudding box")."""
        n_meanings = min(len(meanings), 62)
        mask = np.zeros(self.n, dtype=np.int64)
        for i, v in enumerate(meanings[:n_meanings].tolist()):
            mask |= np.where((ev == np.uint64(v)) | (cv == np.uint64(v)), 1 << i, 0)
        e_has = (mask != 0) & np.isin(ev, meanings)
        complete = e_has & (~self.joint | np.isin(cv, meanings))
        dominated = _dominated(mask, complete)
        partial = mask != (1 << n_meanings) - 1
        return 4 * complete.astype(np.int64) + 2 * partial.astype(np.int64) + dominated.astype(np.int64)

    def _word_explanation(self, space: SymbolSpace, words, lookup, ev: np.ndarray, cv: np.ndarray
                          ) -> tuple[np.ndarray, np.ndarray]:
        """The same accounting over words instead of values (a 5-bit code per candidate, and which candidates
        explain some word): every part of it is meant (16), how many meaningful words it leaves unexplained
        (0, 1, 2+: × 4), it is dominated (2: a candidate whose every part is meant explains a strict superset
        of its words), and it explains some word by spelling only (1).

        A word is explained by a candidate when one of the values it means (learned lexicon) or spells is one
        of the candidate's parts. Words tell apart what values cannot when a word is ambiguous or new: in "the
        orange pudding box" with "box" learned as `crackers_box` and "pudding" never seen, `ld:pudding_box|cd:orange`
        explains every word ("pudding" and "box" spell `pudding_box`), `ld:crackers_box|cd:orange` leaves
        "pudding" unexplained; "the chips can" against `ld:master_chef_can` likewise."""
        n = self.n
        by_lexicon = np.zeros(n, dtype=np.int64)
        by_spelling = np.zeros(n, dtype=np.int64)
        meaningful = 0
        values = []
        for i, w in enumerate(list(dict.fromkeys(words))[:62]):
            m = lookup(w)
            hit_l = np.zeros(n, dtype=bool)
            if m is not None and len(m):
                hit_l = np.isin(ev, m) | (np.isin(cv, m) & (cv != PAD))
                values.append(np.asarray(m, dtype=np.uint64))
            spelled = space.spelled([w])
            hit_s = (spelled != PAD).any(axis=1)
            if hit_s.any():
                values.append(np.concatenate([ev[spelled[:, 0] != PAD], cv[spelled[:, 1] != PAD]]))
            if hit_l.any() or hit_s.any():
                meaningful |= 1 << i
            by_lexicon |= np.where(hit_l, 1 << i, 0)
            by_spelling |= np.where(hit_s & ~hit_l, 1 << i, 0)
        meant = np.unique(np.concatenate(values)) if values else np.zeros(0, dtype=np.uint64)
        complete = np.isin(ev, meant) & (~self.joint | (np.isin(cv, meant) & (cv != PAD)))
        explained = by_lexicon | by_spelling
        dominated = _dominated(explained, complete)
        left = meaningful & ~explained
        unexplained = np.array([int(x).bit_count() for x in left.tolist()], dtype=np.int64)
        code = 16 * complete.astype(np.int64) + 4 * np.minimum(unexplained, 2) + 2 * dominated.astype(np.int64)
        return code, explained != 0

    def value_tokens(self, leaf: bool) -> np.ndarray:
        """Family, element value and condition value as tokens (word × value features), at the leaves only.
        Above them a symbol is either a copy of a child's or new (``pick`` -> pd:6dof, ``on`` -> bd), and
        `tokens` says which; word × value features there would only learn coincidences ("put" ×
        crackers_box)."""
        return self.values_leaf if leaf else self.values_inner

    def targets(self, idx: np.ndarray) -> np.ndarray:
        m = np.zeros(self.n, dtype=bool)
        t = self.target[idx]
        m[t[t >= 0]] = True
        return m

    def tokens(self, children: list[tuple[str, np.ndarray, np.ndarray]], tail: int = 0,
               free_pose: bool = True) -> np.ndarray:
        """(n, 3 * len(children) + 1 + tail) tokens, the last `tail` columns PAD; children as (label, expressed
        indices, head referent's indices); `free_pose`: the features-8 token of an unconditioned pose under a
        child whose referent nothing identifies. Memoised: the same child groundings recur across phrases,
        instructions and beam entries."""
        key = (tail, free_pose, *((label, idx.tobytes(), head.tobytes()) for label, idx, head in children))
        hit = self._memo.get(key)
        if hit is None:
            if len(self._memo) > 1000:
                self._memo.clear()
            hit = self._memo[key] = self._tokens(children, tail, free_pose)
            hit.flags.writeable = False
        return hit

    def _bases(self, label: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        b = self._label_bases.get(label)
        if b is None:
            lab = np.uint64(token(label))
            b = self._label_bases[label] = tuple(mix(mix(t, lab), self.key_tok) for t in (
                self.copy_tok, self.posehead_tok, self.posecond_tok))
        return b

    def _tokens(self, children: list[tuple[str, np.ndarray, np.ndarray]], tail: int = 0,
                free_pose: bool = True) -> np.ndarray:
        n = self.n
        out = np.zeros((n, 3 * len(children) + 1 + tail), dtype=np.uint64)
        if not children:
            return out
        union = np.unique(np.concatenate([c[1] for c in children]).astype(np.int64))
        new = np.ones(n, dtype=bool)
        new[union] = False
        out[new, 3 * len(children)] = mix(self.new_tok, self.key_tok[new])  # a symbol no child expressed
        pose_u = np.zeros(n, dtype=bool)  # targets of the poses in the union
        pu = union[self.pose[union] & (self.cond[union] >= 0)]
        pose_u[self.cond[pu]] = True
        pose_count = np.bincount(self.cond[pu], minlength=n) if pu.size else np.zeros(n, dtype=np.int64)
        fam_everywhere = np.zeros(self.n_fams + 1, dtype=bool)
        fam_everywhere[self.efam[union[~self.joint[union]]]] = True
        cf = self.cfam[union]
        fam_everywhere[cf[cf >= 0]] = True
        tgt = self.target
        has_t = tgt >= 0
        safe_t = np.where(has_t, tgt, 0)
        # reduction state of each candidate over the union (bit flags)
        own_pose = has_t & pose_u[safe_t] & ~self.pose  # a pose runs on my condition (or on me)
        other_pose = self.pose & self.joint & (pose_count[safe_t] >= 1)
        everywhere = fam_everywhere[self.efam] & self.joint & ~self.pose
        flags_u = own_pose.astype(np.int64) + 2 * other_pose.astype(np.int64) + 4 * everywhere.astype(np.int64)
        for j, (label, idx, head) in enumerate(children):
            copy_b, head_b, cond_b = self._bases(label)
            ctarget = self.targets(idx)
            htarget = self.targets(head)
            self_cond = self.identifying & ctarget
            head_cond = has_t & htarget[safe_t]
            if idx.size:
                flags = flags_u[idx] + 8 * self_cond[idx] + 16 * head_cond[idx]
                out[idx, 3 * j] = mix(copy_b[idx], flags.astype(np.uint64))
            ph = self.pose & head_cond
            out[ph, 3 * j + 1] = head_b[ph]
            if free_pose and not htarget.any():
                # a pose on no condition, under a child whose referent nothing identifies ("pick up all the
                # objects", "near the biggest object": the guide's pd:6dof / pd:3dof alone; features 8). Its
                # column is free: a pose without a condition puts no target on its objects.
                out[self.free_pose, 3 * j + 1] = mix(head_b[self.free_pose], self.free_tok)
            pc = self.pose & has_t & ctarget[safe_t]
            out[pc, 3 * j + 2] = cond_b[pc]
        return out


def _described_words(phrase: Phrase) -> list[str]:
    """The words that describe a phrase's referent: its own and those of its head chain, down through the
    first child of its own type (NP -> NP PP, NP -> DT NP) and from a PP into its NP, so not the words of a
    modifier ("all the balls on your left": all, the, balls)."""
    words, node = [], phrase
    while node is not None:
        words += [w for w, _ in node.words]
        nxt = next((c for c in node.children if c.type == node.type), None)
        if nxt is None and node.type == "PP":
            nxt = next((c for c in node.children if c.type == "NP"), None)
        node = nxt
    return words


@lru_cache(maxsize=2)
def _structure(space: str = "full") -> _Structure:
    return _Structure(perceptual_symbol_space(space))


class _PerceptualDomain:
    phrase_templates = ("type", "words", "pos", "rule", "rule_lex", "child_function_words",
                        "child_function_words_s")
    summary_attributes = ()
    context_grandchildren = True
    #: the LPM's own lexical tokens (`_Structure.lexical_tokens`) replace the engine's generic ones
    engine_lexical = False
    lexicon_factory = ExplainingLexicon
    static_cacheable = True
    #: `context_tokens` appends `tail` PAD columns itself (a memoised block: inference concatenates nothing)
    context_tail = True
    #: a head that expressed nothing a pose could go on is read from the referent's words (features 7)
    head_from_words = True
    #: an unconditioned pose under a child whose referent nothing identifies has a token of its own (features
    #: 8: "pick up all the objects" -> pd:6dof)
    free_pose_tokens = True

    def __init__(self, symbols: str = "full") -> None:
        self.symbols = symbols  # the perceptual space: "full" or "paper"

    def space(self, context: Any) -> SymbolSpace:
        return perceptual_symbol_space(self.symbols)

    @staticmethod
    def passes_through(phrase: Phrase) -> bool:
        """Relative-clause nodes need what their children need (guide §4: the union, already reduced)."""
        return is_relative_wrapper(phrase)

    def static_tokens(self, space, words, lexicon, expected, spelled, phrase=None) -> np.ndarray:
        st = _structure(self.symbols)
        self.lexicon_ = lexicon  # what `context_tokens` reads the referents' words with (the DCG's own lexicon)
        leaf = phrase is None or not phrase.children
        return st.value_tokens(leaf), st.lexical_tokens(space, words, lexicon, spelled)

    def context_tokens(self, space, phrase, children, lexical_ok, grandchildren=(), tail: int = 0
                       ) -> np.ndarray | None:
        """The child-structure tokens (`_Structure.tokens`), and `tail` PAD columns after them (`DCG.infer`'s
        "asked" placeholder: ``context_tail``)."""
        grand = list(grandchildren)
        rows = []
        st = _structure(self.symbols)
        lexicon = getattr(self, "lexicon_", None)
        lookup = None if lexicon is None else getattr(lexicon, "meaning", lexicon.meanings_.get)
        at = 0
        for c, idx in children:
            head = idx
            # the head referent of a phrase built on a phrase of its own type (NP -> NP PP, NP -> DT NP)
            mine = grand[at:at + len(c.children)]
            at += len(c.children)
            for g, (_, gidx) in zip(c.children, mine, strict=False):
                if g.type == c.type:
                    head = gidx
                    break
            # A head that expressed nothing a pose could go on: the referent's description is further down than
            # the engine shows ("all the balls on your left": VP > NP(all) > NP(NP PP) > NP(the balls), whose
            # head NP(NP PP) holds only rd:left). Its head is then what the words describing it mean.
            # (a child expresses a handful of symbols: their targets tested in plain Python)
            if (self.head_from_words and lookup is not None
                    and all(st.target_list[i] < 0 for i in head.tolist())):
                words_head = st.head_of_words(lexicon, lookup, _described_words(c))
                if words_head is not None:
                    head = words_head
            # a relative clause modifies its NP as a PP does (guide §2): its symbols are copied up the same way
            ctype = "PP" if c.type == "SBAR" else c.type
            rows.append((ctype, np.asarray(idx, dtype=np.int64), np.asarray(head, dtype=np.int64)))
        return st.tokens(rows, tail, self.free_pose_tokens)


class LanguagePerceptionModel:
    """Infers the root-level perceptual symbols of an instruction.

    Parameters
    ----------
    beam_width : beam of the DCG search (h2sl's default 4).
    C : inverse regularisation strength of the log-linear factor (scikit-learn's `C`, passed through).
    random_state : seed of the solver.
    space : the perceptual space it infers in: ``full`` (160 symbols, with the object kinds) or ``paper`` (124).

    Examples
    --------
    >>> lpm = LanguagePerceptionModel().fit(corpus.instructions)      # doctest: +SKIP
    >>> lpm.predict(parse_phrases("pick up the blue cube"))           # doctest: +SKIP
    ['cd:blue', 'gd:cuboid|cd:blue']
    """

    KIND = "lpm"
    #: version of the LPM's features: a model file trained with other features is refused, not misread
    FEATURES = 8

    def __init__(self, *, beam_width: int = 4, C: float = 30.0, random_state: int = 0, space: str = "full") -> None:
        self.space = space
        self.beam_width = beam_width
        self.C = C
        self.random_state = random_state

    def fit(self, instructions: Sequence[Any]) -> LanguagePerceptionModel:
        """Train on corpus instructions (their ``.phrases`` and ``.perceptual`` node maps)."""
        t0 = time.perf_counter()
        examples = [Example(i.phrases, None, i.perceptual) for i in instructions]
        self.dcg_ = DCG(_PerceptualDomain(self.space), beam_width=self.beam_width, C=self.C,
                        random_state=self.random_state).fit(examples)
        self.features_version_ = self.FEATURES
        self.training_time_s_ = time.perf_counter() - t0
        return self

    def _check(self) -> DCG:
        if not hasattr(self, "dcg_"):
            raise RuntimeError("LanguagePerceptionModel is not fitted; call fit() or load()")
        return self.dcg_

    def infer(self, phrases: Phrase, *, beam_width: int | None = None) -> Inference:
        """Groundings of every phrase node, with timing and search-space size per phrase."""
        dcg = self._check()
        # a word of the extended grammar never trained on reads as the known word of its stem ("cans" -> "can"):
        # known are the words the lexicon learned values or tokens for
        known = dcg.lexicon_.meanings_.keys() | dcg.token_lexicon_.asks_.keys()
        return dcg.infer(read_as_known(phrases, known), None, beam_width=beam_width)

    def predict(self, phrases: Phrase) -> list[str]:
        """The root-level perceptual symbol names (the configuration of the perception pipeline)."""
        return self.infer(phrases).root

    def save(self, path: str | Path) -> Path:
        return model_io.save(path, self.KIND, self)

    @classmethod
    def load(cls, path: str | Path) -> LanguagePerceptionModel:
        """The model saved in `path`; one trained with other features (`FEATURES`) is refused, not misread."""
        return model_io.load(path, cls.KIND, cls, cls.FEATURES, "language-perception model")
