"""The Textual annotation app (the only package of lpmtool that imports Textual).

Start it with ``lpmtool annotate [CORPUS_DIR] [--annotator NAME]``; `create_app` builds it for the CLI and the
tests. The state, saving, undo/redo, filters and agreement live in the headless `lpmtool.annotate_core`.
"""

from lpmtool.annotate.app import AnnotateApp, create_app

__all__ = ["AnnotateApp", "create_app"]
