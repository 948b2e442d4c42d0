"""The simulated-user dialogue benchmark: does a conversation end right, and how many questions does it take?

Instructions come from the generated ``bench`` corpus (`lpmtool.corpus.generated`: scenes no model trained on):

- **ambiguous**: its reference cases whose singular definite fits several objects of the scene's ground truth
  ("pick up the cup" with two cups, "put the red cube near the ball" with three balls). For each, the simulated
  user means one of them (seeded), and answers every question the tool asks with the shortest description the
  extended grammar allows that fits that object alone among the objects the phrase fits in the ground truth
  ("the leftmost", "the white one", "the one on your left", "the leftmost white one", "the second one from the
  left"), with the generator's
  safety margins (a superlative's winner leads by 5 cm or 1.3x the volume; a region's centre lies 4 cm inside
  its third), so that the description survives perception's noise. A question about another phrase is answered
  for that phrase's true referent the same way. At most `MAX_QUESTIONS` questions.
- **unambiguous**: its grounded instructions: a question here was needless.

Success: the conversation ends ``grounded`` and its constraints, in true ids (the perception evaluator's match,
for scoring only), are the gold ones: the gold annotator's, with the ambiguous phrase meaning the intended
object. The simulated user reads the ground truth; the tool never does (`lpmtool.conversation`).

    from lpmtool.experiments.dialogue import run_dialogue
    res = run_dialogue(Grounder(), ambiguous=200, unambiguous=200)
"""

from __future__ import annotations

import random
import statistics
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

from lpmtool.corpus.guide import (
    MARGIN_NEAR_M,
    MARGIN_POSITION_M,
    MARGIN_REGION_M,
    MARGIN_VOLUME_RATIO,
    NEAR_M,
    SUPERLATIVES,
)
from lpmtool.errors import BadInput

MAX_QUESTIONS = 3
#: The superlatives a user answers with, and the words the extended grammar has for regions.
_USER_SUPERLATIVES = ("leftmost", "rightmost", "nearest", "farthest", "biggest", "smallest")
_REGION_WORDS = {"left": "on your left", "right": "on your right", "center": "in the middle"}
_ORDINAL_WORDS = ("first", "second", "third", "fourth", "fifth")


@dataclass
class Dialogue:
    """One simulated conversation."""

    id: str
    scene: str
    text: str
    kind: str  # ambiguous | unambiguous
    intended: str | None
    answers: list[str]
    questions: int
    status: str
    success: bool
    gold: list[str]
    got: list[str]
    seconds: float


@dataclass
class DialogueResults:
    dialogues: list[Dialogue] = field(default_factory=list)
    scenes: int = 0
    seconds: float = 0.0

    def of(self, kind: str) -> list[Dialogue]:
        return [d for d in self.dialogues if d.kind == kind]

    def summary(self) -> dict[str, Any]:
        amb, una = self.of("ambiguous"), self.of("unambiguous")

        def share(xs: Sequence[bool]) -> float:
            return sum(xs) / len(xs) if xs else 0.0

        return {
            "scenes": self.scenes,
            "ambiguous": {"n": len(amb), "success": share([d.success for d in amb]),
                          "questions_per_instruction": statistics.fmean(d.questions for d in amb) if amb else 0.0,
                          "answered_by_user": sum(bool(d.answers) for d in amb),
                          "ended": {s: sum(d.status == s for d in amb) for s in ("grounded", "ambiguous", "nothing")}},
            "unambiguous": {"n": len(una), "success": share([d.success for d in una]),
                            "needless_questions": share([d.questions > 0 for d in una])},
            "median_turn_s": statistics.median(d.seconds / max(1, d.questions + 1) for d in self.dialogues)
            if self.dialogues else 0.0,
            "seconds": self.seconds,
        }


# -- the simulated user ------------------------------------------------------------------------------------

def user_answers(description: Any, intended: str, views: Sequence[Any], table_width: float) -> list[tuple[str, Any]]:
    """(what the user types, the description it amounts to) for `intended` among the objects `description`
    fits in the ground truth `views`, shortest first; each fits `intended` alone, with the safety margins."""
    from lpmtool.corpus.resolve import matches

    cands = matches(description, views)
    by_id = {v.id: v for v in cands}
    me = by_id[intended]
    others = [v for v in cands if v.id != intended]
    out: list[tuple[int, int, str, Any]] = []
    # a superlative among the candidates
    for k, sup in enumerate(_USER_SUPERLATIVES):
        if description.superlative is not None:
            break
        name, sign = SUPERLATIVES[sup]
        if _leads(me, others, name, sign):
            out.append((2, k, f"the {sup}", replace(description, superlative=sup)))
    # its colour
    if description.color is None and me.color and all(v.color != me.color for v in others):
        out.append((3, 0, f"the {me.color} one", replace(description, color=me.color)))
    # its region
    if me.region and all(v.region != me.region for v in others) and _inside_region(me, table_width):
        from lpmtool.corpus.meaning import Region, Relation

        words = _REGION_WORDS[me.region]
        rel = Relation(words.split()[0], Region(me.region, " ".join(words.split()[1:])), words)
        out.append((5, 0, f"the one {words}", replace(description, relations=description.relations + (rel,))))
    # its place in the row, counted from the nearer side ("the second one from the left"), clear of its
    # neighbours by the margin (the first from either side is the leftmost / rightmost, said above)
    if description.superlative is None and description.ordinal is None and all(v.position for v in cands):
        row = sorted(cands, key=lambda v: -v.position[1])
        k = row.index(me)
        gaps = [abs(me.position[1] - row[j].position[1]) for j in (k - 1, k + 1) if 0 <= j < len(row)]
        index, side = min((k + 1, "left"), (len(row) - k, "right"))
        if 2 <= index <= len(_ORDINAL_WORDS) and gaps and min(gaps) >= MARGIN_POSITION_M:
            out.append((6, 0, f"the {_ORDINAL_WORDS[index - 1]} one from the {side}",
                        replace(description, ordinal=(index, side))))
    # colour and superlative, for two of one colour among others
    if description.color is None and description.superlative is None and me.color:
        same = [v for v in others if v.color == me.color]
        for k, sup in enumerate(_USER_SUPERLATIVES):
            name, sign = SUPERLATIVES[sup]
            if same and _leads(me, same, name, sign):
                out.append((4, k, f"the {sup} {me.color} one", replace(description, color=me.color, superlative=sup)))
                break
    # near a landmark: an object outside the candidates that the user can name alone ("the soccer ball"),
    # near the intended object and clear of every other candidate
    if not out:
        for k, (name, landmark) in enumerate(_landmarks(views, {v.id for v in cands})):
            if _near(me, landmark) <= NEAR_M - MARGIN_NEAR_M and all(_near(v, landmark) >= NEAR_M + MARGIN_NEAR_M
                                                                     for v in others):
                from lpmtool.corpus.meaning import Relation

                rel = Relation("near", name, f"near {name.text}")
                out.append((4 + len(name.text.split()), k, f"the one near {name.text}",
                            replace(description, relations=description.relations + (rel,))))
    return [(text, d) for _, _, text, d in sorted(out, key=lambda t: (t[0], t[1]))]


def _near(a: Any, b: Any) -> float:
    from lpmtool.corpus.resolve import planar_distance

    d = planar_distance(a, b)
    return float("inf") if d is None else d


def _landmarks(views: Sequence[Any], exclude: set[str]) -> list[tuple[Any, Any]]:
    """(description, view) of the objects outside `exclude` that a short phrase names alone ("the soccer
    ball", "the red gear"), shortest first."""
    from lpmtool.corpus.guide import KIND_NOUNS
    from lpmtool.corpus.meaning import interpret
    from lpmtool.corpus.resolve import matches
    from lpmtool.language import parse_phrases

    out = []
    for v in views:
        if v.id in exclude:
            continue
        kind = v.label or ""
        for noun in KIND_NOUNS.get(kind, ()):
            for words in (noun, (v.color, *noun) if v.color else None):
                if words is None:
                    continue
                try:
                    d = interpret(parse_phrases(" ".join(("pick", "up", "the", *words))))["/"][0].target
                except BadInput:
                    continue
                if [m.id for m in matches(d, views)] == [v.id]:
                    out.append((d, v))
                    break
            else:
                continue
            break
    return sorted(out, key=lambda t: len(t[0].text.split()))


def _leads(me: Any, others: Sequence[Any], name: str, sign: int) -> bool:
    from lpmtool.corpus.resolve import measure

    mine = measure(me, name)
    if mine is None or not others:
        return False
    rest = [measure(v, name) for v in others]
    if any(x is None for x in rest):
        return False
    best = max(sign * x for x in rest)  # type: ignore[operator]
    if name == "volume":
        return sign * mine > best and (max(mine, 1e-12) / max(min(rest), 1e-12) >= MARGIN_VOLUME_RATIO if sign > 0
                                       else min(rest) / max(mine, 1e-12) >= MARGIN_VOLUME_RATIO)
    return sign * mine - best >= MARGIN_POSITION_M


def _inside_region(v: Any, table_width: float) -> bool:
    if v.position is None:
        return False
    border = table_width / 6
    return min(abs(v.position[1] - border), abs(v.position[1] + border)) >= MARGIN_REGION_M


# -- one dialogue ------------------------------------------------------------------------------------------

def _ambiguous_phrase(meanings: dict, addresses: Sequence[str], views: Sequence[Any]) -> tuple[str, Any] | None:
    """The address and description of the object phrase (of `addresses`: not the inner NP of ``NP -> NP PP``)
    that is a singular definite fitting several true objects (the deepest first)."""
    from lpmtool.corpus.meaning import Description
    from lpmtool.corpus.resolve import matches

    for address in sorted(addresses, key=lambda a: -a.count("/")):
        m = meanings.get(address)
        if isinstance(m, Description) and not m.plural and len(matches(m, views)) > 1:
            return address, m
    return None


def _gold(actions: tuple, views: Sequence[Any], old: Any, new: Any) -> list[str]:
    """The gold constraints with description `old` replaced by `new` (what the user meant)."""
    from lpmtool.corpus.meaning import Pick, Place
    from lpmtool.corpus.resolve import constraints

    def sub(d: Any) -> Any:
        return new if d == old else d

    fixed = [Pick(sub(a.target)) if isinstance(a, Pick) else Place(sub(a.target), a.relation, sub(a.landmark))
             for a in actions]
    return constraints(fixed, views)


def _gold_fixed(actions: tuple, views: Sequence[Any], old: Any, intended: Any) -> list[str]:
    """The gold constraints with description `old` referring to the view `intended` alone."""
    from lpmtool.corpus.meaning import Pick
    from lpmtool.corpus.resolve import Unresolved, referents

    def refs(d: Any) -> list[Any]:
        return [intended] if d == old else referents(d, views)

    out: list[str] = []
    for a in actions:
        if isinstance(a, Pick):
            out += [f"constraint:pick({v.id})" for v in refs(a.target)]
            continue
        landmarks = refs(a.landmark)
        if len(landmarks) != 1:
            raise Unresolved(f"{a.landmark.text!r}: a place needs one landmark")
        for v in refs(a.target):
            if v.id == landmarks[0].id:
                raise Unresolved(f"{a.target.text!r} and {a.landmark.text!r} are the same object {v.id}")
            out.append(f"constraint:place({v.id},{a.relation},{landmarks[0].id})")
    return list(dict.fromkeys(out))


def _in_true_ids(result: Any) -> list[str]:
    from lpmtool.symbols import parse_task_symbol

    out = []
    for c in result.constraints:
        sym = parse_task_symbol(c)
        args = [result.true_id(a) if i != 1 and not a.startswith("region:") else a for i, a in enumerate(sym.args)]
        out.append(f"constraint:{sym.value}({','.join(str(a) for a in args)})")
    return out


def talk(grounder: Any, ins: Any, views: Sequence[Any], table_width: float, rng: random.Random) -> Dialogue:
    """One conversation about generated instruction `ins` with a simulated user (module docstring)."""
    from lpmtool.conversation import Conversation
    from lpmtool.corpus.meaning import interpret
    from lpmtool.corpus.resolve import Unresolved

    meanings = interpret(ins.phrases)
    actions = meanings["/"]
    from lpmtool.reference import object_phrases

    addresses = [o.address for o in object_phrases(ins.phrases)]
    found = _ambiguous_phrase(meanings, addresses, views) if ins.status == "ambiguous" else None
    intended = None
    if found is not None:
        from lpmtool.corpus.resolve import matches

        _, description = found
        # the user means one of the matches that makes sense ("put the orange cylinder near the cylinder" does
        # not mean the orange cylinder itself) and that they can describe
        sensible = []
        for v in matches(description, views):
            opts = user_answers(description, v.id, views, table_width)
            try:
                sensible.append((v.id, opts, _gold_fixed(actions, views, description, v)))
            except Unresolved:
                continue
        intended, options, gold = rng.choice(sensible) if sensible else (None, [], [])
    else:
        description, options = None, []
        gold = list(ins.constraints)
    from lpmtool.evaluation.matching import TrueIds

    conversation = Conversation(grounder, true_ids=TrueIds())  # scored in true ids
    t0 = time.perf_counter()
    turn = conversation.say(ins.spec, ins.text)
    answers: list[str] = []
    asked_about: dict[str, int] = {}
    while turn.asked is not None and len(answers) < MAX_QUESTIONS:
        phrase = turn.asked.phrase
        offered = [turn.result.alternatives[c] for c in turn.asked.listed if c in turn.result.alternatives]
        answer = _answer_for(phrase, description, options, asked_about, meanings, views, table_width, offered,
                             intended)
        if answer is None:
            break
        answers.append(answer)
        try:
            turn = conversation.say(ins.spec, answer)
        except BadInput:
            break
    seconds = time.perf_counter() - t0
    result = turn.result
    got = _in_true_ids(result) if result.status == "grounded" else []
    kind = "ambiguous" if ins.status == "ambiguous" else "unambiguous"
    questions = conversation.questions  # every question the tool asked, the last one too if unanswered
    success = result.status == "grounded" and bool(gold) and sorted(got) == sorted(gold)
    return Dialogue(ins.id, ins.scene, ins.text, kind, intended, answers, questions, result.status, success,
                    sorted(gold), sorted(got), seconds)


def _answer_for(phrase: str, description: Any, options: list[tuple[str, Any]], asked_about: dict[str, int],
                meanings: dict, views: Sequence[Any], table_width: float, offered: Sequence[str] = (),
                intended: str | None = None) -> str | None:
    """The user's answer to a question about `phrase`: the next description of what they mean by it, then the
    question's own alternative (`offered`, in its order) that names it."""
    from lpmtool.corpus.meaning import Description, interpret
    from lpmtool.corpus.resolve import matches
    from lpmtool.language import parse_phrases

    k = asked_about.get(phrase, 0)
    asked_about[phrase] = k + 1
    if description is not None and phrase == description.text:
        if k < len(options):
            return options[k][0]
        # nothing of their own left: the alternative the question offers that names their object (read on
        # the ground truth), by its place in the question
        for i, text in enumerate(offered):
            try:
                said = interpret(parse_phrases(f"pick up {text}"))["/"][0].target
                if intended and [v.id for v in matches(said, views)] == [intended]:
                    return ("the first", "the second", "the third", "the fourth", "the fifth")[i] if i < 5 else None
            except BadInput:
                continue
        return None
    # another phrase: its true referent, described among what the phrase fits in the ground truth
    m = next((d for d in meanings.values() if isinstance(d, Description) and d.text == phrase), None)
    if m is None:
        return None
    fits = matches(m, views)
    if len(fits) != 1:
        return None
    me = fits[0]
    own = [f"the {me.color} one"] if me.color else []
    return (own + ["the first"])[min(k, len(own))]


# -- the benchmark -----------------------------------------------------------------------------------------

def run_dialogue(grounder: Any, *, ambiguous: int = 200, unambiguous: int = 200, seed: int = 0,
                 max_scenes: int = 120, progress: Callable[[str], None] | None = None) -> DialogueResults:
    """Simulated conversations on the ``bench`` corpus: at least `ambiguous` ambiguous instructions (every one
    of the scenes read) and the first `unambiguous` grounded ones."""
    from lpmtool import world
    from lpmtool.corpus.generated import generated_corpus
    from lpmtool.corpus.resolve import views_of

    say = progress or (lambda m: None)
    res = DialogueResults()
    t0 = time.perf_counter()
    n_scenes = 10
    while True:
        corpus = generated_corpus("bench", n_scenes=n_scenes, progress=say)
        amb = [i for i in corpus.instructions if i.status == "ambiguous"]
        if len(amb) >= ambiguous or n_scenes >= max_scenes:
            break
        n_scenes = min(max_scenes, int(n_scenes * ambiguous / max(1, len(amb))) + 2)
    una = [i for i in corpus.instructions if i.status == "grounded"][:unambiguous]
    res.scenes = n_scenes
    rng = random.Random(seed)
    cache: dict[str, tuple[list, float]] = {}
    for k, ins in enumerate(amb[:max(ambiguous, 0)] + una):
        if ins.scene not in cache:
            spec = world.load_spec(ins.spec)
            cache[ins.scene] = (views_of(world.get_ground_truth(ins.spec).objects), float(spec.table_size[1]))
        views, width = cache[ins.scene]
        res.dialogues.append(talk(grounder, ins, views, width, rng))
        if (k + 1) % 50 == 0:
            say(f"dialogue: {k + 1} conversations")
    res.seconds = time.perf_counter() - t0
    return res


def dialogue_table(summary: dict[str, Any]) -> str:
    """The markdown table of `DialogueResults.summary()`."""
    a, u = summary["ambiguous"], summary["unambiguous"]
    return "\n".join([
        "| instructions | n | ended right | questions per instruction | questions where none was needed |",
        "|---|---|---|---|---|",
        f"| ambiguous (simulated user answers) | {a['n']} | {a['success']:.1%} | {a['questions_per_instruction']:.2f} | |",
        f"| unambiguous | {u['n']} | {u['success']:.1%} | | {u['needless_questions']:.1%} |",
    ])
