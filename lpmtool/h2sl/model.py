"""The h2sl grounding model: lpmtool's DCG over h2sl's symbol families (`lpmtool.h2sl.symbols`), trained on and
inferring over h2sl's gold phrase trees in their world models."""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from lpmtool.dcg import DCG, Example, Inference
from lpmtool.h2sl.domain import H2slDomain
from lpmtool.h2sl.reader import H2slExample


@dataclass
class H2slModel:
    """``fit`` on h2sl examples, ``ground`` one: scikit-learn style (parameters stored, learned state in ``_``)."""

    beam_width: int = 4
    C: float = 1.0
    random_state: int = 0
    max_iter: int = 100  # the factor's solver iterations
    nonempty_root: bool = True  # an empty root takes its single most likely candidate (`ground`)
    seed_lexicon: bool = True  # numerals, ordinals, relation words (`lpmtool.h2sl.words`)
    positive_weight: float = 1.0  # the training weight of an expressed candidate (`H2slDomain.training_weights`)

    def fit(self, examples: Sequence[H2slExample]) -> H2slModel:
        t0 = time.perf_counter()
        domain = H2slDomain(seed_lexicon=self.seed_lexicon, positive_weight=self.positive_weight)
        self.dcg_ = DCG(domain, beam_width=self.beam_width, C=self.C, random_state=self.random_state,
                        max_iter=self.max_iter)
        domain.engine = self.dcg_
        self.dcg_.fit([Example(e.tree, (e.world, e.types), e.gold) for e in examples])
        self.training_time_s_ = time.perf_counter() - t0
        return self

    def ground(self, example: H2slExample) -> Inference:
        if not hasattr(self, "dcg_"):
            raise RuntimeError("H2slModel.ground before fit")
        inference = self.dcg_.infer(example.tree, (example.world, example.types))
        if self.nonempty_root and not inference.root:
            t0 = time.perf_counter()
            best = self._most_likely_root(example, inference)
            inference.root[:] = [best]
            inference.nodes[example.tree.address] = inference.root
            inference.total_s += time.perf_counter() - t0
        return inference

    def _most_likely_root(self, example: H2slExample, inference: Inference) -> str:
        """The root's most likely single candidate given the children's inferred groundings.

        Every instruction of h2sl's corpus refers to something (no gold root set is empty), but the DCG
        decides each candidate on its own: when every candidate's odds are below even, as for an ordinal over
        a container in a world never trained on, the best assignment is the empty set. This rescores the
        root's candidates under the children's solution and keeps the best one."""
        dcg = self.dcg_
        tree = example.tree
        space = dcg.domain.space((example.world, example.types))
        children = [np.unique(space.indices(inference.nodes[c.address])) for c in tree.children]
        static, ok, _ = dcg._static_plain(space, tree)
        ptoks, ctoks = dcg._rows(space, tree, static, ok, children)
        ctoks = dcg._asked(ctoks, [w for w, _ in tree.words])
        log_odds = dcg.factor_.log_odds(ptoks, ctoks, static.shape[1])
        return space.names[int(np.argmax(log_odds))]
