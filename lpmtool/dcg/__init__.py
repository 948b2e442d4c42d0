"""The generic Distributed Correspondence Graph (eq. 4–8): symbol spaces, feature templates, a log-linear factor
(scikit-learn) and bottom-up beam inference. It knows nothing about perception or scenes; `lpmtool.models` builds
the language–perception model and the symbol grounding model on it."""

from lpmtool.dcg.factor import LogLinearFactor
from lpmtool.dcg.lexicon import Lexicon
from lpmtool.dcg.model import DCG, Domain, Example, Inference
from lpmtool.dcg.search import Solution, k_best_assignments
from lpmtool.dcg.space import SymbolSpace

__all__ = ["DCG", "Domain", "Example", "Inference", "Lexicon", "LogLinearFactor", "Solution", "SymbolSpace",
           "k_best_assignments"]
