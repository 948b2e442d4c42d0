"""What words mean, where the language layer or several layers above it need it: one place, as data.

`REGIONS` is what the parser needs (`lpmtool.language.parse`: a put's destination is an object, not a region);
`NEAR_M` is what "near" means, which the reference semantics name in their messages (`lpmtool.reference`). The
annotation guide's lexicon (`lpmtool.corpus.guide`, ``corpus/GUIDE.md``) re-exports both beside the rest of its
words, so the gold annotator, the generator, the parser and the reference semantics read the same values.
"""

from __future__ import annotations

from typing import Final

#: Region nouns after "your" (PRP NN) or "the" (DT NN) -> rd/region value.
REGIONS: Final[dict[tuple[str, str], str]] = {
    ("your", "left"): "left", ("your", "right"): "right",
    ("the", "left"): "left", ("the", "right"): "right", ("the", "middle"): "center",
}

#: "A near B": the distance between A's and B's centres on the table plane is at most this (centres, not
#: footprints, so that positions alone decide it: a pose, no box, is what "near" costs perception).
NEAR_M: Final[float] = 0.16
