"""The annotation screen's five panes, numbered in their Tab order: each a titled `Pane` with its own keys and
messages, told what to show by `lpmtool.annotate.app.AnnotateApp`."""

from lpmtool.annotate.panes.base import Pane, put
from lpmtool.annotate.panes.instructions import InstructionsPane
from lpmtool.annotate.panes.scene import ScenePane
from lpmtool.annotate.panes.suggestion import SuggestionPane
from lpmtool.annotate.panes.symbols import SymbolsPane, natural
from lpmtool.annotate.panes.tree import TreePane

__all__ = ["InstructionsPane", "Pane", "ScenePane", "SuggestionPane", "SymbolsPane", "TreePane", "natural", "put"]
