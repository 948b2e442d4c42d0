"""One annotator's editing session over a corpus: the node maps being edited, undo/redo, progress, filters and
saving. Headless (no Textual), so the TUI is a view over it and the tests can drive it directly.

What an annotator sees for an (instruction, space) is, in order: the latest record of their own file, else the
pre-annotation (the gold node map, which is the rule-based annotator's output; or empty maps with
``blank=True``, for blind double annotation when agreement is to be measured). Every completed edit is written at
once through the corpus's `AnnotatorLog` (one fsynced line per (instruction, space) touched), so a crash loses at
most the keystroke in flight. Undo and redo are edits too: they append the restored map, the log's
"latest line wins" rule does the rest, and nothing is ever removed from the file by the TUI.
"""

from __future__ import annotations

from collections.abc import Callable, Collection, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from datetime import datetime
from typing import Any, Protocol

from lpmtool.annotate_core.validation import check_symbol, record_problems
from lpmtool.errors import BadInput

SPACES = ("perceptual", "task")
#: filter id -> what the annotator reads in the filter menu
FILTERS: dict[str, str] = {
    "all": "all",
    "unreviewed": "not yet reviewed",
    "changed": "changed from gold",
    "disagree": "disagreements between annotators",
    "lowconf": "low model confidence",
}
LOW_CONFIDENCE = 0.6
#: instruction order id -> what the annotator reads (``lpmtool annotate --order``, the O key)
ORDERS: dict[str, str] = {
    "corpus": "corpus order",
    "uncertainty": "least model confidence first",
}

Key = tuple[str, str]  # (instruction id, space)


@dataclass(frozen=True)
class NodeState:
    """The node map of one (instruction, space) and whether the annotator marked it reviewed."""

    nodes: Mapping[str, tuple[str, ...]]
    reviewed: bool = False

    def with_node(self, address: str, symbols: Iterable[str]) -> NodeState:
        nodes = dict(self.nodes)
        nodes[address] = tuple(symbols)
        return NodeState(nodes, self.reviewed)

    def as_lists(self) -> dict[str, list[str]]:
        return {a: list(s) for a, s in self.nodes.items()}


@dataclass(frozen=True)
class Change:
    """One (instruction, space) going from `before` (None: never touched) to `after`; `address` is the node the
    annotator was on, so that undo can bring them back there."""

    instruction: str
    space: str
    before: NodeState | None
    after: NodeState
    address: str | None = None


@dataclass(frozen=True)
class Edit:
    """What one keystroke did: one or more changes, and a short description for the status line."""

    description: str
    changes: tuple[Change, ...]


class Log(Protocol):
    """What the session needs of `lpmtool.corpus.store.AnnotatorLog`."""

    path: Any

    def record(self, instruction_id: str, space: str, nodes: Mapping[str, Sequence[str]], reviewed: bool) -> Any: ...

    def latest(self) -> Mapping[Key, Any]: ...


class Suggester(Protocol):
    """A source of pre-annotations: the rule-based annotator's gold, or a trained model."""

    name: str

    def suggest(self, instruction: Any, space: str) -> Mapping[str, Sequence[str]] | None: ...

    def confidence(self, instruction: Any) -> float | None: ...


class GoldSuggester:
    """The rule-based annotator's node maps, as stored in ``gold.jsonl`` (`corpus/GUIDE.md` implemented)."""

    name = "rules"

    def suggest(self, instruction: Any, space: str) -> Mapping[str, Sequence[str]] | None:
        return getattr(instruction, space, None)

    def confidence(self, instruction: Any) -> float | None:
        return None


def _same(a: Mapping[str, Sequence[str]], b: Mapping[str, Sequence[str]]) -> bool:
    keys = set(a) | set(b)
    return all(set(a.get(k, ())) == set(b.get(k, ())) for k in keys)


@dataclass
class SaveStatus:
    saved: bool = True
    records_written: int = 0
    last_saved: str | None = None
    error: str | None = None


class AnnotationSession:
    """The editing state of one annotator over a loaded corpus.

    Parameters
    ----------
    instructions
        `lpmtool.corpus.Instruction`-like objects (``id, scene, text, phrases, perceptual, task``), with the gold
        node maps in ``perceptual`` / ``task``.
    log
        The annotator's `AnnotatorLog`, already holding its writer lock.
    others
        Other annotators' latest node maps, ``name -> (instruction, space) -> nodes`` (the disagreement filter).
    blank
        Start untouched instructions from empty node maps instead of the gold pre-annotation.
    object_ids
        ``scene id -> object ids``, or None while unknown; used to validate Γ^S symbols.
    suggesters
        Pre-annotation sources, first = default; `GoldSuggester` when not given.
    """

    def __init__(self, instructions: Sequence[Any], log: Log, *, others: Mapping[str, Mapping[Key, Any]] | None = None,
                 blank: bool = False, object_ids: Callable[[str], Collection[str] | None] | None = None,
                 suggesters: Sequence[Suggester] | None = None, annotator: str = "") -> None:
        self.instructions = list(instructions)
        self.index = {inst.id: n for n, inst in enumerate(self.instructions)}
        self.log = log
        self.annotator = annotator
        self.blank = blank
        self.object_ids = object_ids or (lambda scene: None)
        self.suggesters: list[Suggester] = list(suggesters) if suggesters else [GoldSuggester()]
        self.others = {name: {k: dict(v) for k, v in maps.items()} for name, maps in (others or {}).items()}
        self.state: dict[Key, NodeState] = {}
        self.orphans: list[str] = []
        for (iid, space), rec in log.latest().items():
            if iid not in self.index:
                self.orphans.append(f"{iid} ({space}): not in the corpus; kept in the file, not shown")
                continue
            self.state[(iid, space)] = NodeState({a: tuple(s) for a, s in rec.nodes.items()}, bool(rec.reviewed))
        self._reviewed = {iid for iid in {k[0] for k in self.state} if self._all_reviewed(iid)}
        self.undo_stack: list[Edit] = []
        self.redo_stack: list[Edit] = []
        self.status = SaveStatus()
        self._pending: list[tuple[str, str, NodeState]] = []
        self._problems: dict[str, list[str]] = {}

    # -- reading ---------------------------------------------------------------------------------------------
    def __len__(self) -> int:
        return len(self.instructions)

    def instruction(self, iid: str) -> Any:
        return self.instructions[self.index[iid]]

    def addresses(self, iid: str) -> list[str]:
        return self.instruction(iid).phrases.addresses()

    def gold(self, iid: str, space: str) -> dict[str, tuple[str, ...]]:
        inst = self.instruction(iid)
        gold = getattr(inst, space) or {}
        return {a: tuple(gold.get(a, ())) for a in inst.phrases.addresses()}

    def base(self, iid: str, space: str) -> NodeState:
        if self.blank:
            return NodeState({a: () for a in self.addresses(iid)}, False)
        return NodeState(self.gold(iid, space), False)

    def current(self, iid: str, space: str) -> NodeState:
        return self.state.get((iid, space)) or self.base(iid, space)

    def symbols(self, iid: str, space: str, address: str) -> tuple[str, ...]:
        return tuple(self.current(iid, space).nodes.get(address, ()))

    def touched(self, iid: str) -> bool:
        return any((iid, sp) in self.state for sp in SPACES)

    def _all_reviewed(self, iid: str) -> bool:
        return all((s := self.state.get((iid, sp))) is not None and s.reviewed for sp in SPACES)

    def is_reviewed(self, iid: str) -> bool:
        return iid in self._reviewed

    def progress(self) -> tuple[int, int]:
        """(reviewed, total) instructions; an instruction is reviewed when both its spaces are."""
        return len(self._reviewed), len(self.instructions)

    def changed_from_gold(self, iid: str) -> bool:
        return any((st := self.state.get((iid, sp))) is not None and not _same(st.nodes, self.gold(iid, sp))
                   for sp in SPACES)

    def disagreeing(self) -> set[str]:
        """Instructions where two annotators (this one included) have different node maps for a space."""
        out = set()
        coders = [self.others[n] for n in sorted(self.others)]
        mine = {k: st.nodes for k, st in self.state.items()}
        for key in {k for maps in [mine, *coders] for k in maps}:
            maps = [m[key] for m in [mine, *coders] if key in m]
            if len(maps) >= 2 and any(not _same(maps[0], m) for m in maps[1:]):
                out.add(key[0])
        return out

    def confidence(self, iid: str) -> float | None:
        for sug in self.suggesters:
            c = sug.confidence(self.instruction(iid))
            if c is not None:
                return c
        return None

    def has_confidence(self) -> bool:
        return any(getattr(s, "has_confidence", False) for s in self.suggesters)

    def matching(self, filter_id: str) -> list[int]:
        """Indices of the instructions a filter keeps, in corpus order."""
        if filter_id == "all":
            return list(range(len(self.instructions)))
        if filter_id == "unreviewed":
            return [n for n, i in enumerate(self.instructions) if i.id not in self._reviewed]
        if filter_id == "changed":
            return [n for n, i in enumerate(self.instructions) if self.touched(i.id) and self.changed_from_gold(i.id)]
        if filter_id == "disagree":
            ids = self.disagreeing()
            return [n for n, i in enumerate(self.instructions) if i.id in ids]
        if filter_id == "lowconf":
            out = []
            for n, i in enumerate(self.instructions):
                c = self.confidence(i.id)
                if c is not None and c < LOW_CONFIDENCE:
                    out.append(n)
            return out
        raise BadInput(f"unknown filter {filter_id!r} (use one of {', '.join(FILTERS)})")

    def ordered(self, rows: Iterable[int], order: str) -> list[int]:
        """Instruction indices in an order of `ORDERS`: ``corpus`` as given; ``uncertainty`` by rising model
        confidence (the least confident first: labelling those teaches a model most; active learning,
        measured in ``benchmarks/active_learning.py``), instructions without a confidence last, in corpus order."""
        if order == "corpus":
            return list(rows)
        if order == "uncertainty":
            def key(n: int) -> tuple[bool, float, int]:
                c = self.confidence(self.instructions[n].id)
                return c is None, 0.0 if c is None else c, n

            return sorted(rows, key=key)
        raise BadInput(f"unknown instruction order {order!r} (use one of {', '.join(ORDERS)})")

    def next_unreviewed(self, after: int, sequence: Sequence[int] | None = None) -> int | None:
        """The first instruction after index `after` that is not reviewed, going round `sequence` (instruction
        indices in the order shown; default: corpus order)."""
        seq = list(range(len(self.instructions))) if sequence is None else list(sequence)
        if not seq:
            return None
        start = seq.index(after) if after in seq else -1
        for k in range(1, len(seq) + 1):
            j = seq[(start + k) % len(seq)]
            if self.instructions[j].id not in self._reviewed:
                return j
        return None

    def problems(self, iid: str) -> list[str]:
        """What is wrong with this annotator's saved maps of an instruction (flagged in the TUI, never dropped)."""
        if iid not in self._problems:
            inst = self.instruction(iid)
            ids = self.object_ids(inst.scene)
            out = []
            for sp in SPACES:
                st = self.state.get((iid, sp))
                if st is not None:
                    out += [f"{sp}: {p}" for p in record_problems(sp, st.nodes, inst.phrases.addresses(),
                                                                  ids if sp == "task" else None)]
            if ids is None:
                return out  # not cached: recheck once the scene's objects are known
            self._problems[iid] = out
        return self._problems[iid]

    def suggestion(self, iid: str, space: str, source: int = 0) -> dict[str, tuple[str, ...]] | None:
        sug = self.suggesters[source].suggest(self.instruction(iid), space)
        if sug is None:
            return None
        return {a: tuple(sug.get(a, ())) for a in self.addresses(iid)}

    # -- editing ---------------------------------------------------------------------------------------------
    def check(self, iid: str, space: str, address: str, symbol: str) -> None:
        """`BadInput` if `symbol` may not go on this node (outside the space, unknown object, bad pair)."""
        if space not in SPACES:
            raise BadInput(f"unknown space {space!r}")
        if address not in self.addresses(iid):
            raise BadInput(f"{iid}: no phrase at address {address!r}")
        ids = self.object_ids(self.instruction(iid).scene) if space == "task" else None
        check_symbol(space, symbol, ids)

    def toggle(self, iid: str, space: str, address: str, symbol: str) -> Edit:
        syms = list(self.symbols(iid, space, address))
        if symbol in syms:
            syms.remove(symbol)
            desc = f"removed {symbol} from {address}"
        else:
            self.check(iid, space, address, symbol)
            syms.append(symbol)
            desc = f"added {symbol} to {address}"
        return self.set_node(iid, space, address, syms, desc)

    def set_node(self, iid: str, space: str, address: str, symbols: Iterable[str], description: str = "") -> Edit:
        symbols = list(dict.fromkeys(symbols))
        for s in symbols:
            if s not in self.symbols(iid, space, address):
                self.check(iid, space, address, s)
        before = self.state.get((iid, space))
        after = self.current(iid, space).with_node(address, symbols)
        return self._do(Edit(description or f"set {address}", (Change(iid, space, before, after, address),)))

    def clear_node(self, iid: str, space: str, address: str) -> Edit:
        return self.set_node(iid, space, address, [], f"cleared {address} ({space})")

    def clear_instruction(self, iid: str, spaces: Sequence[str] = SPACES) -> Edit:
        """Empty every node of the instruction in `spaces` (both by default): one edit, one undo."""
        changes = tuple(Change(iid, sp, self.state.get((iid, sp)),
                               NodeState({a: () for a in self.addresses(iid)}, self.current(iid, sp).reviewed))
                        for sp in spaces)
        return self._do(Edit(f"cleared every node of {iid} ({', '.join(spaces)})", changes))

    def carry_up(self, iid: str, space: str, address: str) -> Edit:
        """Set the node's symbols to those of its child phrases together, in child order (the usual start for a
        parent: the guide's parents mostly hold what their children ground to); a leaf phrase is refused."""
        try:
            phrase = self.instruction(iid).phrases.find(address)
        except KeyError:
            raise BadInput(f"{iid}: no phrase at address {address!r}") from None
        if not phrase.children:
            raise BadInput(f"{address} has no child phrase to copy from")
        syms = [s for child in phrase.children for s in self.symbols(iid, space, child.address)]
        return self.set_node(iid, space, address, syms, f"copied the child phrases' symbols up to {address}")

    def accept_node(self, iid: str, space: str, address: str, source: int = 0) -> Edit:
        sug = self.suggestion(iid, space, source)
        if sug is None:
            raise BadInput(f"no {self.suggesters[source].name} suggestion for {iid} ({space})")
        return self.set_node(iid, space, address, sug.get(address, ()),
                             f"accepted the {self.suggesters[source].name} suggestion for {address}")

    def accept_instruction(self, iid: str, source: int = 0) -> Edit:
        changes = []
        for sp in SPACES:
            sug = self.suggestion(iid, sp, source)
            if sug is None:
                continue
            for a, syms in sug.items():
                for s in syms:
                    self.check(iid, sp, a, s)
            before = self.state.get((iid, sp))
            reviewed = self.current(iid, sp).reviewed
            changes.append(Change(iid, sp, before, NodeState(sug, reviewed)))
        if not changes:
            raise BadInput(f"no {self.suggesters[source].name} suggestion for {iid}")
        return self._do(Edit(f"accepted the {self.suggesters[source].name} suggestion for the whole instruction",
                             tuple(changes)))

    def mark_reviewed(self, iid: str, reviewed: bool | None = None) -> Edit:
        """Mark both spaces reviewed (or toggle when `reviewed` is None)."""
        value = (not self.is_reviewed(iid)) if reviewed is None else reviewed
        changes = tuple(Change(iid, sp, self.state.get((iid, sp)),
                               NodeState(dict(self.current(iid, sp).nodes), value)) for sp in SPACES)
        return self._do(Edit(f"marked {iid} {'reviewed' if value else 'not reviewed'}", changes))

    def undo(self) -> Edit | None:
        if not self.undo_stack:
            return None
        edit = self.undo_stack.pop()
        inverse = tuple(Change(c.instruction, c.space, c.after,
                               c.before or self.base(c.instruction, c.space), c.address)
                        for c in reversed(edit.changes))
        self._apply(inverse)
        self.redo_stack.append(edit)
        return Edit(f"undid: {edit.description}", inverse)

    def redo(self) -> Edit | None:
        if not self.redo_stack:
            return None
        edit = self.redo_stack.pop()
        self._apply(edit.changes)
        self.undo_stack.append(edit)
        return Edit(f"redid: {edit.description}", edit.changes)

    def _do(self, edit: Edit) -> Edit:
        self._apply(edit.changes)
        self.undo_stack.append(edit)
        self.redo_stack.clear()
        return edit

    def _apply(self, changes: Iterable[Change]) -> None:
        for c in changes:
            self.state[(c.instruction, c.space)] = c.after
            self._problems.pop(c.instruction, None)
            if self._all_reviewed(c.instruction):
                self._reviewed.add(c.instruction)
            else:
                self._reviewed.discard(c.instruction)
            self._pending.append((c.instruction, c.space, c.after))
        self.flush()

    @property
    def pending(self) -> int:
        """How many (instruction, space) records are edited in memory but not yet on disk."""
        return len({(iid, sp) for iid, sp, _ in self._pending})

    def flush(self) -> bool:
        """Write every pending record (durably); on an OS error keep them pending and say so in `status`.

        Only the latest state per (instruction, space) is written (older pending states would be overwritten
        by it anyway), so a retry after a full disk writes each record once.
        """
        if len(self._pending) > 1:
            latest = {(iid, sp): st for iid, sp, st in self._pending}
            self._pending = [(iid, sp, st) for (iid, sp), st in latest.items()]
        while self._pending:
            iid, space, st = self._pending[0]
            try:
                self.log.record(iid, space, st.as_lists(), st.reviewed)
            except OSError as exc:
                self.status.saved = False
                self.status.error = f"not saved: {exc.strerror or exc} ({self.pending} pending, retried on the " \
                                    "next edit)"
                return False
            self._pending.pop(0)
            self.status.records_written += 1
        self.status.saved = True
        self.status.error = None
        self.status.last_saved = datetime.now().strftime("%H:%M:%S")
        return True

    @property
    def log_path(self) -> Any:
        return self.log.path

    # -- where the annotator was (resume) ------------------------------------------------------------------------
    def resume_point(self) -> tuple[int, str, str] | None:
        """(instruction index, node address, space) saved by `save_resume_point`, when it still fits the corpus."""
        from lpmtool.corpus.store import read_resume

        point = read_resume(self.log.path)
        if point is None or point.get("instruction") not in self.index:
            return None
        idx = self.index[point["instruction"]]
        address = point.get("node") if point.get("node") in self.addresses(point["instruction"]) else "/"
        space = point.get("space") if point.get("space") in SPACES else "perceptual"
        return idx, address, space

    def save_resume_point(self, iid: str, address: str, space: str) -> bool:
        """Remember where the annotator is (``annotators/<name>.resume.json``); False when it cannot be written
        (never an error: the annotations themselves are what must be saved)."""
        from lpmtool.corpus.store import write_resume

        try:
            write_resume(self.log.path, {"instruction": iid, "node": address, "space": space})
        except OSError:
            return False
        return True


@dataclass
class OpenedCorpus:
    """What `open_session` read, for the TUI's title and warnings."""

    corpus_dir: Any
    annotator: str
    repaired: str | None = None
    others: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)


def open_session(corpus_dir: Any = None, annotator: str | None = None, *, blank: bool = False,
                 scene_objects: Callable[[str], frozenset[str]] | None = None,
                 suggesters: Sequence[Suggester] | None = None) -> tuple[AnnotationSession, OpenedCorpus]:
    """Load a corpus (gold only), take the annotator's writer lock and read their file and everyone else's.

    Raises `BadInput` for an invalid corpus or annotator file (``file:line: what is wrong``) and when another
    ``lpmtool annotate`` holds the annotator's file. The caller releases the lock with
    ``session.log.release()``.
    """
    import getpass
    from pathlib import Path

    from lpmtool.corpus import load_corpus
    from lpmtool.corpus.store import (
        AnnotatorLog,
        annotator_path,
        check_annotator_name,
        list_annotators,
        read_log,
    )
    from lpmtool.paths import corpus_dir as default_corpus_dir

    path = Path(corpus_dir) if corpus_dir is not None else default_corpus_dir()
    if not (path / "instructions.jsonl").exists():
        raise BadInput(f"{path}: not a corpus directory (no instructions.jsonl); build one with `lpmtool corpus build`")
    name = check_annotator_name(annotator or _default_annotator(getpass))
    from lpmtool.corpus.validate import default_scene_objects

    resolve = scene_objects or default_scene_objects(path)
    corpus = load_corpus(path, annotators=[], scene_objects=resolve)
    log = AnnotatorLog(path, name)
    log.acquire()  # BadInput naming the other process when the file is open elsewhere
    try:
        opened = OpenedCorpus(path, name, log.repaired)
        others = {}
        for other in list_annotators(path):
            if other == name:
                continue
            try:  # someone else's file mid-write or broken: bad lines skipped, not a reason to refuse ours
                good, notice = read_log(annotator_path(path, other))
            except OSError as exc:
                opened.warnings.append(f"ignored annotator {other}: {exc.strerror or exc}")
                continue
            if notice:
                opened.warnings.append(notice)
            others[other] = {(obj["instruction"], obj["space"]): obj["nodes"] for _, obj in good}
        opened.others = sorted(others)

        def object_ids(scene: str) -> frozenset[str] | None:
            try:
                return resolve(scene)
            except BadInput:
                return None

        session = AnnotationSession(corpus.instructions, log, others=others, blank=blank, object_ids=object_ids,
                                    suggesters=suggesters, annotator=name)
    except BaseException:
        log.release()
        raise
    return session, opened


def _default_annotator(getpass: Any) -> str:
    import re

    try:
        user = getpass.getuser()
    except Exception:  # no login name in a container: fall back to a fixed name
        user = "annotator"
    user = re.sub(r"[^A-Za-z0-9_.-]", "_", user) or "annotator"
    return user if user != "gold" else "annotator"
