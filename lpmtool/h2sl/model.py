"""The h2sl grounding model: lpmtool's DCG over h2sl's symbol families (`lpmtool.h2sl.symbols`), trained on and
inferring over h2sl's gold phrase trees in their world models."""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from lpmtool.dcg import DCG, Example, Inference
from lpmtool.dcg.search import k_best_assignments
from lpmtool.h2sl.domain import H2slDomain
from lpmtool.h2sl.reader import H2slExample


@dataclass
class H2slModel:
    """``fit`` on h2sl examples, ``ground`` one: scikit-learn style (parameters stored, learned state in ``_``)."""

    beam_width: int = 4
    C: float = 1.0
    random_state: int = 0
    max_iter: int = 100  # the factor's solver iterations
    nonempty_root: bool = True  # an empty root takes its best non-empty assignment (`ground`)
    seed_lexicon: bool = True  # numerals, ordinals, relation words (`lpmtool.h2sl.words`)
    positive_weight: float = 1.0  # the training weight of an expressed candidate (`H2slDomain.training_weights`)
    plural_container: bool = True  # a phrase of several blocks names their one container (`conventions`)
    number_agreement: bool = True  # a singular head noun grounds to one block at most, a plural to no single one
    partitive: bool = True  # the blocks of a phrase with a prepositional child's container are among its blocks

    def fit(self, examples: Sequence[H2slExample]) -> H2slModel:
        t0 = time.perf_counter()
        domain = H2slDomain(seed_lexicon=self.seed_lexicon, positive_weight=self.positive_weight,
                             plural_container=self.plural_container, number_agreement=self.number_agreement,
                             partitive=self.partitive)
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
        t0 = time.perf_counter()
        root = list(inference.root)
        if self.nonempty_root and not root:
            root = self._best_nonempty(example, inference, self._root_log_odds(example, inference))
        if root != inference.root:
            inference.root[:] = root
            inference.nodes[example.tree.address] = inference.root
        inference.total_s += time.perf_counter() - t0
        return inference

    def _best_nonempty(self, example: H2slExample, inference: Inference, log_odds: np.ndarray) -> list[str]:
        """The root's most likely non-empty assignment under the children's solution, among those the domain
        admits (`H2slDomain.constrain_assignments`): the best assignment is empty, so the second best is the
        best non-empty one (without a constraint: the single most likely candidate)."""
        space = self._space(example)
        children = [(c, np.unique(space.indices(inference.nodes[c.address]))) for c in example.tree.children]
        two = self.dcg_.domain.constrain_assignments(space, example.tree, [children], log_odds[None],
                                                     [k_best_assignments(log_odds, 2)])[0]
        expressed = next((e for _, e in two if e), (int(np.argmax(log_odds)),))
        return [space.names[i] for i in expressed]

    def _space(self, example: H2slExample):
        return self.dcg_.domain.space((example.world, example.types))

    def _root_log_odds(self, example: H2slExample, inference: Inference) -> np.ndarray:
        """Every root candidate's log-odds given the children's inferred groundings, for the non-empty root
        (`nonempty_root`): every instruction of h2sl's corpus refers to something (no gold root set is empty), but
        when every candidate's odds are below even, as for an ordinal over a container in a world never trained
        on, the best assignment is the empty set; the root then takes its best non-empty one (`_best_nonempty`)."""
        dcg = self.dcg_
        tree = example.tree
        space = self._space(example)
        children = [np.unique(space.indices(inference.nodes[c.address])) for c in tree.children]
        static, ok, _ = dcg._static_plain(space, tree)
        ptoks, ctoks = dcg._rows(space, tree, static, ok, children)
        ctoks = dcg._asked(ctoks, [w for w, _ in tree.words])
        return dcg.factor_.log_odds(ptoks, ctoks, static.shape[1])
