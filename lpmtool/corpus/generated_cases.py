"""What a generated instruction is, and how its cases are made: `GeneratedInstruction`, its construction types
(`construction_types`, `surface_types`, `primary_type`, the held-out ones `HELD_OUT`), its lenient gold nodes, and
the reference, modified-reference, extension and surface-variant cases made from a scene's ground truth (the
module docstring of `lpmtool.corpus.generated`, which builds and caches the corpora from them and re-exports
these names).
"""

from __future__ import annotations

import random
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from lpmtool.corpus.records import RootGroundings
from lpmtool.language import Phrase, parse_phrases

#: Construction types the benchmark holds out of training (whole types unseen); the last eight are the extended
#: grammar's (the surface ones and the three that choose among their words' objects -- relational superlatives,
#: ordinals, "them" -- are never in training: only the bench corpus says them).
HELD_OUT = ("region_in_relative", "superlative_in_relative", "plural_kind_region", "bare_box",
            "two_step_relative", "relational_superlative", "ordinal", "plural_pronoun", "plural_new_noun",
            "bare_noun", "synonym", "pronoun", "no_determiner")
#: Reference cases whose singular definite has a modifier (a region, "that is" + a region, "near" + a unique
#: landmark), and the bare "the object" with one ("pick up the object in the middle" with five objects there:
#: ambiguous; with one: grounded). Made after the cases above, from their own seed, so those stay as they were.
MODIFIED_REFERENCE_CASES = {"train": {"nothing": 1, "ambiguous": 2, "grounded": 1},
                            "bench": {"nothing": 1, "ambiguous": 2, "grounded": 1},
                            "piles": {"nothing": 1, "ambiguous": 2, "grounded": 1}}


@dataclass
class GeneratedInstruction(RootGroundings):
    """One generated instruction with its gold node maps (true object ids of its scene)."""

    id: str
    scene: str
    spec: Path
    text: str
    perceptual: dict[str, list[str]]
    task: dict[str, list[str]]
    status: str = "grounded"  # grounded | ambiguous | nothing: what the reference semantics should say
    template: str = ""
    types: tuple[str, ...] = ()
    _phrases: Phrase | None = field(default=None, repr=False)

    @property
    def phrases(self) -> Phrase:
        if self._phrases is None:
            self._phrases = parse_phrases(self.text, "extended")
        return self._phrases

    def to_json(self) -> dict[str, Any]:
        return {"id": self.id, "scene": self.scene, "text": self.text, "perceptual": self.perceptual,
                "task": self.task, "status": self.status, "template": self.template, "types": list(self.types)}


# -- construction types ------------------------------------------------------------------------------------

def construction_types(phrases: Phrase) -> tuple[str, ...]:
    """The constructions an instruction uses, read from its parse (sorted names). The surface ones of the
    extended grammar (synonym, pronoun, no_determiner) are read from the text (`surface_types`)."""
    from lpmtool.corpus.guide import EXTENDED_NOUNS, REGIONS
    from lpmtool.language import default_grammar

    paper_words = default_grammar().lexicon

    out: set[str] = set()

    def region_np(p: Phrase) -> bool:
        return p.type == "NP" and not p.children and tuple(w for w, _ in p.words) in REGIONS

    def inside(p: Phrase, kind: str) -> list[Phrase]:
        return [q for q in p.walk() if q.type == kind]

    for p in phrases.walk():
        tags = [t for _, t in p.words]
        words = [w for w, _ in p.words]
        if p.type == "SBAR":
            out.add("relative")
            if any(region_np(q) for q in p.walk()):
                out.add("region_in_relative")
            if any("JJS" in [t for _, t in q.words] for q in p.walk()):
                out.add("superlative_in_relative")
        if p.type == "NP" and not p.children:
            if "JJS" in tags:
                out.add("superlative")
            if words[-1:] == ["box"] and len([t for t in tags if t in ("NN", "NNS")]) == 1:
                out.add("bare_box")
            if tags[-1:] == ["NNS"]:
                out.add("plural")
            if any(t == "NNS" and w not in paper_words for w, t in p.words):
                out.add("plural_new_noun")
            noun = tuple(w for w, t in p.words if t in ("NN", "NNS"))
            if noun in EXTENDED_NOUNS and not EXTENDED_NOUNS[noun][2]:
                out.add("bare_noun")
        if p.type == "NP" and p.children and p.children[0].type == "NP":
            pp = [c for c in p.children if c.type == "PP"]
            if pp and any(region_np(q) for q in pp[0].walk()):
                out.add("region")
                head = p.children[0]
                while head.children and head.children[0].type == "NP":
                    head = head.children[0]
                nouns = [w for w, t in head.words if t == "NNS"]
                if nouns and nouns != ["objects"]:
                    out.add("plural_kind_region")
            elif pp:
                out.add("near_np")
        if p.type == "VP" and p.words and p.words[0][0] == "put":
            out.add("place")
        if p.type == "VP" and [w for w, _ in p.words] == ["and"]:
            out.add("two_step")
            if inside(p.children[0], "SBAR"):
                out.add("two_step_relative")
    return tuple(sorted(out))


def surface_types(text: str) -> tuple[str, ...]:
    """The extended grammar's surface constructions in `text`: a synonym of a paper word, a pronoun, a
    missing determiner (sorted names)."""
    from lpmtool.language import default_grammar, grammar, parse_tokens, tokenize
    from lpmtool.language.canonical import rewrites

    g = grammar("extended")
    tokens = tokenize(text, g.lexicon, g.multiword)
    rw = rewrites()
    out: set[str] = set()
    if any(t in rw.pick_verbs or any(t in m for m in rw.words.values()) for t in tokens):
        out.add("synonym")
    if any(t in rw.pronouns and t != "them" for t in tokens):
        out.add("pronoun")
    if "them" in tokens:
        out.add("plural_pronoun")
    if any(t in rw.relational for t in tokens):
        out.add("relational_superlative")
    if any(t in rw.ordinals for t in tokens):
        out.add("ordinal")
    if all(t in default_grammar().lexicon for t in tokens):
        try:
            parse_tokens(tokens, "paper")
        except Exception:  # paper words that do not parse: a determiner left out
            out.add("no_determiner")
    elif _needs_determiners(tokens, g):
        out.add("no_determiner")
    return tuple(sorted(out))


def _needs_determiners(tokens: list[str], g: Any) -> bool:
    from lpmtool.language.parse import all_parses, command_spans

    return any(span and not all_parses(span, g.with_determiners) for span in command_spans(tokens, g))


def primary_type(types: Sequence[str], status: str = "grounded", template: str = "") -> str:
    """The one type an instruction is reported under: its reference status if not grounded (a modified
    reference case, `MODIFIED_REFERENCE_CASES`, under its own: ``reference:ambiguous+modifier``), else its
    first held-out type, else the most specific seen one."""
    if status != "grounded":
        return f"reference:{status}" + ("+modifier" if template.startswith("reference_modified") else "")
    for t in HELD_OUT:
        if t in types:
            return t
    for t in ("relative", "two_step", "region", "near_np", "plural", "superlative", "place"):
        if t in types:
            return f"seen:{t}"
    return "seen:simple"


# -- reference cases ---------------------------------------------------------------------------------------

def lenient_task_nodes(phrases: Phrase, views: Sequence[Any], meanings: dict[str, Any]) -> dict[str, list[str]]:
    """Γ^S of an instruction whose references do not all resolve, as the SG model should ground it: every object
    phrase grounds to what its words match (none, or several for a singular) and every command to one constraint
    per match, as for a plural; the reference semantics (`lpmtool.reference`), not the SG, then says that "the
    cup" fits two cups. (Teaching the SG an empty root instead made it drop constraints it should keep.)"""
    from lpmtool.corpus.meaning import Description, Pick, Place, Region, Relation
    from lpmtool.corpus.resolve import Unresolved, matches

    def found(d: Description) -> list[Any]:
        try:
            return matches(d, views)
        except Unresolved:
            return []

    def constraints(actions: Sequence[Any]) -> list[str]:
        cs: list[str] = []
        for a in actions:
            if isinstance(a, Pick):
                cs += [f"constraint:pick({v.id})" for v in found(a.target)]
            elif isinstance(a, Place):
                cs += [f"constraint:place({v.id},{a.relation},{lm.id})" for v in found(a.target)
                       for lm in found(a.landmark) if lm.id != v.id]
        return list(dict.fromkeys(cs))

    out: dict[str, list[str]] = {}
    for p in phrases.walk():
        m = meanings[p.address]
        try:
            if isinstance(m, Region):
                out[p.address] = [f"region:{m.value}"]
            elif isinstance(m, Relation):
                lm = m.landmark
                ground = ([f"region:{lm.value}"] if isinstance(lm, Region)
                          else [f"object:{v.id}" for v in matches(lm, views)])
                out[p.address] = ground + [f"relation:{m.relation}"]
            elif isinstance(m, Description):
                out[p.address] = [f"object:{v.id}" for v in matches(m, views)]
            elif isinstance(m, tuple):
                out[p.address] = constraints(m)
            else:
                out[p.address] = []
        except Unresolved:
            out[p.address] = []
    return {a: out[a] for a in phrases.addresses()}


def _reference_cases(objects: Sequence[Any], rng: random.Random, seen: set[str], wanted: dict[str, int]
                     ) -> list[tuple[str, str, dict, dict]]:
    """(text, status, perceptual nodes, task nodes) of absent and ambiguous singular definites in a scene."""
    from lpmtool.corpus.annotator import perceptual_nodes
    from lpmtool.corpus.guide import NOUNS
    from lpmtool.corpus.meaning import interpret
    from lpmtool.corpus.resolve import Unresolved, matches, referents, views_of
    from lpmtool.errors import BadInput
    from lpmtool.symbols.vocabulary import COLORS

    views = views_of(objects)
    singular = [n for n, (_, _, plural) in NOUNS.items() if not plural and n != ("object",)]
    nps = [("the", *n) for n in singular] + [("the", c, *n) for n in singular if len(n) == 1 for c in COLORS]
    rng.shuffle(nps)
    found: dict[str, list[tuple[str, str, dict, dict]]] = {"nothing": [], "ambiguous": []}
    unique = []
    for np_ in nps:
        text = " ".join(("pick", "up", *np_))
        try:
            phrases = parse_phrases(text)
            meanings = interpret(phrases)
        except BadInput:
            continue
        target = meanings["/"][0].target
        n = len(matches(target, views))
        status = "nothing" if n == 0 else "ambiguous" if n > 1 else None
        if status is None:
            unique.append(np_)
            continue
        if text in seen or len(found[status]) >= wanted[status]:
            continue
        found[status].append((text, status, perceptual_nodes(phrases, meanings),
                              lenient_task_nodes(phrases, views, meanings)))
    # a place whose landmark is ambiguous or absent: "put <a unique object> in the cup" with two cups / none
    if unique and rng.random() < 0.5:
        for status in ("ambiguous", "nothing"):
            for np_ in nps:
                text = " ".join(("put", *rng.choice(unique), "near", *np_))
                try:
                    phrases = parse_phrases(text)
                    meanings = interpret(phrases)
                    lm = meanings["/"][0].landmark
                    referents(meanings["/"][0].target, views)
                except (BadInput, Unresolved):
                    continue
                n = len(matches(lm, views))
                if (status == "nothing") != (n == 0) or (status == "ambiguous" and n < 2) or text in seen:
                    continue
                found[status].append((text, status, perceptual_nodes(phrases, meanings),
                                      lenient_task_nodes(phrases, views, meanings)))
                break
    return found["nothing"] + found["ambiguous"]


def _extension_cases(objects: Sequence[Any], rng: random.Random, seen: set[str], wanted: dict[str, int]
                     ) -> list[tuple[str, str, dict, dict]]:
    """(text, status, perceptual nodes, task nodes) of grounded instructions with the extended grammar's nouns:
    plurals of the new nouns (at least two matches; "all" half the time, a colour when it still fits two) and
    bare heads that fit one object ("pick up the bottle"; "put <a unique object> near the can")."""
    from lpmtool.corpus.annotator import annotate
    from lpmtool.corpus.guide import EXTENDED_NOUNS
    from lpmtool.corpus.meaning import interpret
    from lpmtool.corpus.resolve import Unresolved, matches, views_of
    from lpmtool.errors import BadInput

    views = views_of(objects)
    out: list[tuple[str, str, dict, dict]] = []

    def add(text: str) -> bool:
        if text in seen:
            return False
        try:
            phrases = parse_phrases(text, "extended")
            ann = annotate(phrases, views)
        except (BadInput, Unresolved):
            return False
        seen.add(text)
        out.append((text, "grounded", ann.perceptual, ann.task))
        return True

    def fits(words: tuple[str, ...]) -> list[Any]:
        try:
            return matches(interpret(parse_phrases(" ".join(("pick", "up", "the", *words)), "extended"))["/"][0].target,
                           views)
        except (BadInput, Unresolved):
            return []

    plurals = [n for n, (_, _, plural) in EXTENDED_NOUNS.items() if plural]
    bare = [n for n, (_, _, plural) in EXTENDED_NOUNS.items() if not plural]
    rng.shuffle(plurals)
    rng.shuffle(bare)
    made = 0
    for noun in plurals:
        found = fits(noun)
        if made >= wanted["plural"] or len(found) < 2:
            continue
        colors = sorted({v.color for v in found if v.color})
        color = rng.choice(colors) if colors and rng.random() < 0.5 else None
        words = ("the", color, *noun) if color and sum(v.color == color for v in found) >= 2 else ("the", *noun)
        det = ("all",) if rng.random() < 0.5 else ()
        made += add(" ".join(("pick", "up", *det, *words)))
    made = 0
    unique = [n for n in bare if len(fits(n)) == 1]
    for noun in unique:
        if made >= wanted["bare"]:
            break
        if rng.random() < 0.5:
            made += add(" ".join(("pick", "up", "the", *noun)))
        else:
            me = fits(noun)[0]
            others = [v for v in views if v.id != me.id and v.color and len(fits((v.color, v.label or ""))) == 1]
            if others:
                other = rng.choice(others)
                made += add(f"put the {other.color} {other.label} near the {' '.join(noun)}".replace("_", " "))
    return out


def _selection_cases(objects: Sequence[Any], rng: random.Random, seen: set[str], wanted: dict[str, int]
                     ) -> list[tuple[str, str, dict, dict]]:
    """(text, status, perceptual nodes, task nodes) of grounded instructions that choose one object among those
    their words fit (bench only: the models read their canonical words, `lpmtool.language.canonical`, and the
    reference semantics choose): ordinals ("pick up the second cube from the left", "the third gear"),
    relational superlatives ("pick up the cube closest to the white cup", "put the ball farthest from the can
    near the crackers box", "the ball closest to you"), and "them" for an earlier plural ("pick up the red cubes
    and put them near the bleach cleanser"). Each passes the generator's margins (`generate.robust`), so that
    perception's noise does not change the answer."""
    from lpmtool.corpus.annotator import annotate
    from lpmtool.corpus.generate import _Scene, robust
    from lpmtool.corpus.guide import NOUNS
    from lpmtool.corpus.meaning import interpret
    from lpmtool.corpus.resolve import Unresolved, matches, views_of
    from lpmtool.errors import BadInput

    views = views_of(objects)
    scene = _Scene("", objects, 0.0)
    out: list[tuple[str, str, dict, dict]] = []
    made = dict.fromkeys(wanted, 0)

    def fits(words: tuple[str, ...]) -> list[Any]:
        try:
            return matches(interpret(parse_phrases(" ".join(("pick", "up", "the", *words))))["/"][0].target, views)
        except (BadInput, Unresolved):
            return []

    def add(kind: str, text: str) -> None:
        if made[kind] >= wanted[kind] or text in seen:
            return
        try:
            phrases = parse_phrases(text, "extended")
            ann = annotate(phrases, views)
            if robust(interpret(phrases)["/"], scene) is not None:
                return
        except (BadInput, Unresolved):
            return
        seen.add(text)
        made[kind] += 1
        out.append((text, "grounded", ann.perceptual, ann.task))

    heads, unique = _selection_heads(fits, rng)
    ordinals = ("first", "second", "third")
    for head in heads:
        n = len(fits(head))
        k = rng.randint(2, min(n, len(ordinals)))
        side = rng.choice(("", " from the left", " from the right"))
        color, noun = (head[0], head[1:]) if len(head) > 1 and head[0] in {v.color for v in views} else ((), head)
        words = " ".join((*((color,) if color else ()), *noun))
        add("ordinal", f"pick up the {ordinals[k - 1]} {words}{side}")
    for head in heads:
        for lm in unique:
            if set(lm) & set(head):
                continue
            word = rng.choice(("closest to", "farthest from"))
            if rng.random() < 0.5 or len(unique) < 2:
                add("relational", f"pick up the {' '.join(head)} {word} the {' '.join(lm)}")
            else:
                other = rng.choice([u for u in unique if u != lm])
                add("relational", f"put the {' '.join(head)} {word} the {' '.join(lm)} near the {' '.join(other)}")
            break
    for head in heads:  # "the ball closest to you": the paper's nearest
        add("robot", f"pick up the {' '.join(head)} {rng.choice(('closest to', 'farthest from'))} you")
    plurals = [n for n, (_, _, plural) in NOUNS.items() if plural and n != ("objects",) and len(fits(n)) >= 2]
    rng.shuffle(plurals)
    for noun in plurals:
        targets = {v.id for v in fits(noun)}
        lms = [u for u in unique if fits(u)[0].id not in targets]
        if lms:
            det = rng.choice(("", "all "))
            add("them", f"pick up {det}the {' '.join(noun)} and put them near the {' '.join(rng.choice(lms))}")
    return out


def _selection_heads(fits: Callable[[tuple[str, ...]], list[Any]], rng: random.Random
                     ) -> tuple[list[tuple[str, ...]], list[tuple[str, ...]]]:
    """The singular heads (a noun, or a colour and a noun) that fit two objects or more, and those that fit
    exactly one, each list shuffled by `rng` (heads first)."""
    from lpmtool.corpus.guide import NOUNS

    # (not "box" nor "object": a bare box and an object are types of their own)
    singular = [n for n, (_, _, plural) in NOUNS.items() if not plural and n not in (("object",), ("box",))]
    heads = [n for n in singular if len(fits(n)) >= 2]
    heads += [(c, *n) for n in singular if len(n) == 1 for c in sorted({v.color for v in fits(n) if v.color})
              if len(fits((c, *n))) >= 2]
    unique = [n for n in singular if len(fits(n)) == 1]
    unique += [(c, *n) for n in singular if len(n) == 1 for c in sorted({v.color for v in fits(n) if v.color})
               if len(fits((c, *n))) == 1]
    rng.shuffle(heads)
    rng.shuffle(unique)
    return heads, unique


#: The surface rewrites of a bench variant (paper words -> what a person types; the canonical tree is the same).
_SURFACE = (("pick up", ("grab", "take", "lift", "get")), (" near ", (" next to ", " beside ", " close to ")),
            (" on ", (" onto ", " on top of ")), (" in the ", (" into the ", " inside the ")))


def _surface_variants(grounded: Sequence[GeneratedInstruction], rng: random.Random, n: int
                      ) -> list[GeneratedInstruction]:
    """Up to `n` of `grounded` said as a person types them, each with the original's gold (its canonical tree
    is the original's: checked)."""
    from lpmtool.language import parse
    from lpmtool.language.canonical import _is_plural

    out: list[GeneratedInstruction] = []
    pool = list(grounded)
    rng.shuffle(pool)
    for ins in pool:
        if len(out) >= n:
            break
        text = ins.text
        kind = rng.choice(("synonym", "pronoun", "no_determiner"))
        if kind == "synonym":
            for paper, said in _SURFACE:
                if paper in f" {text} " and (paper != " on " or " on your " not in text and " on the " in text):
                    text = f" {text} ".replace(paper, rng.choice(said), 1).strip()
                    break
        elif kind == "pronoun":
            if " and put " in text:
                first, second = text.split(" and put ", 1)
                target = first.removeprefix("pick up ")
                if second.startswith(target + " "):
                    plural = _is_plural(parse(f"pick up {target}", "extended")[0][2])
                    text = f"{first} and put {'them' if plural else 'it'} {second[len(target) + 1:]}"
        else:
            text = text.replace("pick up the ", "pick up ", 1)
        if text == ins.text:
            continue
        try:
            same = str(parse(text, "extended")) == str(parse(ins.text, "extended"))
        except Exception:
            same = False
        if same:
            out.append(GeneratedInstruction(f"{ins.id}-s", ins.scene, ins.spec, text, ins.perceptual, ins.task,
                                            ins.status, "surface_" + kind,
                                            tuple(sorted(set(ins.types) | set(surface_types(text))))))
    return out


def _modified_reference_cases(objects: Sequence[Any], rng: random.Random, seen: set[str], wanted: dict[str, int]
                              ) -> list[tuple[str, str, dict, dict]]:
    """(text, status, perceptual nodes, task nodes) of singular definites with a modifier in a scene: a region
    ("the cup on your left"), a region in a relative clause ("the object that is in the middle") or a unique
    landmark ("the ball near the chips can"), on the bare "object" and on the guide's nouns. Status by what the
    words match: none -> ``nothing``, several -> ``ambiguous``, one -> ``grounded`` (bare "object" only: the
    generator's unique NPs never use it)."""
    from lpmtool.corpus.annotator import perceptual_nodes, task_nodes
    from lpmtool.corpus.generate import REGION_PHRASES
    from lpmtool.corpus.guide import NOUNS
    from lpmtool.corpus.meaning import interpret
    from lpmtool.corpus.resolve import Unresolved, matches, views_of
    from lpmtool.errors import BadInput
    from lpmtool.symbols.vocabulary import COLORS

    views = views_of(objects)
    singular = [n for n, (_, _, plural) in NOUNS.items() if not plural and n != ("object",)]
    heads = [("the", "object")] * 3 + [("the", *n) for n in singular] + [
        ("the", c, *n) for n in singular if len(n) == 1 for c in COLORS]
    landmarks = []
    for n in singular:  # "near <the X>" with exactly one X in the scene
        try:
            if len(matches(interpret(parse_phrases(" ".join(("pick", "up", "the", *n))))["/"][0].target,
                           views)) == 1:
                landmarks.append(("the", *n))
        except (BadInput, Unresolved):
            continue
    modifiers = [pp for pps in REGION_PHRASES.values() for pp in pps]
    modifiers += [("that", "is", *pp) for pps in REGION_PHRASES.values() for pp in pps]
    modifiers += [("near", *lm) for lm in landmarks] + [("that", "is", "near", *lm) for lm in landmarks]
    found: dict[str, list[tuple[str, str, dict, dict]]] = {k: [] for k in wanted}
    for _ in range(60):
        if all(len(found[k]) >= n for k, n in wanted.items()):
            break
        head, mod = rng.choice(heads), rng.choice(modifiers)
        if mod[-len(head) + 1:] == head[1:]:
            continue  # "the cup near the cup"
        text = " ".join(("pick", "up", *head, *mod))
        if text in seen:
            continue
        try:
            phrases = parse_phrases(text)
            meanings = interpret(phrases)
            n = len(matches(meanings["/"][0].target, views))
        except (BadInput, Unresolved):
            continue
        status = "nothing" if n == 0 else "ambiguous" if n > 1 else "grounded"
        if status == "grounded" and head != ("the", "object"):
            continue
        if len(found.get(status, ())) >= wanted.get(status, 0):
            continue
        try:
            task = (task_nodes(phrases, views, meanings) if status == "grounded"
                    else lenient_task_nodes(phrases, views, meanings))
        except Unresolved:
            continue
        seen.add(text)
        found[status].append((text, status, perceptual_nodes(phrases, meanings), task))
    return [c for k in ("nothing", "ambiguous", "grounded") for c in found.get(k, [])]


# -- building and caching ----------------------------------------------------------------------------------
