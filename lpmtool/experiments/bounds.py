"""What each ratio of Table 3 could be on this corpus at most, and how much of it a run reaches.

Both ratios compare the same work on a smaller input, so each has a ceiling set by how much smaller the input is:

- *SG ratio T5/T3* (per phrase, ratio of the means over instructions, as Table 3). SG inference scores every
  candidate of Γ^S at every phrase; if its time were proportional to |Γ^S| (no fixed cost per phrase), the
  ratio would be mean |Γ^S(Υ)| / mean |Γ^S(Υ*)| over the instructions: that is the bound. |Γ^S| of a world
  model of n objects is n objects + the constants + n picks + 3·n·(n−1) places (`lpmtool.symbols.task_space`).
- *perception ratio T4/(T1+T2)*. Both runs segment the scene; adaptive perception then runs only the
  configuration's elements, on the candidates its semantics name (an independent symbol on every candidate, a
  conditional A|B: B on every candidate, A on B's positives; no unit twice on a candidate). The work a
  configuration cannot skip is segmentation plus, per unit, complete perception's mean per-candidate cost of
  that unit times the candidates it runs on, all measured on the complete run Υ of the scene (whose objects
  carry every property, so B's positives are known). A unit's candidates include those of the units that
  need it (pd:6dof chooses its model by label and geometry), and the per-candidate preparations (points,
  extent, oriented box: timed on their own by the pipeline) are costed once per candidate that any of the
  configuration's units reads them on. (Before 2026-12-16 the pipeline charged a preparation to whichever unit
  needed it first and the bound ignored pd:6dof's label and geometry: that bound was optimistic, 3.16 against
  this definition's value on the same run in docs/PERCEPTION.md.) Its share of Υ's total is what T2 could shrink to; with
  T1 = 0 the ratio could reach mean T4 / mean(share · T4): the bound.

A fraction of the bound near 1 means the run is dominated by the work the symbol spaces allow it to skip; well
below 1, by fixed costs (per phrase for the SG; language inference, Python and the segmentation floor for
perception).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

from lpmtool.perception.pipeline import NEEDS, PREPARATION_TIMING_KEY, PREPARATIONS, TIMING_KEY
from lpmtool.symbols import constant_symbols, parse_symbols
from lpmtool.symbols.task import PLACE_RELATIONS

#: element family -> the pipeline's unit and the property whose value decides a positive (None: every run)
_UNIT = {"cd": ("color", "color"), "gd": ("geometry", "geometry"), "ld": ("label", "label"),
         "rd": ("region", "region")}
_ELEMENT_UNIT = {"bd:non_oriented": "aabb", "bd:oriented": "obb", "pd:3dof": "pose3", "pd:6dof": "pose6"}


def sg_space_size(n_objects: int) -> int:
    """|Γ^S| of a world model with `n_objects` objects (the length of `task_space`)."""
    n = int(n_objects)
    return n + len(constant_symbols()) + n + len(PLACE_RELATIONS) * n * max(n - 1, 0)


def sg_bound(pairs: Iterable[tuple[int, int]]) -> float:
    """mean |Γ^S(Υ)| / mean |Γ^S(Υ*)| over (adaptive objects, complete objects) per instruction."""
    sizes = [(sg_space_size(a), sg_space_size(c)) for a, c in pairs]
    if not sizes:
        return math.nan
    return sum(c for _, c in sizes) / sum(a for a, _ in sizes)


def _unit_of(element: Any) -> str:
    if element.family in _UNIT:
        return _UNIT[element.family][0]
    return _ELEMENT_UNIT[element.name]


def _positive(element: Any, obj: Any) -> bool:
    """Is the complete world model's object positive for this element (every candidate for bd/pd)?"""
    if element.family in _UNIT:
        return obj.get(_UNIT[element.family][1]) == element.value
    return True


def unit_runs(configuration: Sequence[str], complete: Any) -> dict[str, int]:
    """Per unit, on how many candidates of `complete` (the complete world model Υ) the configuration runs it,
    and per preparation (``prep:points`` …), on how many candidates some unit reads it.

    The units a unit needs (`NEEDS`: pd:6dof's model is chosen by label and geometry) run on its candidates
    too; each preparation a unit reads (`PREPARATIONS`: a candidate's points, extent, oriented box) is computed
    once per candidate, whichever unit reads it."""
    symbols = parse_symbols(list(configuration))
    every = set(range(len(complete.objects)))
    runs: dict[str, set[int]] = {}
    for s in symbols:  # phase 1: independent elements and conditions on every candidate
        first = s.element if s.condition is None else s.condition
        runs.setdefault(_unit_of(first), set()).update(every)
    for s in symbols:  # phase 2: A of A|B on B's positives
        if s.condition is None:
            continue
        pos = {i for i, o in enumerate(complete.objects) if _positive(s.condition, o)}
        runs.setdefault(_unit_of(s.element), set()).update(pos)
    for unit, needs in NEEDS.items():
        for need in needs:
            if unit in runs:
                runs.setdefault(need, set()).update(runs[unit])
    preps: dict[str, set[int]] = {}
    for unit, cands in runs.items():
        for prep in PREPARATIONS[unit]:
            preps.setdefault(f"prep:{prep}", set()).update(cands)
    return {u: len(c) for u, c in {**runs, **preps}.items()}


def needed_share(configuration: Sequence[str], complete: Any) -> float:
    """The share of the complete run's measured work (its ``total_s``) that `configuration` cannot skip."""
    t = complete.timings
    n = max(len(complete.objects), 1)
    total = float(t.get("total_s", 0.0))
    if total <= 0:
        return math.nan
    work = float(t.get("segmentation_s", 0.0))
    for unit, k in unit_runs(configuration, complete).items():
        if unit.startswith("prep:"):
            key = PREPARATION_TIMING_KEY[unit.removeprefix("prep:")]
        else:  # a timing key that holds two units (bbox_s, pose_s) has their split as unit_<unit>_s
            key = f"unit_{unit}_s" if f"unit_{unit}_s" in t else TIMING_KEY[unit]
        work += float(t.get(key, 0.0)) * k / n
    return min(work / total, 1.0)


@dataclass
class Bounds:
    """The two ratios' bounds on a corpus and what a run measured (NaN where not measured)."""

    sg_bound: float
    sg_measured: float
    perception_bound: float
    perception_measured: float
    instructions: int

    @property
    def sg_fraction(self) -> float:
        return self.sg_measured / self.sg_bound if self.sg_bound else math.nan

    @property
    def perception_fraction(self) -> float:
        return self.perception_measured / self.perception_bound if self.perception_bound else math.nan

    def to_dict(self) -> dict[str, float]:
        return {**asdict(self), "sg_fraction": self.sg_fraction, "perception_fraction": self.perception_fraction}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Bounds:
        return cls(**{k: d[k] for k in cls.__dataclass_fields__})


def perception_bound(records: Sequence[Any], complete: Mapping[str, Any]) -> float:
    """mean T4 / mean(needed share · T4) over experiment 2's records (`complete`: scene -> Υ)."""
    num = den = 0.0
    for r in records:
        wm = complete.get(r.scene)
        share = needed_share(r.configuration, wm) if wm is not None else math.nan
        if math.isnan(share):
            continue
        num += r.t4_s
        den += share * r.t4_s
    return num / den if den > 0 else math.nan


def corpus_bounds(perception: Sequence[Any], grounding: Sequence[Any], complete: Mapping[str, Any],
                  measured: Mapping[str, float]) -> Bounds:
    """Bounds of an eval run (experiment 2 and 3 records, the complete world models) and its headline ratios."""
    return Bounds(sg_bound=sg_bound((r.adaptive_objects, r.complete_objects) for r in grounding),
                  sg_measured=float(measured.get("sg_ratio", math.nan)),
                  perception_bound=perception_bound(perception, complete),
                  perception_measured=float(measured.get("perception_ratio", math.nan)),
                  instructions=len(perception))


def bounds_markdown(b: Bounds) -> list[str]:
    """The summary's section: each ratio, its bound on this corpus, the fraction reached."""
    def f(x: float, digits: int = 2) -> str:
        return "—" if math.isnan(x) else f"{x:.{digits}f}"

    return [
        "## Ratios against their bounds", "",
        f"On these {b.instructions} instructions (`lpmtool.experiments.bounds`): the SG bound is mean |Γ^S(Υ)| / "
        "mean |Γ^S(Υ*)| (SG time proportional to the symbol space); the perception bound is mean T4 over the "
        "mean work a configuration cannot skip (segmentation + its units on the candidates it names, costed "
        "on the complete run), with T1 = 0.", "",
        "| ratio | measured | bound | fraction of the bound |", "|---|---|---|---|",
        f"| per-phrase SG T5/T3 | {f(b.sg_measured)} | {f(b.sg_bound)} | {f(b.sg_fraction)} |",
        f"| perception T4/(T1+T2) | {f(b.perception_measured)} | {f(b.perception_bound)} | "
        f"{f(b.perception_fraction)} |",
    ]
