"""The seam between the generic DCG engine and a model: the `Domain` protocol, every hook the engine calls, and
the engine's per-process inference memo.

A domain (the LPM's, the SG's, h2sl's) must give `phrase_templates`, `summary_attributes`, `space(context)` and
`context_tokens(...)`. Every other hook is optional and declared here with the default the engine uses when a
domain leaves it out (`OPTIONAL_HOOKS`); the engine reads hooks only through `hook_of(domain, name)`, which refuses a
name not declared here, so this module is the whole list of what the engine may ask a domain.
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np

from lpmtool.dcg.lexicon import Lexicon
from lpmtool.dcg.space import SymbolSpace
from lpmtool.language import Phrase


class Domain(Protocol):
    """What a model tells the engine: the required members; the optional hooks are in `OPTIONAL_HOOKS`.

    Optional hooks (attribute or method; the engine's default in brackets):

    - ``passes_through(phrase) -> bool`` [none]: the phrase's groundings are the union of its children's;
    - ``static_tokens(space, words, lexicon, expected, spelled, phrase=) -> (plain, evidence)`` [none]: extra
      word-side token columns;
    - ``engine_lexical`` [True]: the engine's generic lexical and spelled tokens are used;
    - ``static_cacheable`` [False]: static tokens depend on the words and leaf-ness only (memoised per phrase);
    - ``dynamic_tokens(space, phrase, children, lexical_ok, sources, memo, tail)`` [none]: one fused block of
      dynamic tokens per child combination, instead of `context_tokens` per combination;
    - ``context_tail`` [False]: `context_tokens` takes ``tail=`` (the "asked" placeholder) and builds the whole
      dynamic block when the space has no match pairs;
    - ``context_grandchildren`` [False]: `context_tokens` takes ``grandchildren=``;
    - ``grandchild_matches`` [False]: grandchildren's groundings feed `dynamic_tokens`' sources;
    - ``lexicon_factory() -> Lexicon`` [`Lexicon`]: the word-to-value lexicon the engine fits;
    - ``training_weights(space, children, targets, rng) -> weights`` [none]: per-candidate training weights (0
      drops a row);
    - ``release_space(space)`` [none]: free a training space's domain-side memos once its rows are built;
    - ``constrain_assignments(space, phrase, children, log_odds, best) -> best`` [none]: at inference, a
      phrase's k best assignments per distinct child combination (`best[d]`: (log-probability, expressed
      indices), best first; `children[d]`: (child phrase, its expressed indices); `log_odds[d]`: its
      candidates' log-odds) rewritten to those the domain admits (rescored, best first).
    """

    phrase_templates: tuple[str, ...]
    summary_attributes: tuple[str, ...]

    def space(self, context: Any) -> SymbolSpace: ...

    def context_tokens(self, space: SymbolSpace, phrase: Phrase, children: list[tuple[Phrase, np.ndarray]],
                       lexical_ok: np.ndarray) -> np.ndarray | None: ...


#: every optional hook the engine may read, with the value it uses when the domain does not define it
OPTIONAL_HOOKS: dict[str, Any] = {
    "passes_through": None,
    "static_tokens": None,
    "engine_lexical": True,
    "static_cacheable": False,
    "dynamic_tokens": None,
    "context_tail": False,
    "context_grandchildren": False,
    "grandchild_matches": False,
    "lexicon_factory": Lexicon,
    "training_weights": None,
    "release_space": None,
    "constrain_assignments": None,
}


def hook_of(domain: Any, name: str) -> Any:
    """The domain's optional hook `name`, or the engine's default for it (`OPTIONAL_HOOKS`)."""
    return getattr(domain, name, OPTIONAL_HOOKS[name])


class InferenceMemo:
    """A fitted DCG's per-process memos: content-keyed, so they change no result, only its cost. The DCG owns
    one (`DCG.memo`, made on first use and anew by `fit`) and never saves it (`DCG.__getstate__`).

    - ``static``: (space, words, leaf) -> the phrase's static tokens (cacheable domains);
    - ``lexical``: (phrase tokens, static tokens[, asked]) -> the factor's lexical part;
    - ``phrase_tokens``: (phrase, child summaries) -> the phrase's tokens;
    - ``expected``: words -> the tokens they ask for (`TokenLexicon.expected`);
    - ``weights`` and ``sorted_weights``: phrase-token group -> its summed weight per candidate token (the
      factor's `_memo_tables` and `_group_weights`; functions of the fitted weights).
    """

    def __init__(self) -> None:
        self.static: dict = {}
        self.lexical: dict = {}
        self.phrase_tokens: dict = {}
        self.expected: dict = {}
        self.weights: dict = {}
        self.sorted_weights: dict = {}
