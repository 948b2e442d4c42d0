"""The generic Distributed Correspondence Graph: training and inference over phrase trees.

A `Domain` (the LPM or the SG model) supplies the symbol space of an instruction in its context (no context for
the LPM, the world model for the SG) and, optionally, extra candidate tokens computed from the context. The
engine does everything else: phrase features, match and lexical tokens, the log-linear factor, the beam.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from lpmtool.dcg.domain import Domain, InferenceMemo, hook_of
from lpmtool.dcg.factor import LogLinearFactor, SplitRows
from lpmtool.dcg.features import phrase_tokens
from lpmtool.dcg.hashing import PAD, token
from lpmtool.dcg.lexicon import TokenLexicon
from lpmtool.dcg.search import Solution, child_combinations, k_best_assignments_batch
from lpmtool.dcg.space import SymbolSpace
from lpmtool.language import Phrase


@dataclass
class Inference:
    """The result of inference: per-node groundings, the root's, and where the time went."""

    nodes: dict[str, list[str]]
    root: list[str]
    score: float
    per_phrase_s: dict[str, float] = field(default_factory=dict)
    space_size: dict[str, int] = field(default_factory=dict)
    total_s: float = 0.0


@dataclass
class Example:
    """One annotated instruction: its phrase tree, its context and the gold groundings per node address."""

    phrases: Phrase
    context: Any
    nodes: Mapping[str, Sequence[str]]


class DCG:
    """The engine. Parameters are stored as given (scikit-learn style); learned state ends in ``_``."""

    def __init__(self, domain: Domain, *, beam_width: int = 4, C: float = 1.0, random_state: int = 0,
                 max_iter: int = 100, inert_negative_rate: float = 0.25,
                 negative_budget: int | None = None) -> None:
        if beam_width < 1:
            raise ValueError("beam_width must be at least 1")
        #: at most this many negative (phrase, candidate) rows per phrase of an example, drawn uniformly and
        #: importance-weighted (the loss keeps its expectation); None keeps them all. Large training sets
        #: (the production models' thousand instructions) need it to stay in memory.
        self.negative_budget = negative_budget
        self.domain = domain
        self.beam_width = beam_width
        self.C = C
        self.random_state = random_state
        self.max_iter = max_iter
        self.inert_negative_rate = inert_negative_rate

    # ---- features -------------------------------------------------------------------------------------------
    def _summaries(self, space: SymbolSpace, child: Phrase, idx: np.ndarray) -> list[str]:
        """The summary strings of a child's groundings (memoised for the inference by the child's type and
        groundings: a phrase's combinations, and the phrases above, share children)."""
        key = ("summaries", child.type, idx.tobytes())
        hit = space.memo.get(key)
        if hit is None:
            hit = space.memo[key] = self._summaries_of(space, child, idx)
        return hit

    def _summaries_of(self, space: SymbolSpace, child: Phrase, idx: np.ndarray) -> list[str]:
        out = set()
        for attr in self.domain.summary_attributes:
            column = space.attributes[attr]
            out.update(f"{child.type}:{attr}={column[i]}" for i in idx.tolist() if column[i] is not None)
        return sorted(out)

    def _rows(self, space: SymbolSpace, phrase: Phrase, static: np.ndarray, lexical_ok: np.ndarray,
              child_idx: list[np.ndarray], grand_idx: list[tuple[str, np.ndarray]] | None = None,
              ptok_cache: dict | None = None) -> tuple[tuple[np.ndarray, np.ndarray], np.ndarray]:
        """Phrase tokens and the candidate token matrix for one combination of child groundings (and, if the
        domain asks for it, the groundings of the children's children, labelled by path such as ``NP>PP``)."""
        ptoks, dynamic = self._combination(space, phrase, lexical_ok, child_idx, grand_idx, ptok_cache)
        return ptoks, np.concatenate([static, *dynamic], axis=1)  # static first: it pairs with the lexical tokens

    def _combination(self, space: SymbolSpace, phrase: Phrase, lexical_ok: np.ndarray, child_idx: list[np.ndarray],
                     grand_idx: list[tuple[str, np.ndarray]] | None, ptok_cache: dict | None = None,
                     match_memo: dict | None = None, tail: int = 0, phrase_key: tuple | None = None
                     ) -> tuple[tuple[np.ndarray, np.ndarray], list[np.ndarray]]:
        """`_rows` without the static columns: the phrase tokens and the blocks of match and context tokens
        (not yet concatenated: inference appends one more column, and copies once). With `tail` > 0 and a
        domain that builds the whole matrix (`dynamic_tokens(space, phrase, children, lexical_ok, sources,
        match_memo, tail)`), one block: the match and context tokens and `tail` PAD columns; so too with a space
        without match pairs and a domain whose `context_tokens` takes `tail` (``context_tail``). `phrase_key`: the
        phrase's `_phrase_key`, if the caller has it."""
        children = list(zip(phrase.children, child_idx, strict=True))
        if self.domain.summary_attributes:
            summaries = [(c.type, self._summaries(space, c, i)) for c, i in children]
        else:  # (nothing summarised: every child's summary is empty)
            summaries = [(c.type, []) for c in phrase.children]
        if ptok_cache is None:
            ptoks = phrase_tokens(self.domain.phrase_templates, phrase, summaries)
        else:  # the same phrase (its words, type and children's) under children with the same summaries:
            # the templates read nothing else, so the memo lives for the process (`_phrase_key`)
            key = (phrase_key or _phrase_key(phrase), tuple((t, tuple(x)) for t, x in summaries))
            ptoks = ptok_cache.get(key)
            if ptoks is None:
                if len(ptok_cache) > 8192:
                    ptok_cache.clear()
                ptoks = ptok_cache[key] = phrase_tokens(self.domain.phrase_templates, phrase, summaries)
        if tail and not space.match_pairs and hook_of(self.domain, "context_tail"):
            # (no match columns, the LPM's space: the domain's context tokens and `tail` PAD columns, one block)
            return ptoks, [self.domain.context_tokens(space, phrase, children, lexical_ok,
                                                      grandchildren=grand_idx or [], tail=tail)]
        sources = [(c.type, i) for c, i in children]
        if hook_of(self.domain, "grandchild_matches") and grand_idx:
            sources += grand_idx
        if tail:  # `_fused_dynamic`: the domain writes the match blocks, its context tokens and `tail` PAD
            # columns into one matrix (the columns of concatenating them, without copying zeroed blocks)
            return ptoks, [self.domain.dynamic_tokens(space, phrase, children, lexical_ok, sources, match_memo, tail)]
        # (a space without match pairs, the LPM's, has no match columns: nothing to build or concatenate)
        parts = [space.match_tokens(sources, memo=match_memo)] if space.match_pairs else []
        if hook_of(self.domain, "context_grandchildren"):
            extra = self.domain.context_tokens(space, phrase, children, lexical_ok, grandchildren=grand_idx or [])
        else:
            extra = self.domain.context_tokens(space, phrase, children, lexical_ok)
        if extra is not None:
            parts.append(extra)
        return ptoks, parts

    def _fused_dynamic(self) -> bool:
        """Does the domain build inference's whole dynamic token matrix itself (`dynamic_tokens`)?"""
        return (hook_of(self.domain, "dynamic_tokens") is not None
                and not hook_of(self.domain, "context_grandchildren"))

    def _uses_grandchildren(self) -> bool:
        return bool(hook_of(self.domain, "grandchild_matches")
                    or hook_of(self.domain, "context_grandchildren"))

    def _inert_weights(self, inert: np.ndarray, y: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Importance-sample the inert negatives: unexpressed candidates with no match, context or lexical-match
        token, nothing but their attributes and mismatches (most of Γ^P at any phrase). A seeded
        `inert_negative_rate` sample of them, weighted by its inverse, stands for all; training time drops by
        about that factor with the same expected loss."""
        rate = self.inert_negative_rate
        w = np.ones(len(y))
        if rate >= 1.0:
            return w
        inert = inert & ~y
        keep = rng.random(len(y)) < rate
        w[inert] = np.where(keep[inert], 1.0 / rate, 0.0)
        return w

    def _asked(self, ctoks: np.ndarray, words: Sequence[str]) -> np.ndarray:
        """Append the "carries every token the words ask for" column (see `TokenLexicon`)."""
        asked = self.token_lexicon_.expected(words, self.memo.expected)
        return np.concatenate([ctoks, _asked_column(_asked_count(ctoks, asked), asked)], axis=1)

    def _static(self, space: SymbolSpace, phrase: Phrase) -> tuple[np.ndarray, np.ndarray]:
        """Candidate tokens that depend on the phrase's own words only (attribute and lexical tokens)."""
        static, ok, _ = self._static_plain(space, phrase)
        return static, ok

    def _static_plain(self, space: SymbolSpace, phrase: Phrase) -> tuple[np.ndarray, np.ndarray, int]:
        """`_static` and the number of leading columns that are no lexical evidence (attributes, values).

        A domain may add its own word-side tokens (`static_tokens(space, words, lexicon, expected, spelled,
        phrase=...)` -> (plain columns, evidence columns)), drop the engine's generic lexical tokens
        (``engine_lexical = False``) and declare that they depend on the words and the leaf-ness only
        (``static_cacheable = True``: computed once per distinct phrase)."""
        words = [w for w, _ in phrase.words]
        cache = self.memo.static if hook_of(self.domain, "static_cacheable") else None
        key = (id(space), tuple(words), not phrase.children)
        if cache is not None and key in cache:
            return cache[key]
        expected = self.lexicon_.expected(words, space.slot_value_sets)
        engine_lexical = hook_of(self.domain, "engine_lexical")
        hook = hook_of(self.domain, "static_tokens")
        if hook is None and engine_lexical:
            # the attribute, lexical and spelled tokens: a table of the space by what decides them, so phrases
            # meaning the same share the matrix (`SymbolSpace.static_tokens`)
            return space.static_tokens(expected, words)
        if engine_lexical:
            lex, ok = space.lexical(expected)
        else:
            lex, ok = None, np.ones(len(space), dtype=bool)
        spelled = space.spelled(words)
        plain, evidence = [space.attribute_tokens], []
        if engine_lexical:
            evidence += [lex, spelled]
        if hook is not None:
            extra_plain, extra_evidence = hook(space, words, self.lexicon_, expected, spelled, phrase=phrase)
            plain.append(extra_plain)
            evidence.append(extra_evidence)
        n_plain = sum(a.shape[1] for a in plain)
        out = (np.concatenate(plain + evidence, axis=1), ok, n_plain)
        if cache is not None:
            if len(cache) > 1024:
                cache.clear()
            cache[key] = out
        return out

    def _lexical_part(self, lexical_tokens: np.ndarray, static: np.ndarray) -> np.ndarray:
        """The factor's lexical part, memoised per distinct (phrase tokens, static tokens) when the domain's
        static tokens are cacheable (the same words and rule recur across instructions)."""
        if not hook_of(self.domain, "static_cacheable"):
            return self.factor_.lexical_part(lexical_tokens, static)
        memo = self.memo.lexical
        key = (lexical_tokens.tobytes(), static.tobytes())
        hit = memo.get(key)
        if hit is None:
            if len(memo) > 4096:
                memo.clear()
            hit = memo[key] = self.factor_.lexical_part(lexical_tokens, static)
        return hit

    @property
    def memo(self) -> InferenceMemo:
        """The per-process inference memo (made on first use: a loaded model has none)."""
        memo = self.__dict__.get("_memo")
        if memo is None:
            memo = self.__dict__["_memo"] = InferenceMemo()
        return memo

    def __getstate__(self) -> dict:
        state = dict(self.__dict__)
        state.pop("_memo", None)  # per-process memos, not part of the model
        return state

    # ---- training -------------------------------------------------------------------------------------------
    def fit(self, examples: Sequence[Example]) -> DCG:
        """Train the factor on one example per (phrase, candidate), with the gold child groundings."""
        t0 = time.perf_counter()
        prepared = []
        lexicon_obs = []
        vocabulary: dict[str, set[int]] = {}
        self.unknown_symbols_ = 0
        self._memo = InferenceMemo()
        for ex in examples:
            space = self.domain.space(ex.context)
            gold = {}
            for p in ex.phrases.walk():
                names = list(ex.nodes.get(p.address, []))
                idx = space.indices(names)
                self.unknown_symbols_ += len(names) - idx.size
                gold[p.address] = np.unique(idx)
                values = {int(v) for s in space.value_slots for v in space.values[s][gold[p.address]]} - {0}
                lexicon_obs.append(([w for w, _ in p.words], values))
            for s in space.value_slots:
                vocabulary.setdefault(s, set()).update(int(v) for v in space.values[s])
            prepared.append((ex, space, gold))
        self.lexicon_ = hook_of(self.domain, "lexicon_factory")().fit(lexicon_obs, vocabulary)
        rows = []
        words_of = []
        rng = np.random.default_rng(self.random_state)
        weigh = hook_of(self.domain, "training_weights")
        for ex, space, gold in prepared:
            for p in ex.phrases.bottom_up():
                if self._passes_through(p):
                    continue  # its groundings are its children's (the domain says so): nothing to learn
                static, ok, n_attr = self._static_plain(space, p)
                grand = [(f"{c.type}>{g.type}", gold[g.address]) for c in p.children for g in c.children]
                ptoks, ctoks = self._rows(space, p, static, ok, [gold[c.address] for c in p.children], grand)
                y = np.zeros(len(space), dtype=bool)
                y[gold[p.address]] = True
                child_idx = [(c, gold[c.address]) for c in p.children]
                w = weigh(space, child_idx, y, rng) if weigh else np.ones(len(space))
                evidence = (static[:, n_attr:] != PAD) & ~np.isin(static[:, n_attr:], space.no_evidence_tokens)
                inert = ~evidence.any(axis=1) & (ctoks[:, static.shape[1]:] == PAD).all(axis=1)
                w = w * self._inert_weights(inert, y, rng)
                # rows subsampled away (weight 0) are dropped now, not after every example is built: the
                # factor drops them anyway, and with a thousand instructions they would be most of the memory
                keep = (w > 0) | y
                budget = getattr(self, "negative_budget", None)
                if budget is not None:
                    neg = np.flatnonzero(keep & ~y)
                    if neg.size > budget:
                        chosen = rng.choice(neg, size=budget, replace=False)
                        keep[neg] = False
                        keep[chosen] = True
                        w = w.copy()
                        w[chosen] *= neg.size / budget
                rows.append((ptoks, ctoks[keep], static.shape[1], y[keep], w[keep]))
                words_of.append([w for w, _ in p.words])
            # the example's memos and the space's lazily built tables are for inference: every training space
            # stays alive until the factor is fitted, and kept they doubled training's peak memory
            space.release()
            release = hook_of(self.domain, "release_space")
            if release is not None:
                release(space)
        self.token_lexicon_ = TokenLexicon().fit(
            (words, _common_tokens(ctoks[y])) for words, (_, ctoks, _, y, _) in zip(words_of, rows, strict=True)
            if y.any())
        for i, words in enumerate(words_of):  # in place: the old token block is freed as each row is rewritten
            ptoks, ctoks, split, y, w = rows[i]
            rows[i] = (ptoks, self._asked(ctoks, words), split, y, w)
        self.factor_ = LogLinearFactor(C=self.C, max_iter=self.max_iter, random_state=self.random_state).fit(rows)
        self.n_instructions_ = len(examples)
        self.training_time_s_ = time.perf_counter() - t0
        return self

    def _passes_through(self, phrase: Phrase) -> bool:
        """Does the domain define this phrase's groundings as the union of its children's (`passes_through`)?"""
        hook = hook_of(self.domain, "passes_through")
        return bool(hook is not None and phrase.children and hook(phrase))

    @staticmethod
    def _union_of_children(phrase: Phrase, beams: dict[str, list[Solution]], width: int) -> list[Solution]:
        """The best child combinations, each expressing the union of its children's groundings."""
        child_beams = [beams[c.address] for c in phrase.children]
        out = []
        for score, choice in child_combinations(child_beams, width):
            chosen = [b[i] for b, i in zip(child_beams, choice, strict=True)]
            expressed = tuple(sorted({i for s in chosen for i in s.expressed}))
            out.append(Solution(score, expressed, choice, tuple(s.expressed for s in chosen)))
        out.sort(key=lambda s: (-s.score, s.expressed, s.children))
        return out[:width]

    # ---- inference ------------------------------------------------------------------------------------------
    def infer(self, phrases: Phrase, context: Any = None, *, beam_width: int | None = None) -> Inference:
        """Bottom-up beam search; the root's best solution, traced back to every node."""
        width = beam_width or self.beam_width
        t_start = time.perf_counter()
        space = self.domain.space(context)
        space.begin_inference()
        # one block of dynamic tokens per combination, the "asked" placeholder included: built by the domain
        # (`dynamic_tokens`), or its context tokens alone when the space has no match pairs (``context_tail``)
        fused = self._fused_dynamic() or (hook_of(self.domain, "context_tail") and not space.match_pairs)
        run = _Search(space, width, self._uses_grandchildren(), fused, self.memo.phrase_tokens)
        beams: dict[str, list[Solution]] = {}
        per_phrase: dict[str, float] = {}
        for p in phrases.bottom_up():
            t0 = time.perf_counter()
            if self._passes_through(p):
                beams[p.address] = self._union_of_children(p, beams, width)
            else:
                beams[p.address] = self._phrase_beam(run, p, beams)
            per_phrase[p.address] = time.perf_counter() - t0
        nodes: dict[str, list[str]] = {}

        # the root's best solution traced back to every node (a loop, not a nested recursive function: its
        # closure would be a reference cycle holding the beams until the garbage collector ran)
        best = beams[phrases.address][0]
        names = space.names
        stack = [(phrases, best)]
        while stack:
            p, sol = stack.pop()
            nodes[p.address] = [names[i] for i in sol.expressed]
            stack.extend((c, beams[c.address][i]) for c, i in zip(p.children, sol.children, strict=True))
        ordered = {a: nodes[a] for a in phrases.addresses()}
        return Inference(nodes=ordered, root=ordered[phrases.address], score=best.score,
                         per_phrase_s=per_phrase, space_size={a: len(space) for a in ordered},
                         total_s=time.perf_counter() - t_start)

    def _phrase_beam(self, run: _Search, p: Phrase, beams: dict[str, list[Solution]]) -> list[Solution]:
        """One phrase's beam: every combination of its children's beams, scored in one pass."""
        space, width = run.space, run.width
        static, ok = self._static(space, p)
        child_beams = [beams[c.address] for c in p.children]
        asked = self.token_lexicon_.expected([w for w, _ in p.words], self.memo.expected)
        combos = child_combinations(child_beams, width)
        rows, seen = self._distinct_combinations(run, p, ok, child_beams, combos)
        # one scoring pass for the phrase: the words × static tokens part once, and every distinct
        # combination grouped with those sharing its structural phrase tokens (the LPM's always do; the
        # SG's when the children's summaries agree)
        n = len(space)
        distinct_rows, groups, scoring = _scoring_groups(rows, n)
        lexical_tokens = next(iter(seen.values()))[0][0]
        memo_key = None
        lexical = None
        if hook_of(self.domain, "static_cacheable"):
            memo = self.memo.lexical
            memo_key = (lexical_tokens.tobytes(), static.tobytes(), asked.tobytes())
            lexical = memo.get(memo_key)
        lexical, parts = self.factor_.phrase_scores(lexical_tokens, static, scoring, asked, _ASKED_TOKENS,
                                                    lexical, memo=self.memo)
        if memo_key is not None and memo_key not in memo:
            if len(memo) > 4096:
                memo.clear()
            memo[memo_key] = lexical
        # the log-odds of every distinct combination, in the order `seen` numbered them (a group's rows are
        # its members' lexical part + structural part, added for the group at once: the same sums)
        if len(parts) == 1:
            log_odds = lexical[0] + parts[0]  # (the one group's members are 0, 1, ... in order)
        else:
            log_odds = np.empty((len(distinct_rows), n))
            for members, part in zip(groups.values(), parts, strict=True):
                log_odds[members] = lexical[0] + part
        # the k best assignments once per distinct combination (combinations with the same child groundings
        # have the same log-odds)
        best = k_best_assignments_batch(log_odds, width)
        constrain = hook_of(self.domain, "constrain_assignments")
        if constrain is not None:  # (the domain's admissible assignments: `Domain`)
            chosen_of = {d: chosen for _, _, chosen, d in rows}
            children = [[(c, run.as_indices(s.expressed)) for c, s in zip(p.children, chosen_of[d], strict=True)]
                        for d in range(len(best))]
            best = constrain(space, p, children, np.atleast_2d(log_odds), best)
        # candidates as plain tuples (score, expressed, choice, children's): only the beam becomes Solutions
        found = []
        for (combo_score, choice), (_, _, chosen, d) in zip(combos, rows, strict=True):
            children_expressed = tuple(s.expressed for s in chosen)
            for score, expressed in best[d]:
                found.append((combo_score + score, expressed, choice, children_expressed))
        found.sort(key=_solution_order)
        return [Solution(*f) for f in found[:width]]

    def _distinct_combinations(self, run: _Search, p: Phrase, ok: np.ndarray, child_beams: list[list[Solution]],
                               combos: list) -> tuple[list[tuple], dict[tuple, tuple]]:
        """Per combination of child solutions (structural tokens, dynamic token block, the chosen solutions,
        number of its distinct child groundings); and per distinct child groundings (phrase tokens, dynamic
        block, number): combinations with the same child groundings share their tokens."""
        space, uses_grand = run.space, run.uses_grand
        rows = []
        seen: dict[tuple, tuple] = {}
        phrase_key = grand_labels = None
        for _, choice in combos:
            chosen = [b[i] for b, i in zip(child_beams, choice, strict=True)]
            key = tuple(s.expressed for s in chosen)
            if uses_grand:
                key += tuple(s.children_expressed for s in chosen)
            hit = seen.get(key)
            if hit is None:
                child_idx = [run.as_indices(s.expressed) for s in chosen]
                if uses_grand:
                    if grand_labels is None:  # (per phrase: the paths of its grandchildren)
                        grand_labels = [[f"{c.type}>{g.type}" for g in c.children] for c in p.children]
                    grand = [(label, run.as_indices(e))
                             for labels, s in zip(grand_labels, chosen, strict=True)
                             for label, e in zip(labels, s.children_expressed, strict=True)]
                else:
                    grand = None
                if phrase_key is None:
                    phrase_key = _phrase_key(p)
                ptoks, parts = self._combination(space, p, ok, child_idx, grand, run.ptok_cache, run.match_memo,
                                                 tail=int(run.fused), phrase_key=phrase_key)
                # the blocks side by side and a PAD placeholder for the "asked" column, which the scoring
                # fills from the count of asked tokens over all the candidate's tokens, as in training
                # (`_asked`)
                if run.fused:
                    dynamic = parts[0]
                else:
                    dynamic = np.concatenate([*parts, _pad_column(len(space))], axis=1)
                hit = seen[key] = (ptoks, dynamic, len(seen))
            rows.append((hit[0][1], hit[1], chosen, hit[2]))
        return rows, seen


@dataclass
class _Search:
    """One inference's state: its space and beam width, the domain's choices, and its memos."""

    space: SymbolSpace
    width: int
    uses_grand: bool
    fused: Any  # `_fused_dynamic`, or the space's context tail
    ptok_cache: dict
    match_memo: dict = field(default_factory=dict)
    # a solution's expressed indices as an index array, once per inference (read-only: combinations, phrases
    # and the domains' memos share them)
    index_arrays: dict[tuple[int, ...], np.ndarray] = field(default_factory=dict)

    def as_indices(self, expressed: tuple[int, ...]) -> np.ndarray:
        hit = self.index_arrays.get(expressed)
        if hit is None:
            hit = self.index_arrays[expressed] = np.asarray(expressed, dtype=np.int64)
            hit.flags.writeable = False
        return hit


def _scoring_groups(rows: list[tuple], n: int) -> tuple[dict, dict[bytes, list[int]], list[tuple]]:
    """The distinct combinations (number -> (structural tokens, dynamic block)), grouped by their structural
    tokens, and per group what the factor scores: (structural tokens, the members' blocks stacked, each
    member's last column)."""
    distinct_rows = {}
    for stoks, dynamic, _, d in rows:
        distinct_rows.setdefault(d, (stoks, dynamic))
    groups: dict[bytes, list[int]] = {}
    for d, (stoks, _) in distinct_rows.items():
        groups.setdefault(stoks.tobytes(), []).append(d)
    scoring = []
    for members in groups.values():
        blocks = [distinct_rows[d][1] for d in members]
        width_k = max(b.shape[1] for b in blocks)
        if isinstance(blocks[0], SplitRows):
            stacked = blocks  # (the scoring reads each member's head and body: `SplitRows`)
        elif len(blocks) == 1:
            stacked = blocks[0]
        elif all(b.shape[1] == width_k for b in blocks):
            stacked = blocks  # the same rows: the scoring flattens them with the rest (one copy)
        else:
            stacked = np.zeros((len(blocks) * n, width_k), dtype=np.uint64)
            for j, block in enumerate(blocks):
                stacked[j * n:(j + 1) * n, :block.shape[1]] = block
        scoring.append((distinct_rows[members[0]][0], stacked, [b.shape[1] - 1 for b in blocks]))
    return distinct_rows, groups, scoring


@functools.lru_cache(maxsize=8)
def _pad_column(n: int) -> np.ndarray:
    """An (n, 1) PAD column (read-only): the "asked" placeholder concatenated to a combination's blocks."""
    col = np.zeros((n, 1), dtype=np.uint64)
    col.flags.writeable = False
    return col


def _solution_order(f: tuple) -> tuple:
    """The beam's order of (score, expressed, choice, children's) candidates: best score first, then by the
    expressed indices and the children's choice (a Solution's (-score, expressed, children))."""
    return (-f[0], f[1], f[2])


def _phrase_key(phrase: Phrase) -> tuple:
    """What the phrase templates (`lpmtool.dcg.features`) read of a phrase: its type and words, its children's
    types and words."""
    return (phrase.type, tuple(phrase.words), tuple((c.type, tuple(c.words)) for c in phrase.children))


_ASKED_ALL = np.uint64(token("asked:all"))

_ASKED_MISSING = np.uint64(token("asked:missing"))
_ASKED_MOST = np.uint64(token("asked:most"))
#: the asked column's tokens in the order `LogLinearFactor.phrase_scores` grades them: all, most, missing
_ASKED_TOKENS = np.array([_ASKED_ALL, _ASKED_MOST, _ASKED_MISSING], dtype=np.uint64)


def _asked_count(ctoks: np.ndarray, asked: np.ndarray) -> np.ndarray:
    """Per row, how many of its tokens are among the `asked` ones (distinct tokens, so an entry equals at most
    one of them: OR the equality tests, count once; what `np.isin(...).sum(axis=1)` gives, without its sort)."""
    if asked.size == 0 or ctoks.shape[1] == 0:
        return np.zeros(ctoks.shape[0], dtype=np.int64)
    values = asked.tolist()
    hit = ctoks == np.uint64(values[0])
    for t in values[1:]:
        hit |= ctoks == np.uint64(t)
    return np.count_nonzero(hit, axis=1)


def _asked_column(count: np.ndarray, asked: np.ndarray) -> np.ndarray:
    """The (n, 1) "asked" token column from `_asked_count` (graded: with few training phrases a word may ask
    for a token by coincidence)."""
    col = np.zeros((count.shape[0], 1), dtype=np.uint64)
    if asked.size:
        share = count / asked.size
        col[:, 0] = np.where(share >= 1.0, _ASKED_ALL, np.where(share >= 0.5, _ASKED_MOST, _ASKED_MISSING))
    return col


def _common_tokens(rows: np.ndarray) -> np.ndarray:
    """Tokens present in every row (the gold groundings of a phrase)."""
    common = np.unique(rows[0])
    for r in rows[1:]:
        common = np.intersect1d(common, r)
    return common[common != PAD]
