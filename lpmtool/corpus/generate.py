"""The corpus generator: grounded, unambiguous instructions for scenes, realised through the grammar.

For each scene the generator samples *semantic templates* (pick X; put X near|on|in Y; pick X and put X near Y;
pick X and pick Y; pick up all the Zs; with region and ``near`` modifiers and relative clauses) over the scene's
visible objects, realises each as words through the grammar's NP/VP/PP forms, and keeps a candidate only if

1. it parses with `lpmtool.language.parse` (the deterministic parse is what gets annotated);
2. under the guide's semantics (`lpmtool.corpus.resolve`) on the ground truth it resolves to exactly the
   constraints the template meant (unambiguous: every singular NP denotes one object);
3. its nouns are natural for their referents (a crackers box is a cuboid, but not "a cube");
4. it is robust: a superlative's winner leads clearly, no competitor sits at the edge of "near" or of a region
   (`lpmtool.corpus.guide` margins), every referent and landmark is visible;
5. the gold root Γ^P is sufficient and every symbol in it necessary (`lpmtool.corpus.sufficiency`).

Then it picks K per scene greedily, favouring grammar rules, words and root Γ^P counts not yet covered, with a
seeded tie-break. Everything is deterministic for a seed; meanings and Γ^P are cached by text (they do not depend
on the scene), so large corpora cost mostly the resolution in each scene.
"""

from __future__ import annotations

import random
import zlib
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from functools import lru_cache

from lpmtool.corpus.annotator import Annotation, perceptual_nodes, task_nodes
from lpmtool.corpus.corpus import flat_tree
from lpmtool.corpus.guide import (
    KIND_NOUNS,
    MARGIN_NEAR_M,
    MARGIN_POSITION_M,
    MARGIN_REGION_M,
    MARGIN_VOLUME_RATIO,
    MIN_VISIBLE_PIXELS,
    NEAR_M,
    PLURAL_NOUNS,
    SUPERLATIVES,
)
from lpmtool.corpus.meaning import Description, Meaning, Pick, Place, Region, descriptions, interpret
from lpmtool.corpus.records import GoldRecord, InstructionRecord
from lpmtool.corpus.resolve import (
    Unresolved,
    class_match,
    constraints,
    measure,
    planar_distance,
    views_of,
)
from lpmtool.corpus.sufficiency import redundant, sufficient
from lpmtool.errors import BadInput, WorkFailed
from lpmtool.language import Phrase, default_grammar, parse, phrase_tree

REGION_PHRASES = {"left": (("on", "your", "left"), ("on", "the", "left")),
                  "right": (("on", "your", "right"), ("on", "the", "right")),
                  "center": (("in", "the", "middle"),)}
TEMPLATE_WEIGHTS = {"pick": 3, "pick_region": 2, "pick_near": 2, "pick_that_near": 1.5, "put": 3,
                    "pick_put_same": 2, "pick_pick": 1.5, "pick_all": 1.5, "pick_put_rel": 1, "put_rel": 1}
#: Constructions the first corpus never showed, generated for the production models' training data and the
#: generalization benchmark (`generated_corpus(..., extended=True)`): a region or a superlative landmark inside a
#: relative clause, a relative clause in the first of two commands.
EXTENDED_TEMPLATE_WEIGHTS = {**TEMPLATE_WEIGHTS, "pick_that_region": 1.5, "pick_that_sup": 1.5,
                             "pick_rel_put": 1.5}
NP_STYLE_WEIGHTS = {"plain": 3.0, "colour": 3.0, "superlative": 2.0}
ATTEMPTS_PER_SCENE = 1500
RELATIONAL_NPS_PER_OBJECT = 3
MAX_ROOT_COUNT = 7  # the paper's range of root-level Γ^P counts is 1..7
CANDIDATES_PER_SCENE = 160


@dataclass(frozen=True)
class Candidate:
    """A validated instruction for one scene."""

    text: str
    template: str
    tree: str
    annotation: Annotation
    rules: frozenset[str]
    words: frozenset[str]

    @property
    def root_count(self) -> int:
        return len(self.annotation.root_perceptual)


@dataclass
class Coverage:
    """What the selection has covered so far (rules, words, root counts, templates)."""

    rules: Counter = field(default_factory=Counter)
    words: Counter = field(default_factory=Counter)
    counts: Counter = field(default_factory=Counter)
    templates: Counter = field(default_factory=Counter)

    def add(self, c: Candidate) -> None:
        self.rules.update(c.rules)
        self.words.update(c.words)
        self.counts[c.root_count] += 1
        self.templates[c.template] += 1

    def gain(self, c: Candidate, n_total: int) -> float:
        g = 4.0 * sum(1 for r in c.rules if not self.rules[r]) + 1.5 * sum(1 for w in c.words if not self.words[w])
        g += 6.0 if not self.counts[c.root_count] else 0.0
        # keep the count histogram and the templates spread out
        g -= 0.08 * self.counts[c.root_count] * 100 / max(n_total, 1)
        g -= 0.05 * self.templates[c.template] * 100 / max(n_total, 1)
        return g


# -- cached, scene-independent analysis of a text ----------------------------------------------------------

@dataclass(frozen=True)
class _Analysis:
    tree: str
    phrases: Phrase
    meanings: dict[str, Meaning]
    perceptual: dict[str, list[str]]
    rules: frozenset[str]
    words: frozenset[str]


@lru_cache(maxsize=200_000)
def analyse(text: str) -> _Analysis | None:
    """Parse, meaning and Γ^P of a text, or None when it does not parse or has no meaning under the guide."""
    try:
        tree = parse(text)
        phrases = phrase_tree(tree)
        meanings = interpret(phrases)
    except BadInput:
        return None
    rules = frozenset(str(p) for p in tree.productions() if not p.is_lexical())
    return _Analysis(flat_tree(tree), phrases, meanings, perceptual_nodes(phrases, meanings), rules,
                     frozenset(tree.leaves()))


# -- realising noun phrases ----------------------------------------------------------------------------------

def _tag(word: str) -> str:
    return default_grammar().lexicon[word][0]


def _colour_ok(noun: tuple[str, ...]) -> bool:
    """DT JJ NN and DT JJ NN NN are rules; DT JJ NNS NN and DT JJ NN NN NN are not."""
    return len(noun) == 1 or (len(noun) == 2 and all(_tag(w) == "NN" for w in noun))


def natural_nouns(kind: str, geometry: str) -> list[tuple[str, ...]]:
    out = list(KIND_NOUNS.get(kind, ()))
    if geometry == "cylinder" and ("cylinder",) not in out:
        out.append(("cylinder",))
    return out + [("object",)]


def simple_nps(o: object) -> list[tuple[str, ...]]:
    """Singular NPs ('the ...') that could describe `o` (validated in the scene later)."""
    out: list[tuple[str, ...]] = []
    for noun in natural_nouns(o.kind, o.geometry):  # type: ignore[attr-defined]
        if noun != ("object",):
            out.append(("the", *noun))
        if _colour_ok(noun):
            out.append(("the", o.color, *noun))  # type: ignore[attr-defined]
        if len(noun) == 1:
            for sup in SUPERLATIVES:
                out.append(("the", sup, *noun))
                out.append(("the", sup, o.color, *noun))  # type: ignore[attr-defined]
    return out


#: Plural nouns and the kinds they name naturally ("objects" names any kind).
PLURAL_KINDS = {("cubes",): ("cube",), ("cups",): ("cup",), ("balls",): ("ball", "soccer_ball")}


def _style(np_: Sequence[str]) -> str:
    if any(w in SUPERLATIVES for w in np_):
        return "superlative"
    return "colour" if any(_tag(w) == "JJ" for w in np_) else "plain"


def _is_natural(d: Description, referent_kinds: Sequence[str], geometries: Sequence[str]) -> bool:
    """Is the noun said one a person would use for each referent (a crackers box is a cuboid, not a cube)?"""
    if d.cls[0] != "geometry":
        return True
    for kind, geometry in zip(referent_kinds, geometries, strict=True):
        if d.plural:
            if kind not in PLURAL_KINDS.get(d.noun, ()):
                return False
        elif d.noun not in natural_nouns(kind, geometry):
            return False
    return True


# -- checks ----------------------------------------------------------------------------------------------

class _Scene:
    def __init__(self, scene_id: str, objects: Sequence[object], table_width: float) -> None:
        self.id = scene_id
        self.objects = list(objects)
        self.by_id = {str(o.id): o for o in self.objects}  # type: ignore[attr-defined]
        self.views = views_of(self.objects)
        self.view_by_id = {v.id: v for v in self.views}
        self.table_width = table_width
        self.visible = [o for o in self.objects
                        if getattr(o, "visible_pixels", MIN_VISIBLE_PIXELS) >= MIN_VISIBLE_PIXELS
                        and not getattr(o, "occluded", False)]


def robust(actions: Sequence[Pick | Place], scene: _Scene) -> str | None:
    """None if every description is clear of the guide's thresholds by the generator's margins, else why not."""
    from lpmtool.corpus.resolve import matches, referents

    for d in descriptions(actions):
        found = referents(d, scene.views)
        for v in found:
            o = scene.by_id[v.id]
            if getattr(o, "visible_pixels", MIN_VISIBLE_PIXELS) < MIN_VISIBLE_PIXELS or getattr(o, "occluded", False):
                return f"{v.id} is hardly visible"
        if not _is_natural(d, [scene.by_id[v.id].kind for v in found], [v.geometry for v in found]):
            return f"{d.text!r} is not a natural name for {[v.id for v in found]}"
        head = [v for v in scene.views if class_match(d, v)]
        for rel in d.relations:
            if isinstance(rel.landmark, Region):
                border = scene.table_width / 6
                for v in head:
                    y = v.position[1]  # type: ignore[index]
                    if min(abs(y - border), abs(y + border)) < MARGIN_REGION_M:
                        return f"{v.id} is at a region border"
            elif rel.relation in ("closest", "farthest"):  # the chosen one leads the runner-up by the margin
                lm = referents(rel.landmark, scene.views)[0]
                sign = 1 if rel.relation == "closest" else -1
                gaps = sorted(sign * planar_distance(v, lm) for v in head if v.id != lm.id)  # type: ignore[operator]
                if len(gaps) < 2:
                    return f"{d.text!r}: a relational superlative over a single candidate"
                if gaps[1] - gaps[0] < MARGIN_POSITION_M:
                    return f"{d.text!r}: the {rel.relation} is not clearly so"
            else:
                for lm in referents(rel.landmark, scene.views):
                    for v in head:
                        if v.id == lm.id:
                            continue
                        dist = planar_distance(v, lm)
                        if dist is not None and abs(dist - NEAR_M) < MARGIN_NEAR_M:
                            return f"{v.id} is at the edge of near {lm.id}"
        if d.superlative is not None:
            pool = matches(replace(d, superlative=None), scene.views)
            name, sign = SUPERLATIVES[d.superlative]
            vals = sorted((sign * measure(v, name) for v in pool), reverse=True)  # type: ignore[operator]
            if len(vals) < 2:
                return f"{d.text!r}: a superlative over a single candidate"
            if name == "volume":
                big, second = (vals[0], vals[1]) if sign > 0 else (-vals[1], -vals[0])
                if big < MARGIN_VOLUME_RATIO * second:
                    return f"{d.text!r}: the {d.superlative} is not clearly so"
            elif vals[0] - vals[1] < MARGIN_POSITION_M:
                return f"{d.text!r}: the {d.superlative} is not clearly so"
        if d.ordinal is not None:  # the counted one is clear of its neighbours by the margin
            index, side = d.ordinal
            ys = sorted((v.position[1] for v in matches(replace(d, ordinal=None), scene.views)),  # type: ignore[index]
                        reverse=side == "left")
            if len(ys) < 2 or index > len(ys):
                return f"{d.text!r}: an ordinal over too few candidates"
            near = [abs(ys[index - 1] - ys[j]) for j in (index - 2, index) if 0 <= j < len(ys)]
            if min(near) < MARGIN_POSITION_M:
                return f"{d.text!r}: the {index}th is not clearly so"
    return None


def validate_candidate(text: str, intended: list[str] | None, scene: _Scene, template: str) -> Candidate | None:
    """A `Candidate` if `text` passes the generator's checks 1-5 in `scene` (see the module docstring)."""
    a = analyse(text)
    if a is None:
        return None
    actions = a.meanings["/"]
    try:
        got = constraints(actions, scene.views)  # type: ignore[arg-type]
        if intended is not None and got != intended:
            return None
        if robust(actions, scene) is not None:  # type: ignore[arg-type]
            return None
        root = a.perceptual["/"]
        ok, _ = sufficient(actions, scene.views, root)  # type: ignore[arg-type]
        if not ok or redundant(actions, scene.views, root):  # type: ignore[arg-type]
            return None
        task = task_nodes(a.phrases, scene.views, a.meanings)
    except Unresolved:
        return None
    return Candidate(text, template, a.tree, Annotation(a.perceptual, task), a.rules, a.words)


# -- sampling --------------------------------------------------------------------------------------------

def _unique_nps(o: object, scene: _Scene) -> list[tuple[str, ...]]:
    """The simple NPs that pick out exactly `o` (robustly) in the scene."""
    out = []
    for np_ in simple_nps(o):
        if validate_candidate(" ".join(("pick", "up", *np_)), [f"constraint:pick({o.id})"], scene, "np"):  # type: ignore[attr-defined]
            out.append(np_)
    return out


def _relational_nps(o: object, scene: _Scene, unique: dict[str, list[tuple[str, ...]]], rng: random.Random,
                    kind: str) -> list[tuple[str, ...]]:
    bases = [np_ for np_ in simple_nps(o) if not any(w in SUPERLATIVES for w in np_)]
    out = []
    if kind in ("region", "that_region"):
        rel = ("that", "is") if kind == "that_region" else ()
        for np_ in bases:
            for pp in REGION_PHRASES[o.region]:  # type: ignore[attr-defined]
                out.append((*np_, *rel, *pp))
    else:
        lms = [lm for lm in scene.visible if lm is not o and unique.get(str(lm.id))]  # type: ignore[attr-defined]
        lms.sort(key=lambda lm: planar_distance(scene.view_by_id[str(o.id)], scene.view_by_id[str(lm.id)]) or 9)  # type: ignore[attr-defined]
        for lm in lms[:4]:
            names = unique[str(lm.id)]  # type: ignore[attr-defined]
            sup = [n for n in names if any(w in SUPERLATIVES for w in n)]
            if kind == "that_sup":
                if not sup:
                    continue
                lm_np = rng.choice(sup)
            else:
                lm_np = rng.choice([n for n in names if n not in sup] or names)
            for np_ in bases:
                out.append((*np_, "near", *lm_np) if kind == "near" else (*np_, "that", "is", "near", *lm_np))
    rng.shuffle(out)
    valid: list[tuple[str, ...]] = []
    for np_ in out:  # lazily: parsing long NPs is the generator's main cost
        if validate_candidate(" ".join(("pick", "up", *np_)), [f"constraint:pick({o.id})"], scene, "np"):  # type: ignore[attr-defined]
            valid.append(np_)
            if len(valid) >= RELATIONAL_NPS_PER_OBJECT:
                break
    return valid


def _plural_phrases(scene: _Scene, extended: bool = False) -> list[tuple[tuple[str, ...], list[str]]]:
    out = []
    for value, (plural,) in PLURAL_NOUNS.items():
        for colour in [None, *sorted({o.color for o in scene.objects})]:  # type: ignore[attr-defined]
            words = ("the", *([colour] if colour else []), plural)
            out.append((("all", *words), []))
            if colour:
                out.append((words, []))
        for region, pps in REGION_PHRASES.items():
            if value == "any" or extended:
                out.append((("all", "the", plural, *pps[0]), [region]))
    return [(w, r) for w, r in out]


class _Drafter:
    """Draws the words of one scene's candidates: unique and relational NPs of its objects, and one template's
    text with the groundings it intends (`draft`), all from the one generator `rng` in a fixed order."""

    def __init__(self, scene: _Scene, rng: random.Random) -> None:
        self.scene, self.rng = scene, rng
        self.unique = {str(o.id): _unique_nps(o, scene) for o in scene.visible}  # type: ignore[attr-defined]
        self.movable = [o for o in scene.visible if self.unique[str(o.id)]]  # type: ignore[attr-defined]
        self.rel_cache: dict[tuple[str, str], list[tuple[str, ...]]] = {}
        self.plurals: list[tuple[str, ...]] = []

    def rel_nps(self, o: object, kind: str) -> list[tuple[str, ...]]:
        key = (str(o.id), kind)  # type: ignore[attr-defined]
        if key not in self.rel_cache:
            self.rel_cache[key] = _relational_nps(o, self.scene, self.unique, self.rng, kind)
        return self.rel_cache[key]

    def np_of(self, o: object) -> tuple[str, ...]:
        """A unique NP for `o`, by style first (plain, coloured, superlative) so superlatives do not crowd out."""
        styles: dict[str, list[tuple[str, ...]]] = {}
        for np_ in self.unique[str(o.id)]:  # type: ignore[attr-defined]
            styles.setdefault(_style(np_), []).append(np_)
        names = sorted(styles)
        style = self.rng.choices(names, [NP_STYLE_WEIGHTS[n] for n in names])[0]
        return self.rng.choice(styles[style])

    def place_relation(self, lm: object) -> str:
        if lm.kind == "cup" and self.rng.random() < 0.5:  # type: ignore[attr-defined]
            return "in"
        if lm.geometry == "cuboid" and lm.label is not None and self.rng.random() < 0.4:  # type: ignore[attr-defined]
            return "on"
        return "near"

    def draft(self, t: str, o1: object, o2: object) -> tuple[tuple[str, ...], list[str] | None] | None:
        """Template `t`'s words about `o1` (and `o2`) with its intended groundings; None when the scene has no
        phrase the template needs."""
        rng, np_of, place_relation = self.rng, self.np_of, self.place_relation
        if t == "pick":
            return ("pick", "up", *np_of(o1)), [f"constraint:pick({o1.id})"]
        if t in ("pick_region", "pick_near", "pick_that_near", "pick_that_region", "pick_that_sup"):
            kind = {"pick_region": "region", "pick_near": "near", "pick_that_near": "that",
                    "pick_that_region": "that_region", "pick_that_sup": "that_sup"}[t]
            options = self.rel_nps(o1, kind)
            if not options:
                return None
            return ("pick", "up", *rng.choice(options)), [f"constraint:pick({o1.id})"]
        if t == "put":
            rel = place_relation(o2)
            return ("put", *np_of(o1), rel, *np_of(o2)), [f"constraint:place({o1.id},{rel},{o2.id})"]
        if t == "pick_put_same":
            rel, n1 = place_relation(o2), np_of(o1)
            return (("pick", "up", *n1, "and", "put", *n1, rel, *np_of(o2)),
                    [f"constraint:pick({o1.id})", f"constraint:place({o1.id},{rel},{o2.id})"])
        if t == "pick_pick":
            return (("pick", "up", *np_of(o1), "and", "pick", "up", *np_of(o2)),
                    [f"constraint:pick({o1.id})", f"constraint:pick({o2.id})"])
        if t == "pick_all":
            return (("pick", "up", *rng.choice(self.plurals)), None) if self.plurals else None
        if t == "pick_rel_put":
            o3 = rng.choice([o for o in self.movable if o is not o1 and o is not o2])
            options = self.rel_nps(o1, rng.choice(["that", "that_region"]))
            if not options:
                return None
            rel = place_relation(o3)
            return (("pick", "up", *rng.choice(options), "and", "put", *np_of(o2), rel, *np_of(o3)),
                    [f"constraint:pick({o1.id})", f"constraint:place({o2.id},{rel},{o3.id})"])
        if t in ("pick_put_rel", "put_rel"):
            o3 = rng.choice([o for o in self.movable if o is not o1 and o is not o2])
            options = self.rel_nps(o2, rng.choice(["near", "that", "region"]))
            if not options:
                return None
            rel = place_relation(o3)
            put = ("put", *rng.choice(options), rel, *np_of(o3))
            place = f"constraint:place({o2.id},{rel},{o3.id})"
            if t == "put_rel":
                return put, [place]
            return ("pick", "up", *np_of(o1), "and", *put), [f"constraint:pick({o1.id})", place]
        raise AssertionError(t)  # pragma: no cover - TEMPLATE_WEIGHTS and this chain list the same templates


def sample_candidates(scene: _Scene, rng: random.Random, seen: set[str], attempts: int = ATTEMPTS_PER_SCENE,
                      limit: int = CANDIDATES_PER_SCENE, extended: bool = False) -> list[Candidate]:
    """Validated candidates for one scene (texts in `seen` are skipped); `extended` adds the constructions of
    `EXTENDED_TEMPLATE_WEIGHTS` (and plurals with a region for every plural noun)."""
    drafter = _Drafter(scene, rng)
    if len(drafter.movable) < 2:
        raise WorkFailed(f"scene {scene.id}: fewer than two objects can be referred to unambiguously")
    for phrase, _ in _plural_phrases(scene, extended):
        c = validate_candidate(" ".join(("pick", "up", *phrase)), None, scene, "pick_all")
        if c is not None and len(c.annotation.constraints) >= 2:
            drafter.plurals.append(phrase)
    table = EXTENDED_TEMPLATE_WEIGHTS if extended else TEMPLATE_WEIGHTS
    templates = list(table)
    weights = [table[t] for t in templates]
    out: list[Candidate] = []
    local: set[str] = set()
    for _ in range(attempts):
        if len(out) >= limit:
            break
        t = rng.choices(templates, weights)[0]
        o1, o2 = rng.sample(drafter.movable, 2)
        drafted = drafter.draft(t, o1, o2)
        if drafted is None:
            continue
        text = " ".join(drafted[0])
        if text in seen or text in local:
            continue
        c = validate_candidate(text, drafted[1], scene, t)
        if c is None or c.root_count > MAX_ROOT_COUNT:
            continue
        local.add(text)
        out.append(c)
    return out


def select(candidates: Sequence[Candidate], k: int, coverage: Coverage, rng: random.Random, n_total: int
           ) -> list[Candidate]:
    """Greedy: the candidate that adds the most coverage, ties broken by a seeded random order."""
    pool = list(candidates)
    rng.shuffle(pool)
    chosen: list[Candidate] = []
    while pool and len(chosen) < k:
        best = max(range(len(pool)), key=lambda i: (coverage.gain(pool[i], n_total), -i))
        c = pool.pop(best)
        chosen.append(c)
        coverage.add(c)
    return chosen


# -- building corpora ------------------------------------------------------------------------------------

@dataclass
class BuiltCorpus:
    instructions: list[InstructionRecord]
    gold: list[GoldRecord]


def _scene_rng(seed: int, scene_id: str) -> random.Random:
    return random.Random(seed * 1_000_003 + zlib.crc32(scene_id.encode()))


def build(scenes: Sequence[tuple[str, Sequence[object], float]], per_scene: int, seed: int,
          progress: Callable[[str], None] | None = None, candidates_per_scene: int | None = None,
          extended: bool = False) -> BuiltCorpus:
    """Instructions and gold for `scenes` ((scene id, ground-truth objects, table width) each), `per_scene` each.

    Ids are ``<scene>-NN`` in the order chosen. Texts are unique across the corpus. `candidates_per_scene`
    (default `CANDIDATES_PER_SCENE`, at least 8 per instruction wanted) trades coverage for speed.
    """
    limit = candidates_per_scene or max(CANDIDATES_PER_SCENE, 8 * per_scene)
    coverage = Coverage()
    seen: set[str] = set()
    instructions: list[InstructionRecord] = []
    gold: list[GoldRecord] = []
    n_total = per_scene * len(scenes)
    for scene_id, objects, width in scenes:
        rng = _scene_rng(seed, scene_id)
        scene = _Scene(scene_id, objects, width)
        cands = sample_candidates(scene, rng, seen, limit=max(limit, per_scene), extended=extended)
        chosen = select(cands, per_scene, coverage, rng, n_total)
        if len(chosen) < per_scene:
            raise WorkFailed(f"scene {scene_id}: only {len(chosen)} unambiguous instructions found, "
                             f"{per_scene} wanted (try another --seed)")
        for i, c in enumerate(chosen, start=1):
            iid = f"{scene_id}-{i:02d}"
            seen.add(c.text)
            instructions.append(InstructionRecord(iid, scene_id, c.text, c.tree, c.template))
            gold.append(GoldRecord(iid, "perceptual", c.annotation.perceptual))
            gold.append(GoldRecord(iid, "task", c.annotation.task))
        if progress is not None:
            progress(f"{scene_id}: {len(cands)} candidates, {len(chosen)} chosen")
    return BuiltCorpus(instructions, gold)
