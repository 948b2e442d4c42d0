"""The h2sl grounding model: lpmtool's DCG over h2sl's symbol families (`lpmtool.h2sl.symbols`), trained on and
inferring over h2sl's gold phrase trees in their world models."""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass

from lpmtool.dcg import DCG, Example, Inference
from lpmtool.h2sl.domain import H2slDomain
from lpmtool.h2sl.reader import H2slExample


@dataclass
class H2slModel:
    """``fit`` on h2sl examples, ``ground`` one: scikit-learn style (parameters stored, learned state in ``_``)."""

    beam_width: int = 4
    C: float = 1.0
    random_state: int = 0

    def fit(self, examples: Sequence[H2slExample]) -> H2slModel:
        t0 = time.perf_counter()
        domain = H2slDomain()
        self.dcg_ = DCG(domain, beam_width=self.beam_width, C=self.C, random_state=self.random_state)
        domain.engine = self.dcg_
        self.dcg_.fit([Example(e.tree, (e.world, e.types), e.gold) for e in examples])
        self.training_time_s_ = time.perf_counter() - t0
        return self

    def ground(self, example: H2slExample) -> Inference:
        if not hasattr(self, "dcg_"):
            raise RuntimeError("H2slModel.ground before fit")
        return self.dcg_.infer(example.tree, (example.world, example.types))
