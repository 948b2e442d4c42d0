"""Reference semantics on top of the SG model: one object for "the X", a question when the words fit several.

The SG model (a DCG) grounds every phrase of an instruction in a world model; this module reads those
groundings the way determiners mean them (ARCHITECTURE.md, "Task symbols"), identically on Υ and Υ*:

- a singular definite ("the cup", "the cup that is near the ball", "the leftmost white cup") must ground to
  exactly one object: none -> status ``nothing`` with a message naming the phrase; several -> status
  ``ambiguous`` with the candidate ids and a clarifying question;
- a plural ("the red cubes") or "all the Xs" grounds to every match, at least one;
- a ``place`` has exactly one landmark (its PP's NP is a singular definite);
- no constraint is emitted unless every object phrase resolves, and then only constraints whose objects are
  the referents of the phrases they come from.

What a phrase is (an object phrase, its number, its noun) is read from the parse alone: the determiner, the
POS tags and the region words of the guide's lexicon. Nothing here reads a scene's ground truth or calls the
gold annotator.

The clarifying question offers, for each candidate, the shortest description built from what the world model
perceived of it (its colour, its extreme position among the candidates, its region) that *the SG model itself*
grounds to exactly that candidate in the same world model; a description is offered only after that check, so
every alternative parses and grounds uniquely. A candidate for which no checked description exists is named
by id.

Within one instruction, and across a conversation (`lpmtool.conversation`):

- a pronoun's copy of its antecedent (`lpmtool.language.canonical`, `links`) refers to what the antecedent
  refers to; a phrase the conversation has already resolved (`fixed`: an answer, the last referent) keeps it;
- a singular definite that fits several objects, among them the one an earlier command of the same instruction
  moved, means that one ("pick up the green cube on your right and put the green cube near the soccer ball":
  the cube just picked up, as a person means it);
- a ``put`` into a region ("put the soccer ball in the middle") is ``constraint:place(<id>,<in|on>,region:<r>)``
  for each of its referents (the target's objects are the SG model's; the region is the phrase's words);
- ``nothing`` says why: the phrase, and for a relation the nearest miss with its figure ("the red gear is
  17.5 cm from the bleach cleanser; near means centres within 16 cm");
- an ordinal or a relational superlative (the root's `selections`, `lpmtool.language.canonical`) picks one of
  the objects its words ground to, from their perceived positions: "the second cube from the left" is the second
  of the SG model's cubes by +y (the robot's left) from the largest, "the third gear" counts from the left too;
  "the cube closest to the cup" is the cube of the inner NP ("the cube") whose centre is nearest the landmark's
  on the table plane. Fewer objects than the ordinal, or no position, is ``nothing`` saying so. The commands of
  such an instruction get their constraints from the parse and the referents (a pick per target, a place per
  target and its one landmark), since the SG model grounded the canonical words ("the cube near the cup"), not
  the choice.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

from lpmtool.language import Phrase
from lpmtool.language.words import NEAR_M, REGIONS
from lpmtool.symbols import parse_task_symbol
from lpmtool.world_model import WorldModel

#: What each reference status means for the caller; exactly these three.
STATUSES = ("grounded", "ambiguous", "nothing")
#: Positional superlatives tried in clarifications, with the world-model axis and the sign of the extreme.
_EXTREMES = (("leftmost", 1, +1), ("rightmost", 1, -1), ("nearest", 0, -1), ("farthest", 0, +1))
_REGION_PHRASES = {"left": "on your left", "right": "on your right", "center": "in the middle"}
#: Properties a description word needs, by what the word is (for "the world model lacks ..." messages).
_NEEDS = {"JJ": ("color", "colour"), "JJS": ("position", "position")}


@dataclass(frozen=True)
class ObjectPhrase:
    """An NP that refers to objects: its address, words, number and the noun said (for questions)."""

    address: str
    text: str
    number: str  # "one" (the + singular) | "every" (plural, or all + plural)
    noun: str  # "cup", "chips can", "object", "cubes"
    depth: int  # nesting depth in the tree (deeper = a landmark inside another phrase)
    tags: tuple[str, ...] = ()


@dataclass
class Resolution:
    """What the instruction's object phrases resolved to in one world model."""

    status: str  # grounded | ambiguous | nothing
    constraints: list[str]
    message: str | None = None
    candidates: list[str] = field(default_factory=list)
    clarification: str | None = None
    alternatives: dict[str, str] = field(default_factory=dict)  # candidate id -> its checked description
    phrase: str | None = None  # the phrase that is ambiguous or matches nothing
    address: str | None = None  # ... and its address
    referents: dict[str, list[str]] = field(default_factory=dict)  # NP address -> object ids


def _is_region(p: Phrase) -> bool:
    words = tuple(w for w, _ in p.words)
    return not p.children and len(words) == 2 and words in REGIONS


def _leaf_np(p: Phrase) -> Phrase:
    """The NP whose words carry the noun: the first NP child down ``NP -> NP PP | NP SBAR | DT NP``."""
    while p.children and p.children[0].type == "NP":
        p = p.children[0]
    return p


def object_phrases(phrases: Phrase) -> list[ObjectPhrase]:
    """The maximal object NPs (not the inner NP of ``NP -> NP PP | NP SBAR | DT NP``, not a region)."""
    inner = {c.address for p in phrases.walk() if p.type == "NP" for c in p.children if c.type == "NP"}
    out = []

    def visit(p: Phrase, depth: int) -> None:
        if p.type == "NP" and p.address not in inner and not _is_region(_leaf_np(p)):
            leaf = _leaf_np(p)
            tags = tuple(t for _, t in leaf.words)
            nouns = [w for w, t in leaf.words if t in ("NN", "NNS")]
            plural = tags[-1] == "NNS" if tags else False
            every = plural or any(w == "all" for w, _ in p.words)
            out.append(ObjectPhrase(p.address, p.text, "every" if every else "one", " ".join(nouns), depth, tags))
        for c in p.children:
            visit(c, depth + 1)

    visit(phrases, 0)
    return out


def _objects(symbols: Sequence[str]) -> list[str]:
    return [s.split(":", 1)[1] for s in symbols if s.startswith("object:")]


def _article(noun: str) -> str:
    return ("an " if noun[:1] in "aeiou" else "a ") + noun


def _lacks(op: ObjectPhrase, phrases: Phrase, world_model: WorldModel) -> str | None:
    """What the world model did not compute that this phrase's words need (None = nothing missing)."""
    p = phrases.find(op.address)
    needs: list[tuple[str, str]] = []
    leaf = _leaf_np(p)
    for _, tag in leaf.words:
        if tag in _NEEDS:
            needs.append(_NEEDS[tag])
    if any(c.type in ("PP", "SBAR") for c in p.walk() if c is not p):
        needs.append(("position", "position"))
    out = []
    for key, name in dict.fromkeys(needs):
        missing = [o.id for o in world_model.objects if not o.has(key)]
        if missing:
            out.append(f"the {name} of {', '.join(missing)}")
    if not out:
        return None
    return f"the world model lacks {' and '.join(out)}, which {op.text!r} needs"


def resolve(phrases: Phrase, nodes: dict[str, list[str]], root_constraints: Sequence[str],
            world_model: WorldModel, *, describe: Callable[[str], list[str]] | None = None,
            links: dict[str, str | None] | None = None, fixed: dict[str, list[str]] | None = None) -> Resolution:
    """Read the SG groundings `nodes` under the reference semantics of the module docstring.

    `describe(text)` grounds a candidate description (an NP's words) in the same world model and returns
    the object ids it refers to; it is what checks a clarification's alternatives. Without it no question is
    asked (the candidates are still listed). `links`: a pronoun copy's address -> its antecedent's (None: the
    conversation's, whose objects are in `fixed`); `fixed`: object phrase address -> the objects it refers to,
    already decided (an answer to a question, the last referent).
    """
    ops = object_phrases(phrases)
    links, fixed = dict(links or {}), dict(fixed or {})
    referents = {op.address: _objects(nodes.get(op.address, [])) for op in ops}
    referents.update({a: list(ids) for a, ids in fixed.items() if a in referents})
    selected = _apply_selections(phrases, nodes, referents, fixed, world_model)
    if isinstance(selected, Resolution):
        return selected
    _follow_antecedents(phrases, ops, referents, links, fixed)
    settled = set(fixed) | set(links) | selected
    # deepest first: a landmark that matches nothing explains why its head matches nothing too
    for op in sorted(ops, key=lambda o: -o.depth):
        if not referents[op.address]:
            leaf = _leaf_np(phrases.find(op.address))
            simple = op.address == leaf.address and all(t != "JJS" for _, t in leaf.words)
            what = (f"nothing in the world model is {_article(' '.join(w for w, t in leaf.words if t != 'DT'))}"
                    if simple and op.number == "one" else f"nothing in the world model matches {op.text!r}")
            lacks = _lacks(op, phrases, world_model)
            miss = None if lacks else nearest_miss(phrases.find(op.address), nodes, world_model)
            return Resolution("nothing", [], "; ".join(x for x in (what, lacks, miss) if x), phrase=op.text,
                              referents=referents)
    for op in sorted(ops, key=lambda o: -o.depth):
        found = referents[op.address]
        if op.number == "one" and len(found) > 1 and op.address not in settled:
            res = Resolution("ambiguous", [], phrase=op.text, candidates=list(found), referents=referents,
                             address=op.address)
            lacks = _lacks(op, phrases, world_model)
            res.alternatives = _alternatives(op, phrases, found, world_model, describe) if describe else {}
            res.clarification = _question(op, found, res.alternatives, _unrecognised(found, world_model))
            res.message = f"{op.text!r} fits {len(found)} objects ({', '.join(found)})" + (f"; {lacks}" if lacks else "")
            return res
    allowed = {i for ids in referents.values() for i in ids}
    kept = [c for c in root_constraints if set(parse_task_symbol(c).objects) <= allowed]
    if phrases.selections:
        kept = _parse_constraints(phrases, ops, referents)
    region_places = _region_places(phrases, ops, referents)
    if region_places is not None:
        if isinstance(region_places, str):
            return Resolution("nothing", [], region_places, referents=referents)
        kept = list(dict.fromkeys(kept + region_places))
    commands = _commands(phrases, ops)
    for command in commands:
        if command[2] in settled and not _of_command(kept, command, referents):
            # a referent decided here (an answer, a pronoun, an earlier command's object), not by the SG, whose
            # root has no constraint for it: the command's constraints from the parse
            kept = list(dict.fromkeys(kept + _parse_constraints(phrases, ops, referents, [command])))
    if not kept:
        return Resolution("nothing", [], "the grounding model found no planning constraint for these referents",
                          referents=referents)
    for command in commands:
        if not _of_command(kept, command, referents):
            # a command without its constraint: say so rather than answer half of the instruction
            vp, verb, _ = command
            return Resolution("nothing", [], f"the grounding model found no {verb} constraint for {vp.text!r}",
                              phrase=vp.text, referents=referents)
    return Resolution("grounded", kept, referents=referents)


def _of_command(constraints: list[str], command: tuple[Phrase, str, str], referents: dict[str, list[str]]
                ) -> list[str]:
    """The constraints of one command: its verb's, on one of its target's referents."""
    _, verb, target = command
    return [c for c in constraints if _verb(c) == verb and parse_task_symbol(c).args[0] in referents.get(target, [])]


def _apply_selections(phrases: Phrase, nodes: dict[str, list[str]], referents: dict[str, list[str]],
                      fixed: dict[str, list[str]], world_model: WorldModel) -> set[str] | Resolution:
    """Each selection's object among its words' objects (module docstring), into `referents`; the addresses
    decided (settled: no question about them), or the ``nothing`` that says why one cannot be chosen."""
    objs = {o.id: o for o in world_model.objects}

    def xy(i: str) -> tuple[float, float] | None:
        o = objs.get(i)
        return None if o is None or not o.has("position") else tuple(float(v) for v in o.get("position")[:2])

    done: set[str] = set()
    for address, sel in phrases.selections.items():
        if address not in referents or address in fixed:
            continue
        if sel.kind == "ordinal":
            found = referents[address]
            noun = phrases.find(address).text
        else:
            found = _objects(nodes.get(sel.inner, []))
            noun = phrases.find(sel.inner).text
            landmarks = referents.get(sel.landmark, [])
            if len(landmarks) != 1:
                referents[address] = found  # the landmark's own question (or its nothing) comes first
                continue
            found = [i for i in found if i != landmarks[0]]
        if not found and sel.kind == "ordinal":
            continue  # nothing matches the words: said as for any phrase
        if not found:
            return Resolution("nothing", [], f"nothing in the world model is {noun!r} (other than the landmark), "
                              f"which {sel.text!r} needs", phrase=sel.text, referents=referents)
        unplaced = [i for i in found if xy(i) is None]
        if unplaced:
            return Resolution("nothing", [], f"{sel.text!r} needs the position of {', '.join(unplaced)}, which the "
                              "world model lacks", phrase=sel.text, referents=referents)
        if sel.kind == "ordinal":
            order = sorted(found, key=lambda i: (-xy(i)[1] if sel.side == "left" else xy(i)[1], i))
            if sel.index > len(order):
                fit = "object fits" if len(order) == 1 else "objects fit"
                return Resolution("nothing", [], f"{sel.text!r}: {len(order)} {fit} {phrases.find(address).text!r} "
                                  f"({', '.join(order)}), not {sel.index}", phrase=sel.text, referents=referents)
            referents[address] = [order[sel.index - 1]]
        else:
            lx, ly = xy(landmarks[0]) or (float("nan"), float("nan"))
            dist = {i: ((xy(i)[0] - lx) ** 2 + (xy(i)[1] - ly) ** 2) ** 0.5 for i in found}
            sign = 1 if sel.kind == "closest" else -1
            referents[address] = [min(found, key=lambda i: (sign * dist[i], i))]
        done.add(address)
    return done


def _parse_constraints(phrases: Phrase, ops: list[ObjectPhrase], referents: dict[str, list[str]],
                       commands: list[tuple[Phrase, str, str]] | None = None) -> list[str]:
    """The constraints of the commands (default: every command) from the parse and the referents: a pick per
    target; a place per target and its landmark (one, other than the target), with the preposition said; a put
    into a region is `_region_places`'."""
    addresses = {o.address for o in ops}
    out: list[str] = []
    for vp, verb, target in commands if commands is not None else _commands(phrases, ops):
        if verb == "pick":
            out += [f"constraint:pick({i})" for i in referents.get(target, [])]
            continue
        pp = next((c for c in vp.children if c.type == "PP"), None)
        landmark = next((c.address for c in pp.children if c.address in addresses), None) if pp else None
        if landmark is None or not pp.words:
            continue
        lms = referents.get(landmark, [])
        out += [f"constraint:place({i},{pp.words[0][0]},{lms[0]})" for i in referents.get(target, [])
                if len(lms) == 1 and i != lms[0]]
    return list(dict.fromkeys(out))


def _verb(constraint: str) -> str:
    return "place" if constraint.startswith("constraint:place(") else parse_task_symbol(constraint).value


def _follow_antecedents(phrases: Phrase, ops: list[ObjectPhrase], referents: dict[str, list[str]],
                        links: dict[str, str | None], fixed: dict[str, list[str]]) -> None:
    """Pronoun copies take their antecedent's objects; an ambiguous singular definite that fits the one object
    an earlier command moved takes that object (an anaphoric definite), recorded in `links`."""
    for copy, source in links.items():
        if source is not None and copy in referents and source in referents:
            referents[copy] = list(referents[source])
    by_address = {o.address: o for o in ops}
    moved: list[str] = []  # the single referents of the commands said so far
    for _, _, target in _commands(phrases, ops):
        op = by_address[target]
        found = referents.get(target, [])
        if (op.number == "one" and len(found) > 1 and target not in links and target not in fixed):
            earlier = [m for m in moved if m in found]
            if len(earlier) == 1:
                referents[target] = earlier
                links[target] = "earlier command"  # (settled: no question for it)
        if len(referents.get(target, [])) == 1:
            moved.append(referents[target][0])


def _region_places(phrases: Phrase, ops: list[ObjectPhrase], referents: dict[str, list[str]]
                   ) -> list[str] | str | None:
    """The place-at-a-region constraints of the commands that put into a region (None: there is none; a
    string: why such a command has no meaning)."""
    addresses = {o.address for o in ops}
    out: list[str] = []
    for p in phrases.walk():
        words = [w for w, _ in p.words]
        if p.type != "VP" or words[:1] != ["put"] or len(p.children) != 2 or p.children[1].type != "PP":
            continue
        pp = p.children[1]
        inner = next((c for c in pp.children if c.type == "NP"), None)
        if inner is None or not _is_region(inner):
            continue
        relation = pp.words[0][0] if pp.words else ""
        if relation not in ("in", "on"):
            return (f"{pp.text!r}: a put's destination must be an object or a region said with 'in' or 'on' "
                    "('in the middle', 'on your left')")
        region = REGIONS[tuple(w for w, _ in inner.words)]  # type: ignore[index]
        target = p.children[0].address
        if target not in addresses:
            return f"{p.text!r}: a put's object must be an object phrase"
        out += [f"constraint:place({i},{relation},region:{region})" for i in referents.get(target, [])]
    return out or None


def nearest_miss(p: Phrase, nodes: dict[str, list[str]], world_model: WorldModel) -> str | None:
    """Why an object phrase with a relation matched nothing: the head's objects that come closest, with the
    figure ("the red gear is 17.5 cm from the bleach cleanser; near means centres within 16 cm")."""
    if p.type != "NP" or len(p.children) != 2 or p.children[0].type != "NP":
        return None
    head, rel = p.children
    while rel.type in ("SBAR", "S") or (rel.type == "VP" and len(rel.children) == 1):
        rel = rel.children[-1]
    if rel.type != "PP" or not rel.words:
        return None
    relation = rel.words[0][0]
    heads = _objects(nodes.get(head.address, []))
    if not heads:
        return f"nothing in the world model is {head.text!r} to begin with"
    landmark = next((c for c in rel.children if c.type == "NP"), None)
    if landmark is None:
        return None
    objs = {o.id: o for o in world_model.objects}
    if _is_region(_leaf_np(landmark)):
        where = {o: objs[o].get("region") for o in heads if o in objs}
        said = ", ".join(f"{o} is {_REGION_PHRASES.get(r, 'in no region perceived')}" for o, r in where.items())
        return f"{head.text!r}: {said}" if said else None
    lms = _objects(nodes.get(landmark.address, []))
    if not lms:
        return None

    def xy(o: str):
        ob = objs.get(o)
        return None if ob is None or not ob.has("position") else ob.get("position")[:2]

    pairs = [(float(((xy(a)[0] - xy(b)[0]) ** 2 + (xy(a)[1] - xy(b)[1]) ** 2) ** 0.5), a, b)
             for a in heads for b in lms if a != b and xy(a) is not None and xy(b) is not None]
    if not pairs:
        return None
    d, a, b = min(pairs)
    names = f"{head.text} ({a})" if len(heads) > 1 else head.text
    if relation == "near":
        return (f"{names} is {d * 100:.1f} cm from {landmark.text} ({b}); "
                f"near means centres within {NEAR_M * 100:.0f} cm")
    return f"{names} is not {relation} {landmark.text} (its centre is {d * 100:.1f} cm from {b}'s)"


def _commands(phrases: Phrase, ops: list[ObjectPhrase]) -> list[tuple[Phrase, str, str]]:
    """(command VP, ``pick`` | ``place``, the address of the object phrase it moves) for each command."""
    addresses = {o.address for o in ops}
    out = []
    for p in phrases.walk():
        words = [w for w, _ in p.words]
        if p.type != "VP" or words[:1] not in (["pick"], ["put"]):
            continue
        target = next((c.address for c in p.children if c.address in addresses), None)
        if target is not None:
            out.append((p, "pick" if words[0] == "pick" else "place", target))
    return out


# -- clarifying questions --------------------------------------------------------------------------------

def _noun_words(op: ObjectPhrase, phrases: Phrase) -> tuple[str | None, str]:
    """(colour said, noun said) of the phrase's head: "the leftmost white cup" -> ("white", "cup")."""
    leaf = _leaf_np(phrases.find(op.address))
    color = next((w for w, t in leaf.words if t == "JJ"), None)
    noun = " ".join(w for w, t in leaf.words if t in ("NN", "NNS"))
    return color, noun


def _proposals(cid: str, noun: str, said_color: str | None, cands: list[str], wm: WorldModel) -> list[str]:
    """Descriptions of candidate `cid` from its perceived properties, simplest first.

    The colour said is kept (the person's own words); without one, the candidate's perceived colour is
    tried alone first, then with a superlative or a region.
    """
    objs = {o.id: o for o in wm.objects}
    me = objs[cid]
    own = me.get("color")
    colors: list[str | None] = [said_color] if said_color else ([None, own] if own else [None])
    out = [f"the {own} {noun}"] if own and not said_color else []
    positioned = [objs[c] for c in cands if objs[c].has("position")]
    if me.has("position") and len(positioned) == len(cands):
        for word, axis, sign in _EXTREMES:
            best = max(positioned, key=lambda o: sign * float(o.get("position")[axis]))
            if best.id == cid:
                out += [f"the {word} {c} {noun}" if c else f"the {word} {noun}" for c in colors]
    region = me.get("region")
    if region in _REGION_PHRASES:
        out += [f"the {c} {noun} {_REGION_PHRASES[region]}" if c else f"the {noun} {_REGION_PHRASES[region]}"
                for c in colors]
    return list(dict.fromkeys(out))


def _alternatives(op: ObjectPhrase, phrases: Phrase, cands: list[str], wm: WorldModel,
                  describe: Callable[[str], list[str]]) -> dict[str, str]:
    said_color, noun = _noun_words(op, phrases)
    noun = noun or "object"
    out: dict[str, str] = {}
    for cid in cands:
        for text in _proposals(cid, noun, said_color, cands, wm):
            try:
                if describe(text) == [cid]:
                    out[cid] = text
                    break
            except Exception:  # a proposal that does not parse is simply not offered
                continue
    return out


def _unrecognised(cands: list[str], wm: WorldModel) -> list[str]:
    """The candidates perception labelled ``other``: no catalogue model explained their points (or the label was
    not computed as a kind), so what they are is not known."""
    labels = {o.id: o.get("label") for o in wm.objects if o.has("label")}
    return [c for c in cands if labels.get(c) == "other"]


def _question(op: ObjectPhrase, cands: list[str], alternatives: dict[str, str],
              unrecognised: list[str] | None = None) -> str:
    said = [alternatives[c] for c in cands if c in alternatives]
    unnamed = [c for c in cands if c not in alternatives]
    noun = op.noun or "object"
    unknown = [c for c in unnamed if c in (unrecognised or ())]
    known = [c for c in unnamed if c not in unknown]
    why = (f"{', '.join(unknown)} {'is' if len(unknown) == 1 else 'are'} not an object I recognise"
           if unknown else "")
    if not said:
        if unknown and not known:
            return f"which {noun} do you mean? '{op.text}' fits {', '.join(cands)}, and {why}"
        return f"which {noun} do you mean? '{op.text}' fits {', '.join(cands)} and I cannot tell them apart in words"
    listed = said[0] if len(said) == 1 else ", ".join(said[:-1]) + " or " + said[-1]
    notes = [f"I cannot describe {', '.join(known)} uniquely"] if known else []
    notes += [why] if why else []
    tail = f" ({'; '.join(notes)})" if notes else ""
    return f"which {noun}: {listed}?{tail}"
