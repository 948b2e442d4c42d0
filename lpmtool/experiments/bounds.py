"""What each ratio of Table 3 could be at most on this run's measured costs, and how much of it the run reaches.

Each bound comes from a cost model fitted on the run itself (shared/ARCHITECTURE.md, "Measurements"), not from
counting symbols:

- *perception ratio T4/(T1+T2)*. The pipeline logs every batch it runs (`WorldModel.unit_calls`: unit or
  preparation, candidates, seconds). Per unit (colour, geometry, label, region, the boxes, the poses) and per
  preparation (points, extent, oriented box) a cost ``fixed + per_candidate · n`` is fitted (non-negative least
  squares, `fit_cost`) on the batches of every adaptive and complete world model of the run. A configuration
  cannot skip segmentation (its measured median) nor, per unit it needs, one call's fixed cost plus the
  per-candidate cost times the candidates its semantics name (`unit_runs`: an independent symbol on every
  candidate, a conditional A|B: B on every candidate and A on B's positives, no unit twice on a candidate; the
  label and geometry pd:6dof chooses its model by; each preparation once per candidate that a unit reads it
  on; B's positives taken from the complete run Υ, whose objects carry every property). With T1 = 0, the ratio
  could reach mean T4 / mean(that cost): the *bound*. Two more figures: the *ceiling* prices the units at
  their per-candidate costs alone (what the ratio could reach if every fixed cost per call were gone), and
  the ratio and bound *without segmentation* (the work both sides share, left out of numerator and
  denominator alike; labelled as such wherever it is printed).
- *SG ratio T5/T3* (per phrase, ratio of the means over instructions, as Table 3). A cost per phrase
  ``fixed + per_object · n + per_place · 3n(n−1)`` is fitted on the run's T3 and T5 samples together (|Γ^S| of
  a world model of n objects: n objects, the constants, n picks, 3·n·(n−1) places; an object row costs far
  more than a place row). The bound is mean cost(Υ) / mean cost(Υ*) over the instructions; the ceiling leaves
  the fixed cost per phrase out. `sg_bound`, the old counting bound (|Γ^S(Υ)| / |Γ^S(Υ*)|, SG time
  proportional to the number of symbols), is kept as `sg_symbol_bound` for comparison: it priced an object
  row like a place row and so promised ratios this design cannot reach.

A fraction of the bound near 1 means the run does no more than its measured units require; well below 1, time
goes to what the model leaves out (language inference T1, the pipeline's own bookkeeping, Python between the
units). A bound well below its ceiling means fixed costs per call dominate.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from lpmtool.perception.pipeline import (
    NEEDS,
    PREPARATION_TIMING_KEY,
    PREPARATIONS,
    SHAPE_UNIT,
    TIMING_KEY,
    needed,
)
from lpmtool.perception.recognition import CONFIDENT, shape_kinds
from lpmtool.symbols import constant_symbols, parse_symbols, selecting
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
    """The symbol-counting bound of earlier runs: mean |Γ^S(Υ)| / mean |Γ^S(Υ*)| over (adaptive objects,
    complete objects) per instruction (SG time proportional to the number of symbols)."""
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


def unit_runs(configuration: Sequence[str], complete: Any, posed: Sequence[str] | None = None) -> dict[str, int]:
    """Per unit, on how many candidates of `complete` (the complete world model Υ) the configuration runs it,
    and per preparation (``prep:points`` …), on how many candidates some unit reads it.

    The units a unit needs (`NEEDS`: pd:6dof's model is chosen by label and geometry) run on its candidates
    too; each preparation a unit reads (`PREPARATIONS`: a candidate's points, extent, oriented box) is computed
    once per candidate, whichever unit reads it. `posed` (demand-driven pose: the ids the constraints named and
    the run registered after grounding): pd:6dof is answered by pd:3dof on its candidates, and registers only
    these."""
    symbols = parse_symbols(list(configuration))
    every = set(range(len(complete.objects)))
    runs: dict[str, set[int]] = {}

    def unit(element: Any) -> str:
        name = _unit_of(element)
        return "pose3" if name == "pose6" and posed is not None else name

    for s in symbols:  # phase 1: independent elements and conditions on every candidate
        first = s.element if s.condition is None else s.condition
        runs.setdefault(unit(first), set()).update(every)
    for s in symbols:  # phase 2: A of A|B on B's positives
        if s.condition is None:
            continue
        pos = {i for i, o in enumerate(complete.objects) if _positive(s.condition, o)}
        runs.setdefault(unit(s.element), set()).update(pos)
    if posed:  # after grounding: the named objects (same segmentation, so the same ids in Υ)
        wanted = set(posed)
        runs.setdefault("pose6", set()).update(i for i, o in enumerate(complete.objects) if o.id in wanted)
    for unit, needs in NEEDS.items():
        for need in needs:
            if unit in runs:  # (pd:6dof's model: the geometry chooses it only where the label names no kind)
                on = {i for i in runs[unit] if needed(unit, need, complete.objects[i].get("label"))}
                if on:
                    runs.setdefault(need, set()).update(on)
    checked = _shape_checked(symbols, complete, runs) if runs.get("label") else set()
    if checked:
        runs[SHAPE_UNIT] = checked
    preps: dict[str, set[int]] = {}
    for unit, cands in runs.items():
        for prep in PREPARATIONS[unit]:
            preps.setdefault(f"prep:{prep}", set()).update(cands)
    return {u: len(c) for u, c in {**runs, **preps}.items()}


def _shape_checked(symbols: Sequence[Any], complete: Any, runs: Mapping[str, set[int]]) -> set[int]:
    """The candidates the label's shape check (`pipeline.SHAPE_UNIT`) runs on: of those the label runs on, the
    ones Υ labels with a shape kind at the network's confidence (`recognition.CONFIDENT`; an unsure candidate
    is settled by its model fits in the label unit), where the value matters: a symbol asks for a shape label
    there, the geometry or the 6-DOF pose reads it, or Υ* keeps the candidate."""
    shapes = set(shape_kinds())
    objects = complete.objects

    def asks_shape(element: Any) -> bool:
        return element is not None and element.family == "ld" and element.value in shapes

    matters = set(runs.get("geometry", set())) | set(runs.get("pose6", set()))
    for s in symbols:
        if asks_shape(s.condition) or (asks_shape(s.element) and s.condition is None):
            matters |= runs["label"]
        elif asks_shape(s.element):
            matters |= {i for i, o in enumerate(objects) if _positive(s.condition, o)}
    for s in selecting(symbols):  # Υ*: the candidates positive for a selecting symbol
        matters |= {i for i, o in enumerate(objects) if _positive(s.element, o)
                    and (s.condition is None or _positive(s.condition, o))}
    return {i for i in runs["label"] & matters if objects[i].get("label") in shapes
            and max((objects[i].get("label_scores") or {"": 0.0}).values()) >= CONFIDENT}


def needed_share(configuration: Sequence[str], complete: Any) -> float:
    """The share of the complete run's measured work (its ``total_s``) that `configuration` cannot skip, each
    unit priced at the complete run's cost per candidate (fixed costs spread over all candidates: the bound of
    earlier runs, optimistic where an adaptive run pays a call's fixed cost on a few candidates)."""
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


@dataclass(frozen=True)
class Cost:
    """Seconds of one call: ``fixed_s + per_item_s · items + per_place_s · places`` (fitted by `fit_cost`), with
    the fit's quality: the root mean square of its residuals (``rms_s``, over the samples it kept), the median
    of |residual| / measured (``median_error``) and how many samples it set aside as stalls (``stalls``)."""

    fixed_s: float
    per_item_s: float
    per_place_s: float = 0.0
    samples: int = 0
    rms_s: float = math.nan
    median_error: float = math.nan
    stalls: int = 0

    def __call__(self, items: float, places: float = 0.0, *, fixed: bool = True) -> float:
        return (self.fixed_s if fixed else 0.0) + self.per_item_s * items + self.per_place_s * places

    def to_dict(self) -> dict[str, float]:
        return asdict(self)


def fit_cost(samples: Sequence[tuple[float, ...]], *, places: bool = False) -> Cost:
    """Non-negative least squares of seconds on (1, items[, places]) over `samples` of (items[, places], s).

    One refit without the samples far above the first fit (residual over 5 median absolute deviations: a call
    the shared machine preempted) keeps a single stall from setting a unit's fixed cost. (A fit of relative
    residuals was tried: under load, where a batch's time has a long right tail, it sat low and predicted the
    adaptive runs' T2 at 0.62 of their measured time against 0.88 for this one, `benchmarks/bounds.py --scene
    scene05` at load 14.)"""
    from scipy.optimize import nnls

    rows = [(1.0, float(x[0]), float(x[1]) if places else 0.0, float(x[-1])) for x in samples]
    if not rows:
        return Cost(math.nan, math.nan, math.nan if places else 0.0, 0)
    a = np.array([r[:3] for r in rows]) if places else np.array([r[:2] for r in rows])
    y = np.array([r[3] for r in rows])
    coef, _ = nnls(a, y)
    resid = y - a @ coef
    mad = float(np.median(np.abs(resid - np.median(resid))))
    keep = resid <= np.median(resid) + 5 * max(mad, 1e-9)
    if keep.sum() >= a.shape[1] and not keep.all():
        coef, _ = nnls(a[keep], y[keep])
    else:
        keep = np.ones(len(y), dtype=bool)
    resid = (y - a @ coef)[keep]
    return Cost(float(coef[0]), float(coef[1]), float(coef[2]) if places else 0.0, len(rows),
                rms_s=float(np.sqrt(np.mean(resid ** 2))),
                median_error=float(np.median(np.abs(resid) / np.maximum(y[keep], 1e-12))),
                stalls=int(len(y) - keep.sum()))


def perception_costs(world_models: Iterable[Any], calls: Iterable[tuple[str, int, float]] = ()) -> dict[str, Cost]:
    """Per unit (and ``prep:<preparation>``): its cost fitted on every batch the world models' runs logged, and
    on `calls` (batches logged elsewhere: the registrations a demand-driven run made after grounding).

    Fit on both configurations of a run (complete and adaptive): a complete run's batches hold every candidate,
    an adaptive run's often one or two, and a fixed cost per call fitted on large batches alone is not what a
    small batch pays (the 6-DOF unit's fixed cost came out at 39 ms from the complete batches, and every
    deferred registration of one object was priced at it: a "bound" of 1.38 below a measured 2.49)."""
    samples: dict[str, list[tuple[int, float]]] = {}
    for unit, n, seconds in [c for wm in world_models for c in getattr(wm, "unit_calls", ()) or ()] + list(calls):
        samples.setdefault(unit, []).append((n, seconds))
    return {unit: fit_cost(xs) for unit, xs in sorted(samples.items())}


def adaptive_cost(configuration: Sequence[str], complete: Any, costs: Mapping[str, Cost], *,
                  fixed: bool = True, posed: Sequence[str] | None = None) -> float:
    """Seconds the units of `configuration` cannot do without on the scene of `complete` (segmentation not
    included): per unit it needs, one call on the candidates its semantics name (`unit_runs`; `posed`: the
    objects a demand-driven run registered after grounding)."""
    total = 0.0
    for unit, k in unit_runs(configuration, complete, posed).items():
        if k and unit in costs:
            total += costs[unit](k, fixed=fixed)
    return total


def _segmentation_s(record: Any, side: str, complete: Any) -> float:
    v = float(getattr(record, f"{side}_segmentation_s", math.nan))
    if math.isnan(v) and complete is not None:  # a toolkit whose world models do not time it: nothing shared
        v = float(complete.timings.get("segmentation_s", 0.0))
    return v


def sg_places(n_objects: int) -> int:
    """Place symbols of a world model of `n_objects` objects (3·n·(n−1))."""
    n = int(n_objects)
    return len(PLACE_RELATIONS) * n * max(n - 1, 0)


def sg_costs(grounding: Sequence[Any]) -> Cost:
    """The SG's cost per phrase, fitted on the run's T3 (Υ*) and T5 (Υ) samples: fixed + per object + per place."""
    samples = []
    for r in grounding:
        for n, t in ((r.adaptive_objects, r.t3_phrase_s), (r.complete_objects, r.t5_phrase_s)):
            if t is not None and math.isfinite(float(t)):
                samples.append((n, sg_places(n), float(t)))
    return fit_cost(samples, places=True)


@dataclass
class Bounds:
    """The two ratios' bounds on a run and what the run measured (NaN where not measured).

    ``*_bound``: the measured-cost bound (fixed and per-candidate costs); ``*_ceiling``: per-candidate costs
    alone (every fixed cost per call gone); ``perception_ex_seg_*``: the ratio and bound with segmentation,
    the work both sides share, left out; ``sg_symbol_bound``: the counting bound of earlier runs."""

    sg_bound: float
    sg_measured: float
    perception_bound: float
    perception_measured: float
    instructions: int
    sg_ceiling: float = math.nan
    sg_symbol_bound: float = math.nan
    perception_ceiling: float = math.nan
    perception_ex_seg_measured: float = math.nan
    perception_ex_seg_bound: float = math.nan
    #: the cost model's prediction of each configuration's measured time, predicted / measured over the
    #: instructions (median and largest): T2 (segmentation + the units the bound charges) and T4 (segmentation
    #: + the complete run's logged batches). The bound is at least measured / max T2 ratio: where the model
    #: predicts every T2 within X% (max ≤ 1 + X), the bound cannot fall more than that below the measured ratio
    t2_predicted_median: float = math.nan
    t2_predicted_max: float = math.nan
    t4_predicted_median: float = math.nan
    t4_predicted_max: float = math.nan
    costs: dict[str, dict[str, float]] = field(default_factory=dict)  # unit (or "sg") -> `Cost.to_dict`

    @property
    def sg_fraction(self) -> float:
        return self.sg_measured / self.sg_bound if self.sg_bound else math.nan

    @property
    def perception_fraction(self) -> float:
        return self.perception_measured / self.perception_bound if self.perception_bound else math.nan

    @property
    def perception_ex_seg_fraction(self) -> float:
        b = self.perception_ex_seg_bound
        return self.perception_ex_seg_measured / b if b else math.nan

    def to_dict(self) -> dict[str, Any]:
        return {**asdict(self), "sg_fraction": self.sg_fraction, "perception_fraction": self.perception_fraction,
                "perception_ex_seg_fraction": self.perception_ex_seg_fraction}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Bounds:
        """From `to_dict` (a results.json of an earlier run lacks the newer fields: NaN)."""
        return cls(**{k: d[k] for k in cls.__dataclass_fields__ if k in d})


def batches_cost(calls: Iterable[tuple[str, int, float]], costs: Mapping[str, Cost]) -> float:
    """What the cost model predicts for a run's logged batches (unit, candidates, seconds)."""
    return sum(costs[unit](n) for unit, n, _ in calls if unit in costs and n)


def _median(xs: Sequence[float]) -> float:
    return float(np.median(xs)) if len(xs) else math.nan


def _ratio(num: float, den: float) -> float:
    return num / den if den > 0 and math.isfinite(num) and math.isfinite(den) else math.nan


def corpus_bounds(perception: Sequence[Any], grounding: Sequence[Any], complete: Mapping[str, Any],
                  measured: Mapping[str, float], adaptive: Iterable[Any] = ()) -> Bounds:
    """Bounds of a run from its cost model: experiment 2 records (`perception`), experiment 3 records
    (`grounding`), the complete world models (`complete`: scene -> Υ), the adaptive ones (`adaptive`: their
    logged batches join the fit) and the run's headline ratios (`measured`)."""
    pose_calls = [tuple(c) for g in grounding for c in getattr(g, "pose_calls", ()) or ()]
    costs = perception_costs([*complete.values(), *adaptive], pose_calls)
    t4 = t12 = t4_ex = t12_ex = need = need_ex = need_per_item = 0.0
    counted = 0
    predicted2: list[float] = []
    predicted4: list[float] = []
    for r in perception:
        wm = complete.get(r.scene)
        if wm is None:
            continue
        seg2, seg4 = _segmentation_s(r, "t2", wm), _segmentation_s(r, "t4", wm)
        posed = getattr(r, "posed", None)
        units = adaptive_cost(r.configuration, wm, costs, posed=posed)
        if not all(math.isfinite(x) for x in (seg2, seg4, units)):
            continue
        counted += 1
        t4 += r.t4_s
        t12 += getattr(r, "t1_s", 0.0) + getattr(r, "t2_s", 0.0)
        t4_ex += r.t4_s - seg4
        t12_ex += getattr(r, "t1_s", 0.0) + getattr(r, "t2_s", 0.0) - seg2
        need += seg2 + units
        need_ex += units
        if r.t2_s > 0 and r.t4_s > 0:
            predicted2.append((seg2 + units) / r.t2_s)
            predicted4.append((seg4 + batches_cost(wm.unit_calls, costs)) / r.t4_s)
        need_per_item += seg2 + adaptive_cost(r.configuration, wm, costs, fixed=False, posed=posed)
    sg = sg_costs(grounding)
    sg_a = sum(sg(r.adaptive_objects, sg_places(r.adaptive_objects)) for r in grounding)
    sg_c = sum(sg(r.complete_objects, sg_places(r.complete_objects)) for r in grounding)
    sg_a0 = sum(sg(r.adaptive_objects, sg_places(r.adaptive_objects), fixed=False) for r in grounding)
    sg_c0 = sum(sg(r.complete_objects, sg_places(r.complete_objects), fixed=False) for r in grounding)
    return Bounds(sg_bound=_ratio(sg_c, sg_a),
                  sg_measured=float(measured.get("sg_ratio", math.nan)),
                  perception_bound=_ratio(t4, need) if counted else math.nan,
                  perception_measured=float(measured.get("perception_ratio", math.nan)),
                  instructions=len(perception),
                  sg_ceiling=_ratio(sg_c0, sg_a0),
                  sg_symbol_bound=sg_bound((r.adaptive_objects, r.complete_objects) for r in grounding),
                  perception_ceiling=_ratio(t4, need_per_item) if counted else math.nan,
                  perception_ex_seg_measured=_ratio(t4_ex, t12_ex) if counted else math.nan,
                  perception_ex_seg_bound=_ratio(t4_ex, need_ex) if counted else math.nan,
                  t2_predicted_median=_median(predicted2), t2_predicted_max=max(predicted2, default=math.nan),
                  t4_predicted_median=_median(predicted4), t4_predicted_max=max(predicted4, default=math.nan),
                  costs={**{u: c.to_dict() for u, c in costs.items()}, **({"sg": sg.to_dict()} if grounding else {})})


def bounds_markdown(b: Bounds) -> list[str]:
    """The summary's section: each ratio, its measured-cost bound, the fraction reached, the fitted costs."""
    def f(x: float, digits: int = 2) -> str:
        return "—" if x is None or not math.isfinite(x) else f"{x:.{digits}f}"

    lines = [
        "## Ratios against their bounds", "",
        f"On these {b.instructions} instructions (`lpmtool.experiments.bounds`), from costs fitted on this run: "
        "the perception bound is mean T4 over the mean work a configuration cannot skip (segmentation + one "
        "call of each unit it needs, fixed cost plus per-candidate cost times the candidates it names), with "
        "T1 = 0; the SG bound is the mean fitted cost per phrase on Υ over that on Υ* (fixed + per object + "
        "per place). *Ceiling*: the same with every fixed cost per call left out.", "",
        "| ratio | measured | bound | fraction of the bound | ceiling (no fixed costs) |", "|---|---|---|---|---|",
        f"| per-phrase SG T5/T3 | {f(b.sg_measured)} | {f(b.sg_bound)} | {f(b.sg_fraction)} | {f(b.sg_ceiling)} |",
        f"| perception T4/(T1+T2) | {f(b.perception_measured)} | {f(b.perception_bound)} | "
        f"{f(b.perception_fraction)} | {f(b.perception_ceiling)} |",
        f"| perception without segmentation (the work both share, left out of both sides) | "
        f"{f(b.perception_ex_seg_measured)} | {f(b.perception_ex_seg_bound)} | {f(b.perception_ex_seg_fraction)} "
        "| — |",
    ]
    if math.isfinite(b.sg_symbol_bound):
        lines += ["", f"The symbol-counting SG bound of earlier runs (|Γ^S(Υ)| / |Γ^S(Υ*)|) would be "
                  f"{f(b.sg_symbol_bound)}: it prices an object row like a place row."]
    if math.isfinite(b.t2_predicted_max):
        lines += ["", f"The cost model against the run (predicted / measured time per instruction): adaptive T2 "
                  f"median {f(b.t2_predicted_median)}, largest {f(b.t2_predicted_max)}; complete T4 median "
                  f"{f(b.t4_predicted_median)}, largest {f(b.t4_predicted_max)}. Below 1 the run spends time the "
                  "model does not price (Python between the units); a T2 prediction above 1 + X would let the "
                  "bound fall up to that factor below the measured ratio."]
    if b.costs:
        lines += ["", "Fitted costs (batches logged by this run's perception, complete and adaptive runs and the "
                  "registrations after grounding; the SG per phrase), with each fit's residuals:", "",
                  "| unit | fixed per call (ms) | per candidate (ms) | per place (µs) | samples | rms residual (ms) "
                  "| median \\|residual\\| / measured | stalls set aside |",
                  "|---|---|---|---|---|---|---|---|"]
        for unit, c in b.costs.items():
            place = f(1e6 * c.get("per_place_s", 0.0), 3) if unit == "sg" else "—"
            lines.append(f"| {unit} | {f(1e3 * c['fixed_s'], 3)} | {f(1e3 * c['per_item_s'], 3)} | {place} | "
                         f"{int(c.get('samples', 0))} | {f(1e3 * c.get('rms_s', math.nan), 3)} | "
                         f"{f(c.get('median_error', math.nan))} | {int(c.get('stalls', 0))} |")
    return lines
