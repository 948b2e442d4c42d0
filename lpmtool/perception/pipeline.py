"""The perception pipeline: execute a configuration of perceptual symbols on one observation.

Execution (ARCHITECTURE.md, docs/CONTRACTS.md):

- segmentation (point cloud, RANSAC table, clustering) always runs;
- an independent symbol ``A`` runs its element on every candidate;
- a conditional ``A|B`` runs ``B`` on every candidate and ``A`` only on ``B``'s positives;
- shared work is done once: the elements of a family share one computation per candidate (one HSV
  classification for all ``cd:*``, one model comparison for all ``gd:*``, one MLP batch for all ``ld:*``, one
  region test for all ``rd:*``), ``bd:oriented`` and ``pd:6dof`` share the oriented box, ``rd``, ``pd:3dof`` and
  ``bd:non_oriented`` the points' extent, and no computation runs twice on a candidate;
- positives: ``cd/gd/ld/rd:v`` when the property equals ``v``; ``bd:*``, ``pd:*`` on every candidate they ran on;
  ``A|B`` when both are. Υ* keeps the candidates positive for at least one *selecting* symbol
  (`lpmtool.symbols.selecting`: box and region elements describe candidates and select only when nothing else
  does), with every property computed for them; ``"complete"`` runs every independent symbol of the space (28 in the
  full space, the paper's 24 in its own), so Υ keeps every candidate.

The complete and the adaptive world models come from this one code path (complete is just the configuration
of all the independent symbols), so each element costs the same in both.

``provenance[property]`` names the symbol the property was computed for: among the symbols that asked for the
computation on that candidate, the first (in configuration order) whose element is positive there, else the
first one.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

from lpmtool.errors import BadInput
from lpmtool.observation import Observation
from lpmtool.perception import recognition
from lpmtool.perception.bbox import AxisAlignedBoxDetector, OrientedBoxDetector, oriented_box, point_extent
from lpmtool.perception.color import ColorDetector
from lpmtool.perception.geometry import GeometryDetector
from lpmtool.perception.label import LabelClassifier, load_label_model
from lpmtool.perception.occlusion import partly_seen
from lpmtool.perception.pose import Pose3Detector, Pose6Detector
from lpmtool.perception.region import RegionDetector
from lpmtool.perception.registration import View
from lpmtool.perception.segmentation import Candidate, Segmentation, segment
from lpmtool.perception.shape_models import library
from lpmtool.symbols import PerceptualSymbol, complete_configuration, parse_symbols, selecting
from lpmtool.symbols.perceptual import Element
from lpmtool.world_model import PerceivedObject, WorldModel

#: element -> the computation ("unit") that answers it; units are shared by the elements listed here.
UNIT_OF_FAMILY = {"cd": "color", "gd": "geometry", "ld": "label", "rd": "region"}
UNIT_OF_ELEMENT = {"bd:non_oriented": "aabb", "bd:oriented": "obb", "pd:3dof": "pose3", "pd:6dof": "pose6"}
#: unit -> the timing key of its family in WorldModel.timings
TIMING_KEY = {"color": "color_s", "geometry": "geometry_s", "label": "label_s", "region": "region_s",
              "aabb": "bbox_s", "obb": "bbox_s", "pose3": "pose_s", "pose6": "pose_s", "shape": "label_s"}
#: the order units run in (conditions - colour, geometry, label - come first)
UNIT_ORDER = ("color", "label", "geometry", "region", "aabb", "obb", "pose3", "pose6")
#: the property whose value decides a discrete element's positives
DISCRETE_PROPERTY = {"cd": "color", "gd": "geometry", "ld": "label", "rd": "region"}
#: unit -> the per-candidate preparations it reads, each computed once per candidate and timed on its own
#: (``points_s``: back-projection of the candidate's pixels; ``extent_s``; ``obb_s``: the upright oriented box),
#: so that a unit's time is its own work whichever unit happened to need a preparation first
PREPARATIONS: dict[str, tuple[str, ...]] = {
    "color": (), "geometry": ("points",), "label": ("points",), "region": ("points", "extent"),
    "aabb": ("points", "extent"), "obb": ("points", "obb"), "pose3": ("points", "extent"),
    "pose6": ("points", "obb"), "shape": ("points",)}
#: unit -> the units whose answers it needs on the same candidates (pd:6dof chooses its model by label and
#: geometry, the geometry takes the class of a recognised kind (`recognition`): computed for it when the
#: configuration did not, timed as those units)
NEEDS: dict[str, tuple[str, ...]] = {"pose6": ("label", "geometry"), "geometry": ("label",)}
#: The needs a candidate's label can make unnecessary: pd:6dof's geometry, which chooses the model only where the
#: label names no catalogue kind (`pose.model_kinds`; a named kind chooses it alone, and the shape check keeps it
#: a kind). Such a need runs after the label, on the candidates `needed` keeps.
LABEL_DECIDES: frozenset[tuple[str, str]] = frozenset({("pose6", "geometry")})


def needed(unit: str, need: str, label: str | None) -> bool:
    """Whether `unit` needs `need`'s answer on a candidate labelled `label` (None: not known yet)."""
    return (unit, need) not in LABEL_DECIDES or label is None or recognition.kind_of_label(label) is None


#: The label element's shape check (`recognition.override_shape`: a confident cup, cube, gear or ball checked
#: against the models) is its own unit, ``shape``, timed in ``label_s``: it runs on a candidate only where the
#: label's value matters, when a symbol asks for a shape label there (``ld:gear``), the geometry or the 6-DOF pose
#: reads the label, or the world model keeps the candidate with its label. An answer to ``ld:chips_can`` is the
#: same before the check as after it (the check trades one shape for another), so a configuration that asks only
#: for YCB labels checks only the candidates it keeps; every label the world model holds is checked.
SHAPE_UNIT = "shape"
_SHAPES = frozenset(recognition.shape_kinds())
PREPARATION_TIMING_KEY = {"points": "points_s", "extent": "extent_s", "obb": "obb_s"}


def unit_of(element: Element) -> str:
    return UNIT_OF_FAMILY.get(element.family) or UNIT_OF_ELEMENT[element.name]


@dataclass
class _Run:
    """Book-keeping of one `perceive` call."""

    segmentation: Segmentation
    rgb: object
    results: dict[str, dict[int, dict]] = field(default_factory=dict)  # unit -> candidate index -> properties
    askers: dict[tuple[str, int], list[PerceptualSymbol]] = field(default_factory=dict)
    timings: dict[str, float] = field(default_factory=dict)
    unit_timings: dict[str, float] = field(default_factory=dict)  # unit -> seconds
    calls: list[tuple[str, int, float]] = field(default_factory=list)  # (unit, candidates, seconds) per batch
    defer_6dof: bool = False  # pd:6dof answered by pd:3dof now, registered later on demand (`Pipeline.pose_objects`)
    pending: dict[int, list[PerceptualSymbol]] = field(default_factory=dict)  # candidate -> its pd:6dof askers
    view: View | None = None  # the camera's depth and pose over the table: pd:6dof's free-space test
    #: element name -> the candidates positive for it, on the results so far (dropped whenever a unit adds some)
    positives: dict[str, frozenset[int]] = field(default_factory=dict)

    def unit(self, element: Element) -> str:
        """The unit that answers `element` in this run (pd:6dof's deferred to pd:3dof's)."""
        name = unit_of(element)
        return "pose3" if name == "pose6" and self.defer_6dof else name

    def ask(self, unit: str, indices, symbol: PerceptualSymbol) -> None:
        deferred = self.defer_6dof and symbol.element.name == "pd:6dof" and unit == "pose3"
        for i in indices:
            lst = self.askers.setdefault((unit, i), [])
            if symbol not in lst:
                lst.append(symbol)
            if deferred and symbol not in self.pending.setdefault(i, []):
                self.pending[i].append(symbol)


class Pipeline:
    """Perceive observations under a configuration of perceptual symbols.

    Parameters
    ----------
    label_model : a fitted `LabelClassifier`; when None the saved model is loaded the first time a label element
        runs (perception never trains it: a missing file is bad input naming ``lpmtool perception train``).
    space : the perceptual space, ``full`` (160 symbols, the default) or ``paper`` (124): which label values
        exist (in the paper's, cups, gears, cubes and balls are ``other``) and what "complete" runs.
    """

    def __init__(self, label_model: LabelClassifier | None = None, *,
                 segmentation_params: dict[str, float] | None = None, space: str = "full",
                 remember: bool = False) -> None:
        self._label_model = label_model
        #: an interactive session's memory (shared/ARCHITECTURE.md): the segmentation of the last observation
        #: and every element computed on its candidates, reused by the next `perceive` of the same observation
        #: (keyed by its content: `observation_key`) and dropped when another comes. Off by default: the
        #: timed paper-protocol runs (experiments 2 and 3, the scaling study) never reuse work.
        self.remember = remember
        self._session: tuple[str, Segmentation, dict[str, dict[int, dict]]] | None = None
        self.space = space
        self.segmentation_params = segmentation_params
        self.color = ColorDetector()
        self.geometry = GeometryDetector()
        self.region = RegionDetector()
        self.aabb = AxisAlignedBoxDetector()
        self.obb = OrientedBoxDetector()
        self.pose3 = Pose3Detector()
        self.pose6 = Pose6Detector()

    @property
    def label_model(self) -> LabelClassifier:
        if self._label_model is None:
            self._label_model = load_label_model()
        return self._label_model

    # -- units: each runs one computation on a batch of candidates ----------------------------------------
    def _unit(self, name: str, run: _Run) -> Callable[[list[Candidate]], list[dict]]:
        seg = run.segmentation
        units: dict[str, Callable[[list[Candidate]], list[dict]]] = {
            "color": lambda cs: self.color(run.rgb, [c.pixels for c in cs]),
            "geometry": lambda cs: [recognition.geometry_from_label(g, self._label_answer(run, c))
                                    for g, c in zip(self.geometry([c.local for c in cs], noise=seg.table.noise),
                                                    cs, strict=True)],
            "label": lambda cs: self._labels(run, cs),
            "region": lambda cs: self.region([c.local for c in cs], seg.table.y_range, [_extent(c) for c in cs]),
            "aabb": lambda cs: self.aabb([c.local for c in cs], [_extent(c) for c in cs]),
            "obb": lambda cs: self.obb([_oriented(c) for c in cs]),
            "pose3": lambda cs: self.pose3([c.local for c in cs], [_extent(c) for c in cs]),
            "pose6": lambda cs: self.pose6([_oriented(c) for c in cs], [c.local for c in cs],
                                           self._pose_hints(run, cs), view=run.view),
        }
        return units[name]

    def _labels(self, run: _Run, cands: list[Candidate]) -> list[dict]:
        """The label element: the network, with model fitting as evidence where it is unsure (`recognition`).
        The residual of the label's model (``label_fit``) stays in the candidate's cache for the geometry."""
        out = recognition.recognise(
            self.label_model(run.rgb, [c.pixels for c in cands], space=self.space, local_points=[c.local for c in cands]),
            [c.local for c in cands], check_shapes=False)
        for c, ans in zip(cands, out, strict=True):
            c.cache["label_fit"] = ans.pop("label_fit")
            c.cache["label_fits"] = ans.pop("label_fits")
            c.cache["shape_pending"] = ans.pop("shape_pending", False)
        return out

    def _check_shapes(self, run: _Run, cands: list[Candidate]) -> None:
        """The label element's shape check (`SHAPE_UNIT`) on those of `cands` that wait for it, one batch: their
        answers (this run's results, or the ones `_needs` kept in the candidate's cache) replaced in place."""
        todo = [c for c in cands if c.cache.get("shape_pending")]
        if not todo:
            return
        index = {id(x): i for i, x in enumerate(run.segmentation.candidates)}
        results = run.results.setdefault("label", {})
        answers = [{**(results.get(index[id(c)]) or c.cache["pose_label"]), "label_fit": c.cache["label_fit"],
                    "label_fits": c.cache["label_fits"]} for c in todo]
        started = time.perf_counter()
        out = recognition.override_shape(
            answers, [c.local for c in todo], range(len(todo)), library(),
            None if run.view is None else lambda i: partly_seen(todo[i].pixels, run.view.depth))
        self._time(run, TIMING_KEY[SHAPE_UNIT], SHAPE_UNIT, time.perf_counter() - started, len(todo))
        for c, ans in zip(todo, out, strict=True):
            c.cache["label_fit"], c.cache["label_fits"] = ans.pop("label_fit"), ans.pop("label_fits")
            c.cache["shape_pending"] = False
            if index[id(c)] in results:
                results[index[id(c)]] = ans
            if "pose_label" in c.cache:
                c.cache["pose_label"] = dict(ans)
        run.positives.clear()

    @staticmethod
    def _wants_shape(run: _Run, i: int) -> bool:
        """Does a symbol that asked for candidate i's label ask for a shape (``ld:gear``, ``cd:red|ld:cup``)?"""
        shapes = set(recognition.shape_kinds())
        return any(e is not None and e.family == "ld" and e.value in shapes
                   for s in run.askers.get(("label", i), ()) for e in (s.element, s.condition))

    def _label_answer(self, run: _Run, c: Candidate) -> dict:
        """The label element's answer on `c` (this run's, or the one `_needs` computed), with its ``label_fit``."""
        index = {id(x): i for i, x in enumerate(run.segmentation.candidates)}
        props = run.results.get("label", {}).get(index[id(c)]) or c.cache.get("pose_label")
        if props is None:  # a caller of the geometry unit alone
            c.cache["pose_label"] = self._unit("label", run)([c])[0]
        self._check_shapes(run, [c])
        props = run.results.get("label", {}).get(index[id(c)]) or c.cache.get("pose_label")
        return {**props, "label_fit": c.cache.get("label_fit")}

    def _pose_hints(self, run: _Run, cands: list[Candidate]) -> list[dict]:
        """Label and geometry of each candidate for `pd:6dof`'s choice of model: this run's results where the
        configuration computed them, else the ones `_needs` computed (kept in the candidate's cache, not in the
        world model). Both elements answer a candidate independently of its batch, so a candidate's pose is the
        same whatever else the configuration runs: complete equals the union of configurations."""
        index = {id(c): i for i, c in enumerate(run.segmentation.candidates)}
        hints: list[dict] = []
        for c in cands:
            hint = {}
            for unit in NEEDS["pose6"]:
                props = run.results.get(unit, {}).get(index[id(c)]) or c.cache.get(f"pose_{unit}")
                if props is None and not needed("pose6", unit, hint.get("label")):
                    continue
                if props is None:  # not computed by `_needs` (a caller of the unit alone): compute it here
                    props = c.cache[f"pose_{unit}"] = self._unit(unit, run)([c])[0]
                if unit == "label" and c.cache.get("shape_pending"):
                    self._check_shapes(run, [c])
                    props = run.results.get(unit, {}).get(index[id(c)]) or c.cache.get(f"pose_{unit}")
                hint[unit] = props[unit]
            hint["fits"] = c.cache.get("label_fits", {})
            hints.append(hint)
        return hints

    def _time(self, run: _Run, key: str, unit: str, elapsed: float, n: int) -> None:
        run.timings[key] = run.timings.get(key, 0.0) + elapsed
        run.unit_timings[unit] = run.unit_timings.get(unit, 0.0) + elapsed
        if n:
            run.calls.append((unit, n, elapsed))

    def _prepare(self, run: _Run, unit: str, cands: list[Candidate]) -> None:
        """Compute (and time, each on its own) the per-candidate preparations `unit` reads."""
        for prep in PREPARATIONS[unit]:
            todo = [c for c in cands if not _prepared(c, prep)]
            if todo:
                started = time.perf_counter()
                for c in todo:
                    _PREPARE[prep](c)
                self._time(run, PREPARATION_TIMING_KEY[prep], f"prep:{prep}", time.perf_counter() - started,
                           len(todo))

    def _needs(self, run: _Run, unit: str, todo: list[int]) -> None:
        """The answers of other units that `unit` needs on `todo` and this run has not computed, in one batch
        each, timed as those units (kept in the candidates' cache, not in the world model)."""
        cands = run.segmentation.candidates
        for need in NEEDS.get(unit, ()):
            have = run.results.get(need, {})
            asked = [i for i in todo if needed(unit, need, self._label(run, i))]
            missing = [cands[i] for i in asked if i not in have and f"pose_{need}" not in cands[i].cache]
            if not missing:
                continue
            self._prepare(run, need, missing)
            started = time.perf_counter()
            out = self._unit(need, run)(missing)
            self._time(run, TIMING_KEY[need], need, time.perf_counter() - started, len(missing))
            for c, props in zip(missing, out, strict=True):
                c.cache[f"pose_{need}"] = props

    @staticmethod
    def _label(run: _Run, i: int) -> str | None:
        """Candidate `i`'s label as this run knows it (its result, or the one `_needs` computed), else None."""
        props = run.results.get("label", {}).get(i) or run.segmentation.candidates[i].cache.get("pose_label")
        return None if props is None else props["label"]

    def _execute(self, run: _Run, wanted: dict[str, set[int]]) -> None:
        cands = run.segmentation.candidates
        wanted = dict(wanted)  # the units a unit needs run with the configuration's own, one batch each
        for unit, needs in NEEDS.items():
            for need in needs if unit in wanted else ():
                if (unit, need) not in LABEL_DECIDES:  # (those wait for the label: below)
                    wanted[need] = wanted.get(need, set()) | wanted[unit]
        for unit in UNIT_ORDER:
            for asker, need in LABEL_DECIDES:
                if need == unit and asker in wanted:
                    extra = {i for i in wanted[asker] if needed(asker, need, self._label(run, i))}
                    if extra:
                        wanted[unit] = wanted.get(unit, set()) | extra
            todo = sorted(wanted.get(unit, set()) - set(run.results.get(unit, {})))
            if unit not in wanted:
                continue
            # answers `_needs` computed for another unit are this unit's too: no computation twice on a candidate
            done = [i for i in todo if f"pose_{unit}" in cands[i].cache]
            run.results.setdefault(unit, {}).update((i, dict(cands[i].cache[f"pose_{unit}"])) for i in done)
            if done:
                todo = [i for i in todo if f"pose_{unit}" not in cands[i].cache]
                run.positives.clear()
            if not todo:
                continue
            batch = [cands[i] for i in todo]
            self._needs(run, unit, todo)
            self._prepare(run, unit, batch)
            if unit in NEEDS:  # the geometry and the 6-DOF pose read the label's checked value
                self._settle(run, batch)
            started = time.perf_counter()
            out = self._unit(unit, run)(batch) if todo else []
            self._time(run, TIMING_KEY[unit], unit, time.perf_counter() - started, len(todo))
            run.results.setdefault(unit, {}).update(zip(todo, out, strict=True))
            if todo:
                run.positives.clear()

    # -- positives -------------------------------------------------------------------------------------
    def _positives(self, run: _Run, element: Element, *, settled: bool = True) -> frozenset[int]:
        """The candidates positive for `element` on the run's results so far (computed once per element until a
        unit adds results: the world model's assembly asks it for every candidate and property). For a shape
        label (``ld:gear``) the shape checks it waits for run first; ``settled=False`` does not run them and
        counts every unchecked shape label as positive instead (a superset: the check trades shapes only)."""
        shape = element.family == "ld" and element.value in _SHAPES
        name = element.name if settled or not shape else f"unchecked:{element.name}"
        got = run.positives.get(name)
        if got is None:
            if shape and settled:
                self._settle(run)
            key = DISCRETE_PROPERTY.get(element.family)
            cands = run.segmentation.candidates
            got = run.positives[name] = frozenset(
                i for i, props in run.results.get(run.unit(element), {}).items()
                if key is None or props.get(key) == element.value
                or (shape and not settled and props.get(key) in _SHAPES and cands[i].cache.get("shape_pending")))
        return got

    def _positive(self, run: _Run, element: Element, i: int) -> bool:
        return i in self._positives(run, element)

    def _settle(self, run: _Run, extra: Sequence[Candidate] = ()) -> None:
        """One batch of shape checks: the unchecked labels a shape query asked for, and those of `extra`."""
        cands = run.segmentation.candidates
        todo = [cands[i] for i in sorted(run.results.get("label", {}))
                if cands[i].cache.get("shape_pending") and self._wants_shape(run, i)]
        mine = {id(c) for c in todo}
        self._check_shapes(run, todo + [c for c in extra if id(c) not in mine])

    # -- the public call ---------------------------------------------------------------------------------
    def perceive(self, observation: Observation, configuration: str | Sequence[PerceptualSymbol | str], *,
                 defer_6dof: bool = False) -> WorldModel:
        """The world model of `observation` under `configuration` (``"complete"`` or perceptual symbols).

        `defer_6dof` (adaptive runs of the chain, shared/ARCHITECTURE.md "Demand-driven pose"): every
        ``pd:6dof`` of the configuration is answered by ``pd:3dof`` on the same candidates (a position, no
        orientation), and the 6-DOF registration waits for `pose_objects`, which the chain calls after grounding
        for the objects the constraints name. Ignored for ``"complete"``, which poses every candidate."""
        symbols = _configuration(configuration, self.space)
        started = time.perf_counter()
        key = observation_key(observation) if self.remember else None
        if key is not None and self._session is not None and self._session[0] == key:
            _, seg, results = self._session  # the same observation: its candidates and what was computed on them
            reused = 1.0
        else:
            seg, results, reused = segment(observation, self.segmentation_params), {}, 0.0
            self._session = (key, seg, results) if key is not None else None
        seg_s = 0.0 if reused else time.perf_counter() - started
        defer = defer_6dof and not (isinstance(configuration, str) and configuration == "complete")
        run = _Run(segmentation=seg, rgb=observation.rgb, timings={"segmentation_s": seg_s}, defer_6dof=defer,
                   results=results, view=View.of(observation.camera, seg.table,
                                                 seg.depth if seg.depth is not None else observation.depth))
        every = range(len(seg.candidates))
        # phase 1: independent elements and the conditions of conditional symbols run on every candidate
        wanted: dict[str, set[int]] = {}
        for s in symbols:
            first = s.element if s.condition is None else s.condition
            wanted.setdefault(run.unit(first), set()).update(every)
            run.ask(run.unit(first), every, s)
        self._execute(run, wanted)
        # phase 2: the element of A|B on B's positives
        wanted = {}
        for s in symbols:
            if s.condition is None:
                continue
            pos = sorted(self._positives(run, s.condition))
            wanted.setdefault(run.unit(s.element), set()).update(pos)
            run.ask(run.unit(s.element), pos, s)
        self._execute(run, wanted)
        objects = self._world_objects(run, symbols)
        run.timings["total_s"] = time.perf_counter() - started
        # bbox_s and pose_s each time two units; where both ran (complete perception) the split is kept too,
        # as unit_<unit>_s (`lpmtool.experiments.bounds` costs a configuration's units from it)
        for key in set(TIMING_KEY.values()):
            ran = [u for u in (*UNIT_ORDER, SHAPE_UNIT) if TIMING_KEY[u] == key and u in run.unit_timings]
            if len(ran) > 1:
                run.timings.update({f"unit_{u}_s": run.unit_timings[u] for u in ran})
        names = ["complete"] if isinstance(configuration, str) and configuration == "complete" else \
            [s.name for s in symbols]
        timings = {"total_s": run.timings.pop("total_s"), "segmentation_s": run.timings.pop("segmentation_s"),
                   **run.timings}
        if reused:  # (the session's memory answered segmentation and what it had computed before)
            timings["session_reused"] = 1.0
        return WorldModel(scene_id=observation.scene_id, objects=objects, configuration=names,
                          timings=timings, candidates=len(seg.candidates), unit_calls=list(run.calls),
                          deferred=run if run.pending else None)

    def pose_objects(self, world_model: WorldModel, ids: Sequence[str]) -> WorldModel:
        """`world_model` with the deferred ``pd:6dof`` run on the objects of `ids` that asked for it (a world
        model perceived with ``defer_6dof``; every other object keeps its ``pd:3dof``): one batch, with the label
        and geometry its model choice reads where the run computed none. Position (the registered centre),
        orientation and model replace the 3-DOF position, with the asking symbol as provenance; the time is
        ``timings["deferred_pose_s"]``, counted in ``pose_s`` and ``total_s`` (adaptive perception's time
        includes it). Returns `world_model` itself when nothing is left to pose."""
        run = world_model.deferred
        if run is None:
            return world_model
        index = {c.id: i for i, c in enumerate(run.segmentation.candidates)}
        kept = {o.id: o for o in world_model.objects}
        named = sorted({index[i] for i in ids if i in kept and i in index and index[i] in run.pending
                        and not kept[i].has("orientation")})
        if not named:
            return world_model
        calls = len(run.calls)
        before = {k: run.timings.get(k, 0.0) for k in ("pose_s", "label_s", "geometry_s", "obb_s", "points_s")}
        started = time.perf_counter()
        self._execute(run, {"pose6": set(named)})  # (a session's memory may hold some of them already)
        elapsed = time.perf_counter() - started
        posed = {run.segmentation.candidates[i].id: (i, run.results["pose6"][i]) for i in named}
        objects = []
        for o in world_model.objects:
            if o.id not in posed:
                objects.append(o)
                continue
            i, props = posed[o.id]
            who = next((a for a in run.pending[i]), None)
            provenance = {**o.provenance, **dict.fromkeys(props, who.name)} if who is not None else dict(o.provenance)
            objects.append(PerceivedObject(id=o.id, properties={**o.properties, **props}, provenance=provenance,
                                           pixels=o.pixels, points=o.points))
        timings = dict(world_model.timings)
        for key, value in before.items():  # what this call added to each family (pose, and what it needed)
            added = run.timings.get(key, 0.0) - value
            if added:
                timings[key] = timings.get(key, 0.0) + added
        timings["deferred_pose_s"] = timings.get("deferred_pose_s", 0.0) + elapsed
        timings["total_s"] = timings.get("total_s", 0.0) + elapsed
        return WorldModel(scene_id=world_model.scene_id, objects=objects,
                          configuration=list(world_model.configuration), timings=timings,
                          candidates=world_model.candidates,
                          unit_calls=[*world_model.unit_calls, *run.calls[calls:]], deferred=run)

    def with_colors(self, observation: Observation, world_model: WorldModel, ids: Sequence[str]) -> WorldModel:
        """`world_model` with the colour of each object of `ids` that lacks one: the colour element (the HSV
        classification every ``cd:*`` shares) run on those objects' own pixels in this observation, nothing else.

        For a clarifying question (`lpmtool.grounder`): an adaptive world model of "the cube on your right"
        computed no colour, but the question should offer "the red cube" among the cubes it fits. The added
        property has provenance ``clarification`` and its time is ``timings["clarification_s"]`` (outside
        ``total_s``, the configuration's own time). Returns `world_model` itself when nothing is missing.
        """
        wanted = set(ids)
        todo = [o for o in world_model.objects if o.id in wanted and not o.has("color") and o.pixels is not None]
        if not todo:
            return world_model
        started = time.perf_counter()
        added = dict(zip((o.id for o in todo), self.color(observation.rgb, [o.pixels for o in todo]), strict=True))
        objects = [o if o.id not in added else
                   PerceivedObject(id=o.id, properties={**o.properties, **added[o.id]},
                                   provenance={**o.provenance, **dict.fromkeys(added[o.id], "clarification")},
                                   pixels=o.pixels, points=o.points)
                   for o in world_model.objects]
        timings = {**world_model.timings, "clarification_s": time.perf_counter() - started}
        return WorldModel(scene_id=world_model.scene_id, objects=objects, configuration=list(world_model.configuration),
                          timings=timings, candidates=world_model.candidates, unit_calls=list(world_model.unit_calls),
                          deferred=world_model.deferred)

    def _kept(self, run: _Run, symbols: list[PerceptualSymbol], *, settled: bool = True) -> set[int]:
        kept: set[int] = set()
        for s in selecting(symbols):
            pos = self._positives(run, s.element, settled=settled)
            kept |= pos if s.condition is None else pos & self._positives(run, s.condition, settled=settled)
        return kept

    def _world_objects(self, run: _Run, symbols: list[PerceptualSymbol]) -> list[PerceivedObject]:
        objects = []
        cands = run.segmentation.candidates
        # the labels the world model holds are checked (`SHAPE_UNIT`), with those a shape query waits for, in one
        # batch: the candidates it may keep (counting an unchecked shape label positive for every shape), then
        # the ones it keeps
        maybe = self._kept(run, symbols, settled=False)
        self._settle(run, [cands[i] for i in sorted(maybe) if ("label", i) in run.askers])
        kept = self._kept(run, symbols)
        for i, cand in enumerate(run.segmentation.candidates):
            if i not in kept:
                continue
            obj = PerceivedObject(id=cand.id, pixels=cand.pixels, points=cand.points)
            for unit in UNIT_ORDER:
                props = run.results.get(unit, {}).get(i)
                if props is None or (unit, i) not in run.askers:  # (a session's memory holds more than asked)
                    continue
                askers = run.askers.get((unit, i), [])
                who = next((a for a in askers if self._asked_positive(run, a, unit, i)), askers[0] if askers else None)
                for k, v in props.items():
                    if k in obj.properties:  # position from pd:3dof and pd:6dof: the 6-DOF box centre wins
                        if unit != "pose6":
                            continue
                    obj.properties[k] = v
                    if who is not None:
                        obj.provenance[k] = who.name
            objects.append(obj)
        return objects

    def _asked_positive(self, run: _Run, symbol: PerceptualSymbol, unit: str, i: int) -> bool:
        element = symbol.element if run.unit(symbol.element) == unit else symbol.condition
        return element is not None and self._positive(run, element, i)


def observation_key(observation: Observation) -> str:
    """A digest of the observation's content (colour, depth, camera): what a session's memory is keyed by, so
    that a different frame of the same scene id is a new observation.

    One CRC-32 per array (colour, depth and the camera's two matrices, with their shapes and dtypes): a shell
    instruction pays it on every call; 0.44 ms CPU on a 640×480 frame, where BLAKE2b over the arrays plus the
    camera's repr (numpy's printing) took 2.4 (2026-12-25). The key only tells consecutive frames of one
    session apart, so an accidental collision of both 32-bit image checksums is not a risk worth 2 ms; nothing
    here defends against crafted frames."""
    import zlib

    import numpy as np

    camera = observation.camera
    parts = [f"{camera.width}x{camera.height}:{camera.near!r}:{camera.far!r}"]
    for array in (observation.rgb, observation.depth, camera.intrinsics, camera.extrinsics):
        a = np.ascontiguousarray(array)
        parts.append(f"{a.shape}{a.dtype.str}{zlib.crc32(memoryview(a).cast('B')):08x}")
    return "|".join(parts)


def _extent(c: Candidate):
    """The candidate's per-axis (min, max), computed once and shared by region, 3-DOF pose and box elements."""
    ext = c.cache.get("extent")
    if ext is None:
        ext = c.cache["extent"] = point_extent(c.local)
    return ext


def _oriented(c: Candidate):
    box = c.cache.get("obb")
    if box is None:
        box = c.cache["obb"] = oriented_box(c.local)
    return box


def _prepared(c: Candidate, preparation: str) -> bool:
    if preparation == "points":
        return c.has_points
    return preparation in c.cache


_PREPARE = {"points": lambda c: c.local, "extent": _extent, "obb": _oriented}


def _configuration(configuration: str | Sequence[PerceptualSymbol | str], space: str = "full"
                   ) -> list[PerceptualSymbol]:
    if isinstance(configuration, str):
        if configuration == "complete":
            return complete_configuration(space)
        return parse_symbols(configuration)
    out: dict[str, PerceptualSymbol] = {}
    for s in configuration:
        sym = s if isinstance(s, PerceptualSymbol) else parse_symbols([s])[0] if str(s).strip() else None
        if sym is None:
            raise BadInput("empty perceptual symbol in the configuration")
        out.setdefault(sym.name, sym)
    if not out:
        raise BadInput("the configuration holds no perceptual symbol")
    return list(out.values())
