"""Agreement between annotators, per symbol family (Cohen's kappa per pair, Krippendorff's alpha), and the list
of disagreements that the TUI's "disagreements" filter shows.

Items are binary decisions ``(instruction, space, node, symbol)``: did this coder put `symbol` on `node`? The
candidate symbols of an (instruction, space) are the symbols that at least one coder used anywhere in it (any
node). Why not the whole space: Γ^S has ~1,200 symbols for a 20-object scene and Γ^P 124 per node; with every
symbol as an item, the agreed "absent" decisions swamp the few that matter and kappa says ~1 for anything.
Restricting to the symbols someone chose keeps kappa about the decisions annotators actually made, and a symbol
that nobody chose anywhere in the instruction is not a decision anyone disagrees on.

An (instruction, space) counts only when at least two coders have a node map for it. The rule-based annotator
(gold) can take part as a coder called ``gold`` (`include_gold`), which measures how much people corrected it.
The statistics are NLTK's (`nltk.metrics.agreement.AnnotationTask`, binary distance).
"""

from __future__ import annotations

import itertools
from collections import defaultdict
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

from lpmtool.errors import BadInput

#: coder -> (instruction, space) -> node address -> symbols
NodeMaps = Mapping[str, Mapping[tuple[str, str], Mapping[str, Sequence[str]]]]
GOLD_CODER = "gold"


def symbol_family(space: str, symbol: str) -> str:
    """The family a symbol's agreement is reported under: ``cd`` or ``pd|gd`` for Γ^P, the kind (``object``,
    ``relation``, ``constraint``, ...) for Γ^S; ``invalid`` for a name outside its space."""
    if space == "perceptual":
        from lpmtool.symbols import parse_symbol

        try:
            return parse_symbol(symbol).family
        except BadInput:
            return "invalid"
    kind, sep, _ = symbol.partition(":")
    return kind if sep else "invalid"


@dataclass(frozen=True)
class Disagreement:
    """One decision the coders split on: who put `symbol` on `node` and who did not."""

    instruction: str
    space: str
    node: str
    symbol: str
    chosen_by: tuple[str, ...]
    not_chosen_by: tuple[str, ...]

    def to_dict(self) -> dict:
        return {"instruction": self.instruction, "space": self.space, "node": self.node, "symbol": self.symbol,
                "chosen_by": list(self.chosen_by), "not_chosen_by": list(self.not_chosen_by)}


@dataclass
class FamilyAgreement:
    """Agreement on the decisions of one symbol family of one space."""

    space: str
    family: str
    items: int
    positives: int
    alpha: float | None
    kappa: dict[tuple[str, str], float | None] = field(default_factory=dict)

    @property
    def mean_kappa(self) -> float | None:
        vals = [k for k in self.kappa.values() if k is not None]
        return sum(vals) / len(vals) if vals else None

    def to_dict(self) -> dict:
        return {"space": self.space, "family": self.family, "items": self.items, "positives": self.positives,
                "alpha": self.alpha, "mean_kappa": self.mean_kappa,
                "kappa": [{"coders": list(pair), "kappa": k} for pair, k in self.kappa.items()]}


@dataclass
class Agreement:
    """The result of `compute_agreement`: per-family and per-space statistics, and every disagreement."""

    coders: list[str]
    shared: int  # (instruction, space) pairs that at least two coders annotated
    families: list[FamilyAgreement]
    spaces: list[FamilyAgreement]  # family "all": every decision of the space
    disagreements: list[Disagreement]

    def disagreeing_instructions(self) -> set[str]:
        return {d.instruction for d in self.disagreements}

    def to_dict(self) -> dict:
        return {"coders": self.coders, "shared_items": self.shared,
                "spaces": [f.to_dict() for f in self.spaces],
                "families": [f.to_dict() for f in self.families],
                "disagreements": [d.to_dict() for d in self.disagreements],
                "disagreeing_instructions": sorted(self.disagreeing_instructions())}


def _decisions(maps: NodeMaps) -> tuple[dict[tuple[str, str, str, str], dict[str, bool]], int]:
    """(instruction, space, node, symbol) -> coder -> chosen, over (instruction, space) pairs of >= 2 coders."""
    by_key: dict[tuple[str, str], dict[str, Mapping[str, Sequence[str]]]] = defaultdict(dict)
    for coder, records in maps.items():
        for key, nodes in records.items():
            by_key[key][coder] = nodes
    out: dict[tuple[str, str, str, str], dict[str, bool]] = {}
    shared = 0
    for (iid, space), coded in sorted(by_key.items()):
        if len(coded) < 2:
            continue
        shared += 1
        universe = sorted({s for nodes in coded.values() for syms in nodes.values() for s in syms})
        addresses = sorted({a for nodes in coded.values() for a in nodes})
        for addr in addresses:
            for sym in universe:
                out[(iid, space, addr, sym)] = {c: sym in nodes.get(addr, ()) for c, nodes in coded.items()}
    return out, shared


def _stats(space: str, family: str, decisions: list[tuple[tuple, dict[str, bool]]],
           coders: list[str]) -> FamilyAgreement:
    from nltk.metrics.agreement import AnnotationTask

    triples = [(c, "\t".join(item), int(v)) for item, votes in decisions for c, v in votes.items()]
    positives = sum(1 for _, votes in decisions if any(votes.values()))
    alpha: float | None = None
    if triples:
        try:
            alpha = float(AnnotationTask(data=triples).alpha())
        except ZeroDivisionError:
            alpha = None
    kappa: dict[tuple[str, str], float | None] = {}
    for a, b in itertools.combinations(coders, 2):
        pair = [(c, "\t".join(item), int(votes[c])) for item, votes in decisions if a in votes and b in votes
                for c in (a, b)]
        if not pair:
            continue
        try:
            kappa[(a, b)] = float(AnnotationTask(data=pair).kappa_pairwise(a, b))
        except ZeroDivisionError:
            kappa[(a, b)] = None
    return FamilyAgreement(space, family, len(decisions), positives, alpha, kappa)


def compute_agreement(maps: NodeMaps) -> Agreement:
    """Agreement between the coders of `maps` (coder -> (instruction, space) -> node map)."""
    coders = sorted(maps)
    decisions, shared = _decisions(maps)
    by_family: dict[tuple[str, str], list] = defaultdict(list)
    by_space: dict[str, list] = defaultdict(list)
    disagreements = []
    for item, votes in decisions.items():
        iid, space, node, sym = item
        by_family[(space, symbol_family(space, sym))].append((item, votes))
        by_space[space].append((item, votes))
        if len(set(votes.values())) > 1:
            disagreements.append(Disagreement(iid, space, node, sym,
                                              tuple(c for c in sorted(votes) if votes[c]),
                                              tuple(c for c in sorted(votes) if not votes[c])))
    families = [_stats(sp, fam, d, coders) for (sp, fam), d in sorted(by_family.items())]
    spaces = [_stats(sp, "all", d, coders) for sp, d in sorted(by_space.items())]
    return Agreement(coders, shared, families, spaces, disagreements)


def corpus_node_maps(corpus_dir, annotators: Sequence[str] | None = None, *,
                     include_gold: bool = False) -> dict[str, dict[tuple[str, str], dict[str, list[str]]]]:
    """Read the annotators' latest node maps (and optionally gold) of a corpus directory, no lock taken."""
    from pathlib import Path

    from lpmtool.corpus.store import AnnotatorLog, list_annotators

    corpus_dir = Path(corpus_dir)
    names = list(annotators) if annotators is not None else list_annotators(corpus_dir)
    maps: dict[str, dict[tuple[str, str], dict[str, list[str]]]] = {}
    for name in names:
        maps[name] = {key: rec.nodes for key, rec in AnnotatorLog(corpus_dir, name).latest().items()}
    if include_gold:
        from lpmtool.corpus.records import GoldRecord
        from lpmtool.corpus.validate import read_jsonl

        gold_path = corpus_dir / "gold.jsonl"
        if not gold_path.exists():
            raise BadInput(f"{gold_path}: no gold file to compare with")
        gold = {}
        for where, obj in read_jsonl(gold_path, "gold"):
            rec = GoldRecord.from_json(obj, where)
            gold[(rec.instruction, rec.space)] = rec.nodes
        maps[GOLD_CODER] = gold
    return maps
