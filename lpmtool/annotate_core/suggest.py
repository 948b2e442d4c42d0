"""Pre-annotation sources for the TUI's "accept suggestion" keys, and the model confidence its filter uses.

- `GoldSuggester` (always): the node maps of ``gold.jsonl``, which are the rule-based annotator's output
  (`lpmtool.corpus.annotator`, implementing ``corpus/GUIDE.md``) -- reading them back costs nothing, where
  re-running the annotator would render every scene.
- `ModelSuggester` (when ``models/lpm.npz`` exists; it is never trained here): the trained LPM's per-node
  Γ^P groundings. Γ^S suggestions from the SG model are not offered: the SG grounds in a perceived world model
  whose object ids (``c1``...) are not the scene's true ids that the corpus uses.

Confidence of the LPM on an instruction: the geometric mean, over its phrase nodes, of the probability of the
best joint assignment (``exp(score / nodes)``, `Inference.score` being the total log-probability). Below
`lpmtool.annotate_core.session.LOW_CONFIDENCE` the instruction shows in the "low model confidence" filter.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from lpmtool.annotate_core.session import GoldSuggester, Suggester


def confidence(score: float, nodes: int) -> float:
    """A DCG inference's confidence: the geometric mean over its `nodes` phrase nodes of the probability of the
    best joint assignment, from its total log-probability `score` (1 = certain). The TUI's LPM suggestions and
    ``benchmarks/active_learning.py`` (of the SG being trained) use this one definition."""
    return math.exp(min(0.0, float(score)) / max(1, nodes))


class ModelSuggester:
    """The trained language–perception model's per-node Γ^P, cached by instruction text."""

    name = "lpm model"
    has_confidence = True

    def __init__(self, model: Any) -> None:
        self.model = model
        self._cache: dict[str, Any] = {}

    @classmethod
    def from_file(cls, path: str | Path) -> ModelSuggester:
        from lpmtool.models.lpm import LanguagePerceptionModel

        return cls(LanguagePerceptionModel.load(path))

    def _infer(self, instruction: Any) -> Any:
        key = instruction.text
        if key not in self._cache:
            try:
                self._cache[key] = self.model.infer(instruction.phrases)
            except Exception:  # noqa: BLE001 - e.g. a word the model never saw: no suggestion, not a crash
                self._cache[key] = None
        return self._cache[key]

    def suggest(self, instruction: Any, space: str) -> Mapping[str, Sequence[str]] | None:
        inf = self._infer(instruction) if space == "perceptual" else None
        return None if inf is None else inf.nodes

    def confidence(self, instruction: Any) -> float | None:
        inf = self._infer(instruction)
        if inf is None:
            return None
        return confidence(inf.score, len(inf.nodes))


def default_suggesters(models_dir: str | Path | None = None) -> list[Suggester]:
    """The rules, then the trained LPM if its file exists and loads (a broken model file is skipped)."""
    from lpmtool import shipped
    from lpmtool.errors import BadInput
    from lpmtool.paths import models_dir as default_models_dir

    out: list[Suggester] = [GoldSuggester()]
    try:  # the default folder: the shipped models on first use, as `ground` does; a bad folder: the rules only
        path = Path(models_dir) if models_dir is not None else shipped.models_folder(None, ("lpm.npz",),
                                                                                     log=lambda m: None)
    except BadInput:
        path = default_models_dir()
    lpm = path / "lpm.npz"
    if lpm.exists():
        try:
            out.append(ModelSuggester.from_file(lpm))
        except Exception:  # noqa: BLE001 - a model from another version must not stop annotation
            pass
    return out
