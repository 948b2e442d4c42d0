"""A conversation: answers to the tool's own question, and pronouns across instructions.

    from lpmtool.conversation import Conversation
    talk = Conversation(Grounder())
    talk.say("scene01", "pick up the cup").result.clarification   # 'which cup: the green cup or the white cup?'
    turn = talk.say("scene01", "the white one")                    # an answer: resolved among the candidates
    turn.result.constraints, turn.answered.number                  # ['constraint:pick(c15)'], 1
    talk.say("scene01", "put it near the soccer ball")            # "it": the white cup

Each line is either an instruction (it starts with a command verb: pick, put, grab, place, ...) or, after an
``ambiguous`` status, an answer to that question. An answer is resolved **among the candidates only**:

- "both" (two candidates), "all of them", "all", "each of them": every candidate;
- "the first", "the second", ..., "the last": the alternatives in the order the question listed them;
- a candidate's id ("c15"), for candidates the question could not describe;
- a description: "the white one", "the leftmost", "the left one" or "the one on the left" (the leftmost
  candidate), "the one near the cup", "the green cup", "the second one from the left" (an ordinal among the candidates, by position), "the one closest to the ball".
  "one" is the question's noun, and a description without a noun gets it ("the leftmost" = "the leftmost
  cup"). It is grounded by the SG model in the world model of the question, restricted to the candidates
  (so "the leftmost" is the leftmost candidate), or, when it names a landmark ("near the cup"), in the whole
  world model, keeping the candidates it grounds to. An adaptive world model holds only what the instruction
  needed ("pick up the cup": the cups, and not their regions), so the LPM's configuration of the answer is
  perceived too, on the question's observation (one segmentation: the candidates keep their ids), when it asks
  for more: a landmark, or a property ("on the right": the regions).

The answer fixes the ambiguous phrase's referent; the instruction is resolved again (`lpmtool.reference`,
``fixed``) and either grounds, or asks its next question (another phrase), or, when the answer fits none or
several of the candidates, asks again among those it fits. After a grounded instruction the target of its last
command is the conversation's last referent: "it" / "them" in the first command of the next instruction refers
to it (`lpmtool.language.canonical`). A new instruction while a question is open drops the question.

Nothing here reads a scene's ground truth: answers are grounded by the same SG model on the same observation.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from typing import Any

import nltk

from lpmtool.errors import BadInput
from lpmtool.language import Phrase, parse_canonical, position_of, tokenize
from lpmtool.language import grammar as named_grammar
from lpmtool.language.canonical import rewrites
from lpmtool.reference import _commands, _leaf_np, _question, object_phrases, resolve

#: Answers that take every candidate ("both" only when there are two).
ALL_ANSWERS = {("all",), ("all", "of", "them"), ("them", "all"), ("each",), ("each", "of", "them"),
               ("all", "of", "those"), ("all", "three"), ("every", "one")}
BOTH_ANSWERS = {("both",), ("both", "of", "them"), ("both", "ones"), ("the", "two")}
ORDINALS = {"first": 0, "second": 1, "third": 2, "fourth": 3, "fifth": 4, "sixth": 5, "last": -1}
_ANSWER_WORDS = {"one", "ones", "of", "them", "both", "each", "every", "two", "three"} | set(ORDINALS)


@dataclass
class Question:
    """A question the conversation asked: its number, words, phrase and candidates (in the order listed)."""

    number: int
    text: str
    phrase: str
    candidates: list[str]
    listed: list[str]  # the candidates in the order the question names them (ordinal answers count these)

    def to_json(self) -> dict[str, Any]:
        return {"number": self.number, "text": self.text, "phrase": self.phrase, "candidates": self.candidates}


@dataclass
class Turn:
    """What one line did: its result, whether it answered a question (which) and whether it asks one."""

    said: str
    kind: str  # instruction | answer
    result: Any  # lpmtool.grounder.GroundResult
    answered: Question | None = None
    asked: Question | None = None
    chosen: list[str] = field(default_factory=list)  # the candidates an answer chose

    def to_json(self) -> dict[str, Any]:
        out = self.result.to_json()
        out.update({"said": self.said, "kind": self.kind, "chosen": self.chosen,
                    "answered": self.answered.to_json() if self.answered else None,
                    "question": self.asked.to_json() if self.asked else None})
        return out


@dataclass
class _Pending:
    """An open question: the instruction's parse and groundings, and what is decided so far."""

    question: Question
    result: Any
    tree: nltk.Tree
    links: dict[str, str | None]
    fixed: dict[str, list[str]]
    address: str  # the ambiguous object phrase
    scene: Any = None  # what the instruction was grounded in (`Grounder.source` reads it again for an answer)


class Conversation:
    """A conversation with one grounder (see the module docstring)."""

    def __init__(self, grounder: Any, *, complete: bool = False, true_ids: Any = None) -> None:
        self.grounder = grounder
        self.complete = complete
        self.true_ids = true_ids  # the true-id mapper passed to every grounding (display, scoring), or None
        self.pending: _Pending | None = None
        self.last_referent: tuple[nltk.Tree, list[str]] | None = None  # (its NP, its objects)
        self.questions = 0

    # -- one line ------------------------------------------------------------------------------------------------

    def say(self, scene: Any, text: str, *, complete: bool | None = None, true_ids: Any = None) -> Turn:
        """Ground an instruction or answer the open question, in `scene` (what `Grounder.ground` takes: an id, a
        folder, a `Source` or an `Observation`); `true_ids`: the true-id mapper for this line (default the
        conversation's own)."""
        complete = self.complete if complete is None else complete
        g = named_grammar(self.grounder.grammar)
        tokens = tokenize(text, None)
        first_tags = g.lexicon.get(tokens[0], ()) if tokens else ()
        if self.pending is not None and not any(t in ("VB", "VBT") for t in first_tags):
            return self._answer(text)
        self.pending = None
        return self._instruction(scene, text, complete, true_ids if true_ids is not None else self.true_ids)

    def _instruction(self, scene: Any, text: str, complete: bool, true_ids: Any = None) -> Turn:
        antecedent = self.last_referent[0] if self.last_referent else None
        canonical = parse_canonical(text, self.grounder.grammar, antecedent=antecedent)
        phrases = canonical.phrases()
        fixed = {copy: list(self.last_referent[1]) for copy, source in canonical.links.items()
                 if source is None and self.last_referent is not None}
        result = self.grounder.ground(scene, phrases, complete=complete, true_ids=true_ids)
        if canonical.links or fixed:
            t0 = time.perf_counter()
            self._resolve_again(result, canonical.links, fixed)
            result.timings["conversation_s"] = time.perf_counter() - t0
        return self._turn(text, "instruction", result, canonical.tree, canonical.links, fixed, scene=scene)

    def _turn(self, said: str, kind: str, result: Any, tree: nltk.Tree, links: dict[str, str | None],
              fixed: dict[str, list[str]], answered: Question | None = None, chosen: list[str] | None = None,
              scene: Any = None) -> Turn:
        turn = Turn(said, kind, result, answered=answered, chosen=list(chosen or []))
        if result.status == "ambiguous":
            address = self._ambiguous_address(result, links, fixed)
            self.questions += 1
            listed = [c for c in result.candidates if c in result.alternatives] or list(result.candidates)
            turn.asked = Question(self.questions, result.clarification or "",
                                  result.phrases.find(address).text if address else "",
                                  list(result.candidates), listed)
            self.pending = _Pending(turn.asked, result, tree, dict(links), dict(fixed), address, scene)
        else:
            self.pending = None
            if result.status == "grounded":
                self._remember(result, tree)
        return turn

    def _remember(self, result: Any, tree: nltk.Tree) -> None:
        """The last command's target becomes the conversation's last referent."""
        ops = object_phrases(result.phrases)
        commands = _commands(result.phrases, ops)
        if not commands:
            return
        target = commands[-1][2]
        ids = result.referents.get(target, [])
        if ids:
            self.last_referent = (tree[position_of(target)].copy(deep=True), list(ids))

    @staticmethod
    def _ambiguous_address(result: Any, links: dict[str, str | None], fixed: dict[str, list[str]]) -> str:
        """The address of the phrase an ambiguous result asks about (resolved again, without a question)."""
        roots = [s for s in result.nodes.get("/", []) if s.startswith("constraint:")]
        res = resolve(result.phrases, result.nodes, roots, result.world_model, links=links, fixed=fixed)
        return res.address or ""

    def _resolve_again(self, result: Any, links: dict[str, str | None], fixed: dict[str, list[str]]) -> None:
        wm = result.world_model
        roots = [s for s in result.nodes.get("/", []) if s.startswith("constraint:")]
        res = resolve(result.phrases, result.nodes, roots, wm, links=links, fixed=fixed,
                      describe=lambda np_text: self.grounder.describe(np_text, wm))
        result.status, result.constraints, result.message = res.status, res.constraints, res.message
        result.clarification, result.candidates = res.clarification, res.candidates
        result.alternatives, result.referents = res.alternatives, res.referents

    # -- answers -------------------------------------------------------------------------------------------------

    def _answer(self, text: str) -> Turn:
        pending = self.pending
        assert pending is not None
        q = pending.question
        t0 = time.perf_counter()
        chosen = self.choose(text, pending)
        result = replace(pending.result, timings=_answer_timings(pending.result))
        if len(chosen) == 1 or (chosen and _plural_answer(text)):
            fixed = {**pending.fixed, pending.address: chosen}
            self._resolve_again(result, pending.links, fixed)
            _timed_answer(result, time.perf_counter() - t0)
            tree = pending.tree
            if len(chosen) == 1 and chosen[0] in pending.result.alternatives:  # "it" is then "the white cup"
                tree = _with_phrase(tree, pending.address, pending.result.alternatives[chosen[0]],
                                    self.grounder.grammar)
            return self._turn(text, "answer", result, tree, pending.links, fixed, answered=q, chosen=chosen,
                              scene=pending.scene)
        # none, or several of the candidates: ask again among those it fits
        among = chosen or q.candidates
        op = next(o for o in object_phrases(result.phrases) if o.address == pending.address)
        result.status, result.constraints = "ambiguous", []
        result.candidates = list(among)
        result.alternatives = {c: a for c, a in pending.result.alternatives.items() if c in among}
        result.clarification = _question(op, list(among), result.alternatives)
        result.message = (f"{text!r} fits none of the candidates ({', '.join(q.candidates)})" if not chosen
                          else f"{text!r} fits {len(chosen)} of the candidates ({', '.join(chosen)})")
        _timed_answer(result, time.perf_counter() - t0)
        return self._turn(text, "answer", result, pending.tree, pending.links, pending.fixed, answered=q,
                          chosen=chosen, scene=pending.scene)

    def choose(self, text: str, pending: _Pending | None = None) -> list[str]:
        """The candidates an answer means (see the module docstring); [] when it fits none."""
        pending = pending or self.pending
        if pending is None:
            raise BadInput("there is no question to answer: say an instruction, e.g. 'pick up the cup'")
        q = pending.question
        words = tuple(tokenize(text, None))
        if words in ALL_ANSWERS:
            return list(q.candidates)
        if words in BOTH_ANSWERS:
            if len(q.candidates) != 2:
                raise BadInput(f"'both' fits two, but {q.phrase!r} has {len(q.candidates)} candidates "
                               f"({', '.join(q.candidates)}): say 'all of them' or describe one")
            return list(q.candidates)
        rest = words[1:] if words[:1] == ("the",) else words
        if rest and rest[0] in ORDINALS and (set(rest[1:]) <= {"one"} or set(rest[1:]) <= set(self._noun(pending).split())):
            i = ORDINALS[rest[0]]
            if i >= len(q.listed):
                raise BadInput(f"the question offered {len(q.listed)}: say 'the first' ... 'the "
                               f"{['first', 'second', 'third', 'fourth', 'fifth', 'sixth'][len(q.listed) - 1]}'")
            return [q.listed[i]]
        if len(words) == 1 and words[0] in q.candidates:
            return [words[0]]
        return self._describe(words, pending)

    def _noun(self, pending: _Pending) -> str:
        leaf = _leaf_np(pending.result.phrases.find(pending.address))
        return " ".join(w for w, t in leaf.words if t in ("NN", "NNS")) or "object"

    def _describe(self, words: tuple[str, ...], pending: _Pending) -> list[str]:
        """Ground a described answer among the candidates (module docstring)."""
        from lpmtool.world_model import WorldModel

        g = named_grammar(self.grounder.grammar)
        noun = self._noun(pending).split()
        out: list[str] = []
        for w in words:  # "one" is the question's noun
            out += noun if w == "one" else [w[:-1] if w == "ones" else w]
        if out and _tags(g, out[0]) & {"IN", "WDT"}:  # "near the cup", "that is on your left"
            out = ["the", *noun, *out]
        if not any(_tags(g, w) & {"NN", "NNS"} for w in out[:_head_end(g, out)]):
            end = _head_end(g, out)
            out = [*out[:end], *noun, *out[end:]]
        sides = rewrites().side_adjectives
        if len(out) > 3 and out[-3:-1] in (["on", "the"], ["on", "your"]) and out[-1] in sides and out[0] == "the":
            # among the candidates, "the one on the left" is the one furthest left, as "the left one" is (in an
            # instruction, "on the left" is the table's region)
            out = ["the", sides[out[-1]], *out[1:-3]]
        text = " ".join(out)
        try:
            canonical = parse_canonical(f"pick up {text}", self.grounder.grammar)
        except BadInput as exc:
            raise BadInput(f"{' '.join(words)!r} does not answer {pending.question.text!r}: {exc}") from None
        phrases = canonical.phrases()
        ops = object_phrases(phrases)
        if not ops:
            return []
        target = min(ops, key=lambda o: o.depth)
        wm = pending.result.world_model
        cands = pending.question.candidates
        # what the answer needs perceived besides the question's world model: a landmark ("near the cup"), or a
        # property the instruction did not ask for ("on the right": the candidates' regions)
        wm = self._with_answer_needs(phrases, wm, pending)
        if len(ops) == 1:  # no landmark: among the candidates only ("the leftmost" is the leftmost candidate)
            wm = WorldModel(scene_id=wm.scene_id, objects=[o for o in wm.objects if o.id in cands],
                            configuration=list(wm.configuration), timings={})
        nodes = self.grounder.sg.ground(phrases, wm, beam_width=self.grounder.beam_width).nodes
        found = [s.split(":", 1)[1] for s in nodes.get(target.address, []) if s.startswith("object:")]
        if phrases.selections:  # "the second one from the left", "the one closest to the ball": among the candidates
            nodes = dict(nodes)
            for address, sel in phrases.selections.items():
                among = sel.inner or address
                nodes[among] = [s for s in nodes.get(among, []) if s.split(":", 1)[-1] in cands]
            found = resolve(phrases, nodes, [], wm).referents.get(target.address, found)
        return [c for c in cands if c in found]


    def _with_answer_needs(self, phrases: Phrase, wm: Any, pending: _Pending) -> Any:
        """The question's world model with what the answer needs besides (its landmarks, the candidates'
        properties the instruction did not ask for): the LPM's configuration of the answer added to the question's, perceived on the same observation (its segmentation, so the candidates keep
        their ids; a remembering pipeline reuses it); the question's world model itself when nothing is
        missing (a complete one) or its observation is unknown."""
        if pending.scene is None:
            return wm
        extra = set(self.grounder.lpm.infer(phrases, beam_width=self.grounder.beam_width).root)
        if extra <= set(wm.configuration):
            return wm
        observation = self.grounder.source(pending.scene).observation
        return self.grounder.pipeline.perceive(observation, sorted(set(wm.configuration) | extra), defer_6dof=True)


def _answer_timings(result: Any) -> dict[str, Any]:
    """An answer runs no LPM and no perception: those are 0; its SG time is the answer's (`_timed_answer`)."""
    t = dict(result.timings)
    for key in ("t1_s", "t2_s", "t4_s"):
        if key in t:
            t[key] = 0.0
    t["perception"] = {}
    t.pop("shell_s", None)
    t.pop("shell_cpu_s", None)
    return t


def _timed_answer(result: Any, seconds: float) -> None:
    t = result.timings
    sg_key = "t5" if result.mode == "complete" else "t3"
    t[f"{sg_key}_s"] = t[f"{sg_key}_per_phrase_s"] = t["answer_s"] = t["end_to_end_s"] = seconds
    t[f"{sg_key}_phrases_s"] = {}


def _with_phrase(tree: nltk.Tree, address: str, np_text: str, grammar: str) -> nltk.Tree:
    """`tree` with the NP at `address` replaced by the parse of `np_text` (a checked alternative)."""
    try:
        np_tree = parse_canonical(f"pick up {np_text}", grammar).tree[0][2]
    except BadInput:
        return tree
    out = tree.copy(deep=True)
    out[position_of(address)] = np_tree
    return out


def _tags(g: Any, word: str) -> set[str]:
    return set(g.lexicon.get(word, ()))


def _head_end(g: Any, words: list[str]) -> int:
    """Where an NP's own words end (before a PP, a relative clause)."""
    for i, w in enumerate(words):
        if i and _tags(g, w) & {"IN", "WDT"}:
            return i
    return len(words)


def _plural_answer(text: str) -> bool:
    words = tuple(tokenize(text, None))
    return words in ALL_ANSWERS or words in BOTH_ANSWERS


__all__ = ["Conversation", "Phrase", "Question", "Turn"]
