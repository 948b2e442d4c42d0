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
from lpmtool.language import Phrase
from lpmtool.symbols import perceptual_space

_ATTRS = ("name", "family", "element", "condition", "element_family", "condition_family", "element_value",
          "condition_value")

#: attributes that become features: the parts a symbol is made of, not its whole name (and not element/condition,
#: which are family+value again): "green" × condition_value=green generalises to gd:*|cd:green never seen.
_TOKEN_ATTRS = ("family", "element_family", "condition_family", "element_value", "condition_value")


@lru_cache(maxsize=1)
def perceptual_symbol_space() -> SymbolSpace:
    """Γ^P as a DCG symbol space (the same for every phrase)."""
    cols: dict[str, list[str | None]] = {a: [] for a in _ATTRS}
    for s in perceptual_space():
        c = s.condition
        cols["name"].append(s.name)
        cols["family"].append(s.family)
        cols["element"].append(s.element.name)
        cols["condition"].append(c.name if c else None)
        cols["element_family"].append(s.element.family)
        cols["condition_family"].append(c.family if c else None)
        cols["element_value"].append(s.element.value)
        cols["condition_value"].append(c.value if c else None)
    # value-level pairs would repeat these (an element is family + value)
    pairs = (("name", "name"), ("element", "element"), ("element", "condition"), ("condition", "element"),
             ("condition", "condition"), ("element_family", "element_family"),
             ("element_family", "condition_family"), ("condition_family", "element_family"),
             ("condition_family", "condition_family"))
    return SymbolSpace(names=[s.name for s in perceptual_space()], attributes=cols,
                       token_attributes=_TOKEN_ATTRS, match_pairs=pairs,
                       value_slots=("element_value", "condition_value"))


class _PerceptualDomain:
    phrase_templates = ("type", "words", "pos", "rule", "child_types", "child_groundings")
    summary_attributes = ("family",)
    #: "pick up NP" where NP -> NP PP: the pose is for the head NP's object, not the landmark's
    grandchild_matches = True

    def space(self, context: Any) -> SymbolSpace:
        return perceptual_symbol_space()

    def context_tokens(self, space, phrase, children, lexical_ok) -> np.ndarray | None:
        return None


class LanguagePerceptionModel:
    """Infers the root-level perceptual symbols of an instruction.

    Parameters
    ----------
    beam_width : beam of the DCG search (h2sl's default 4).
    C : inverse regularisation strength of the log-linear factor (scikit-learn's `C`, passed through).
    random_state : seed of the solver.

    Examples
    --------
    >>> lpm = LanguagePerceptionModel().fit(corpus.instructions)      # doctest: +SKIP
    >>> lpm.predict(parse_phrases("pick up the blue cube"))           # doctest: +SKIP
    ['cd:blue', 'gd:cuboid|cd:blue']
    """

    KIND = "lpm"

    def __init__(self, *, beam_width: int = 4, C: float = 1.0, random_state: int = 0) -> None:
        self.beam_width = beam_width
        self.C = C
        self.random_state = random_state

    def fit(self, instructions: Sequence[Any]) -> LanguagePerceptionModel:
        """Train on corpus instructions (their ``.phrases`` and ``.perceptual`` node maps)."""
        t0 = time.perf_counter()
        examples = [Example(i.phrases, None, i.perceptual) for i in instructions]
        self.dcg_ = DCG(_PerceptualDomain(), beam_width=self.beam_width, C=self.C,
                        random_state=self.random_state).fit(examples)
        self.training_time_s_ = time.perf_counter() - t0
        return self

    def _check(self) -> DCG:
        if not hasattr(self, "dcg_"):
            raise RuntimeError("LanguagePerceptionModel is not fitted; call fit() or load()")
        return self.dcg_

    def infer(self, phrases: Phrase, *, beam_width: int | None = None) -> Inference:
        """Groundings of every phrase node, with timing and search-space size per phrase."""
        return self._check().infer(phrases, None, beam_width=beam_width)

    def predict(self, phrases: Phrase) -> list[str]:
        """The root-level perceptual symbol names (the configuration of the perception pipeline)."""
        return self.infer(phrases).root

    def save(self, path: str | Path) -> Path:
        return model_io.save(path, self.KIND, self)

    @classmethod
    def load(cls, path: str | Path) -> LanguagePerceptionModel:
        return model_io.load(path, cls.KIND)
