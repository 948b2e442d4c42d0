"""The headless half of the annotation tool: session state, undo/redo, filters, validation, agreement.

Nothing here imports Textual: `lpmtool agree`, scripts and notebooks use this package without the TUI, and the
Textual app in `lpmtool.annotate` is a thin view over `AnnotationSession`.
"""

from lpmtool.annotate_core.agreement import (
           Agreement,
           Disagreement,
           FamilyAgreement,
           compute_agreement,
           symbol_family,
)
from lpmtool.annotate_core.session import FILTERS, AnnotationSession, Change, NodeState, open_session
from lpmtool.annotate_core.validation import check_symbol, record_problems

__all__ = ["FILTERS", "Agreement", "AnnotationSession", "Change", "Disagreement", "FamilyAgreement", "NodeState",
           "check_symbol", "compute_agreement", "open_session", "record_problems", "symbol_family"]
