"""Read h2sl's XML examples (``data/training/manipulation_corpus/example_*.xml`` of tmhoward/h2sl).

One file holds an instruction, a world (objects with a type, a colour and a pose) and the gold phrase tree: each
phrase element (``NP``, ``PP``, ``VP``, ``PRT``...) has a ``grounding_set``, its words (elements with ``text``
and ``order`` attributes, the tag being the POS) and its child phrases. The reader builds lpmtool's types: a
`WorldModel` from the object list (positions and orientations as given, no RGB-D), the gold tree as a `Phrase`
tree (children ordered by their first word, addressed like NLTK tree positions) and the grounding sets as gold
symbol names per node address (`symbol_name`).

A file that is not what h2sl writes raises `H2slFormatError` (a `BadInput`: exit 2) whose one-line message is
``file: element: what is wrong``.
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from xml.etree.ElementTree import Element

import defusedxml.ElementTree as DET
from defusedxml import DefusedXmlException

from lpmtool.errors import BadInput
from lpmtool.language import Phrase
from lpmtool.world_model import PerceivedObject, WorldModel

#: phrase element tags of h2sl's corpora (its `Phrase` types)
PHRASE_TAGS = frozenset({"NP", "PP", "VP", "PRT", "ADJP", "ADVP", "S", "SBAR", "WHNP", "NN", "QP"})
#: grounding element tags -> the attributes that make the symbol (in this order); `object_ids` lists are sets
GROUNDING_ATTRIBUTES: dict[str, tuple[str, ...]] = {
    "object": ("id",),
    "object_type": ("object_type",),
    "object_color": ("object_color_type",),
    "container_type": ("container_type",),
    "spatial_relation": ("spatial_relation_type",),
    "number": ("value",),
    "index": ("value",),
    "object_property": ("object_type", "spatial_relation_type", "index"),
    "abstract_container": ("object_type", "number", "index", "object_color"),
    "region_abstract_container": ("spatial_relation_type", "object_type", "number", "index", "object_color"),
    "region": ("spatial_relation_type", "object_id"),
    "container": ("container_type", "object_ids"),
    "region_container": ("spatial_relation_type",),  # + its inner container element
    "constraint": ("constraint_type", "payload", "reference", "reference_relation"),
}


class H2slFormatError(BadInput):
    """An h2sl file that cannot be read: ``file: element: what is wrong``."""

    def __init__(self, path: str | Path, element: str, problem: str) -> None:
        super().__init__(f"{path}: {element}: {problem}")


@dataclass
class H2slExample:
    """One h2sl example in lpmtool's types."""

    path: Path
    instruction: str
    world: WorldModel
    types: Mapping[str, str]  # object id -> h2sl object type (block, robot, table, na)
    tree: Phrase
    gold: dict[str, list[str]]  # phrase address -> sorted symbol names

    @property
    def world_key(self) -> str:
        return self.world.scene_id

    @property
    def root(self) -> list[str]:
        return self.gold[self.tree.address]


def _floats(path: Path, where: str, text: str | None, n: int) -> list[float]:
    try:
        values = [float(v) for v in (text or "").split(",")]
    except ValueError:
        raise H2slFormatError(path, where, f"expected {n} comma-separated numbers, got {text!r}") from None
    if len(values) != n:
        raise H2slFormatError(path, where, f"expected {n} comma-separated numbers, got {text!r}")
    return values


def symbol_name(path: Path, g: Element, where: str) -> str:
    """The canonical name of one grounding element: ``tag:value,...``; containers list their objects sorted
    (h2sl's containers are sets of objects), a region container wraps its inner container's name."""
    attrs = GROUNDING_ATTRIBUTES.get(g.tag)
    if attrs is None:
        raise H2slFormatError(path, where, f"unknown grounding <{g.tag}>; known: {', '.join(GROUNDING_ATTRIBUTES)}")
    values = []
    for a in attrs:
        v = g.get(a)
        if v is None and g.tag == "object_color" and a == "object_color_type":
            v = g.get("object_color")  # (one file spells the attribute without _type)
        if v is None:
            raise H2slFormatError(path, f"{where}/{g.tag}", f"missing attribute {a!r}")
        if a == "object_ids":
            ids = [i for i in v.split(",") if i]
            if len(ids) < 1:
                raise H2slFormatError(path, f"{where}/{g.tag}", "empty object_ids")
            v = "{" + ",".join(sorted(set(ids))) + "}"
        values.append(v)
    if g.tag == "region_container":
        inner = [c for c in g if c.tag == "container"]
        if len(inner) != 1:
            raise H2slFormatError(path, f"{where}/{g.tag}", "expected exactly one inner <container>")
        values.append(symbol_name(path, inner[0], f"{where}/{g.tag}"))
    if g.tag == "container":
        return f"container:{values[0]}{values[1]}"
    if g.tag == "region_container":
        return f"region_container:{values[0]}[{values[1]}]"
    return f"{g.tag}:{','.join(values)}"


def _world(path: Path, el: Element) -> tuple[WorldModel, dict[str, str]]:
    objects, types = [], {}
    for i, o in enumerate(el):
        where = f"world/object[{i}]"
        if o.tag != "object":
            raise H2slFormatError(path, f"world/{o.tag}", "expected <object> elements only")
        oid = o.get("id")
        if not oid:
            raise H2slFormatError(path, where, "missing attribute 'id'")
        if oid in types:
            raise H2slFormatError(path, where, f"duplicate object id {oid!r}")
        position = _floats(path, f"{where}[@id={oid}]/position", o.get("position"), 3)
        orientation = _floats(path, f"{where}[@id={oid}]/orientation", o.get("orientation"), 4)
        types[oid] = o.get("object_type", "na")
        objects.append(PerceivedObject(id=oid, properties={"position": position, "orientation": orientation,
                                                            "label": types[oid]},
                                       provenance={"position": "h2sl", "orientation": "h2sl", "label": "h2sl"}))
    if not objects:
        raise H2slFormatError(path, "world", "no objects")
    digest = hashlib.sha1(repr(sorted((o.id, tuple(o.properties["position"])) for o in objects)).encode())
    return WorldModel(scene_id="world-" + digest.hexdigest()[:10], objects=objects, configuration=["h2sl"]), types


def _phrase(path: Path, el: Element, position: tuple[int, ...], gold: dict[str, list[str]],
            where: str) -> tuple[Phrase, list[tuple[int, str, str]]]:
    """The phrase of element `el` and its words ((order, word, POS), the whole span)."""
    from lpmtool.language.phrase import address_of

    sets = [c for c in el if c.tag == "grounding_set"]
    if len(sets) != 1:
        raise H2slFormatError(path, where, f"expected one <grounding_set>, found {len(sets)}")
    own: list[tuple[int, str, str]] = []
    subs: list[Element] = []
    for c in el:
        if c.tag == "grounding_set":
            continue
        if c.get("text") is not None:
            try:
                order = int(c.get("order", ""))
            except ValueError:
                raise H2slFormatError(path, f"{where}/{c.tag}", f"word {c.get('text')!r} has no integer order") from None
            own.append((order, c.get("text"), c.tag))
        elif c.tag in PHRASE_TAGS:
            subs.append(c)
        else:
            raise H2slFormatError(path, f"{where}/{c.tag}", "neither a word (text, order) nor a phrase")
    built = []
    for c in subs:
        built.append((c, *_phrase(path, c, (), {}, f"{where}/{c.tag}")))
    # children in word order: the sentence order of their first word
    built.sort(key=lambda t: min((o for o, _, _ in t[2]), default=1 << 30))
    # addresses: NLTK tree positions over the words and child phrases in order
    items = [(o, "w", (o, w, t)) for o, w, t in own] + [
        (min((o for o, _, _ in span), default=1 << 30), "p", c) for c, _, span in built]
    items.sort(key=lambda t: t[0])
    ph = Phrase(type=el.tag, address=address_of(position))
    ph.words = [(w, t) for _, w, t in sorted(own)]
    span = list(own)
    for i, (_, kind, item) in enumerate(items):
        if kind == "p":
            child, child_span = _phrase(path, item, position + (i,), gold, f"{where}/{item.tag}")
            ph.children.append(child)
            span.extend(child_span)
    span.sort()
    ph._span = [(w, t) for _, w, t in span]  # type: ignore[attr-defined]
    gold[ph.address] = sorted({symbol_name(path, g, f"{where}/grounding_set") for g in sets[0]})
    return ph, span


def read_example(path: str | Path) -> H2slExample:
    """Read one h2sl example file."""
    path = Path(path)
    try:
        root = DET.parse(str(path)).getroot()
    except FileNotFoundError:
        raise H2slFormatError(path, "file", "no such file") from None
    except DefusedXmlException as exc:
        raise H2slFormatError(path, "xml", f"refused: {type(exc).__name__}") from None
    except Exception as exc:  # ParseError and the like: the message says where
        raise H2slFormatError(path, "xml", str(exc).splitlines()[0]) from None
    if root.tag != "root":
        raise H2slFormatError(path, root.tag, "expected <root>")
    ins = root.find("instruction")
    if ins is None or ins.get("text") is None:
        raise H2slFormatError(path, "instruction", "missing <instruction text=...>")
    world_el = root.find("world")
    if world_el is None:
        raise H2slFormatError(path, "world", "missing <world>")
    world, types = _world(path, world_el)
    tops = [c for c in root if c.tag not in ("instruction", "world")]
    if len(tops) != 1 or tops[0].tag not in PHRASE_TAGS:
        raise H2slFormatError(path, "root", f"expected one phrase element, found {[c.tag for c in tops]}")
    gold: dict[str, list[str]] = {}
    tree, _ = _phrase(path, tops[0], (), gold, tops[0].tag)
    ordered = {a: gold[a] for a in tree.addresses()}
    return H2slExample(path=path, instruction=ins.get("text"), world=world, types=types, tree=tree, gold=ordered)


def read_corpus(directory: str | Path) -> list[H2slExample]:
    """Every ``example_*.xml`` of a directory, in name order."""
    directory = Path(directory)
    if not directory.is_dir():
        raise H2slFormatError(directory, "directory", "not a directory")
    files = sorted(directory.glob("example_*.xml"))
    if not files:
        raise H2slFormatError(directory, "directory", "no example_*.xml files")
    return [read_example(f) for f in files]
