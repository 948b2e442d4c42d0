"""The two models of the paper on the generic DCG: the language–perception model (Γ^P, eq. 8) and the symbol
grounding model (Γ^S in the context of a world model, eq. 5/6)."""

from lpmtool.models.lpm import LanguagePerceptionModel
from lpmtool.models.sg import Grounding, SymbolGroundingModel

__all__ = ["Grounding", "LanguagePerceptionModel", "SymbolGroundingModel"]
