"""A seed lexicon: English numerals, ordinals, relation and container words, as data.

h2sl hand-writes a feature class per word and grounding ("five" and number 5, "leftmost" and left); lpmtool
learns word meanings from the annotations (`lpmtool.dcg.lexicon.Lexicon`), which needs a word to recur in the
training folds. A numeral seen once ("twelve", "fifth") or a synonym seen twice ("closest", "furthest") is then
unknown in a held-out world. The seed says what such words mean in any corpus; the model uses it beside the
learned lexicon, and `lpmtool h2sl eval --no-seed-lexicon` measures without it (docs/H2SL.md gives both).
"""

from __future__ import annotations

NUMERALS = ("one", "two", "three", "four", "five", "six", "seven", "eight", "nine", "ten", "eleven", "twelve")
ORDINALS = ("first", "second", "third", "fourth", "fifth")
RELATION_WORDS = {
    "left": ("left", "leftmost", "lefthand"),
    "right": ("right", "rightmost", "righthand"),
    # a column seen from above with the robot at the bottom: its "bottom" is the end nearest the robot
    "near": ("near", "nearest", "closest", "close", "closer", "bottom"),
    "far": ("far", "farthest", "furthest", "farther", "further", "top"),
    "center": ("middle", "center", "centre", "central"),
    "front": ("front",),
    "back": ("back", "behind"),
    "side": ("side",),
}

CONTAINER_WORDS = {"row": ("row", "line", "horizontal"), "column": ("column", "vertical"), "group": ("group",)}

#: word -> ((slot, value), ...): slot ``num`` (a count), ``idx`` (a position in an order), ``rel`` (a relation),
#: ``ctype`` (a container type)
SEED_MEANINGS: dict[str, tuple[tuple[str, str | int], ...]] = {}
for _n, _w in enumerate(NUMERALS, start=1):
    SEED_MEANINGS[_w] = (("num", _n),)
for _n, _w in enumerate(ORDINALS, start=1):
    SEED_MEANINGS[_w] = (("idx", _n),)
for _rel, _words in RELATION_WORDS.items():
    for _w in _words:
        SEED_MEANINGS[_w] = (("rel", _rel),)
for _ctype, _words in CONTAINER_WORDS.items():
    for _w in _words:
        SEED_MEANINGS[_w] = (("ctype", _ctype),)
