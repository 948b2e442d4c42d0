"""h2sl's manipulation corpus in lpmtool: its XML reader, its grounding families as a DCG domain, the model and its
cross-validation by world (`lpmtool h2sl eval DIR`). See docs/H2SL.md."""

from lpmtool.h2sl.evaluate import Evaluation, cross_validate, world_folds
from lpmtool.h2sl.model import H2slModel
from lpmtool.h2sl.reader import H2slExample, H2slFormatError, read_corpus, read_example

__all__ = ["Evaluation", "H2slExample", "H2slFormatError", "H2slModel", "cross_validate", "read_corpus",
           "read_example", "world_folds"]
