"""The experiments' one seam to the rest of lpmtool: corpus, scenes, perception, evaluator and model factories.

The experiments call only the methods of `Toolkit`, so the tests drive them with small fakes that implement the
same methods, and `RealToolkit` binds them to the real areas (imported lazily: `lpmtool eval --help` stays fast).
Model factories are small picklable objects (not lambdas) because joblib and Dask ship them to workers.
"""

from __future__ import annotations

import importlib
import os
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

from lpmtool.errors import BadInput


@runtime_checkable
class LPMLike(Protocol):
    def fit(self, instructions: Sequence[Any]) -> Any: ...
    def predict(self, phrases: Any) -> list[str]: ...


@runtime_checkable
class SGLike(Protocol):
    def fit(self, examples: Sequence[Any]) -> Any: ...
    def ground(self, phrases: Any, world_model: Any) -> Any: ...


class Toolkit(Protocol):
    """What an experiment needs; see `RealToolkit` for the meaning of each method."""

    def instructions(self) -> list[Any]: ...
    def scenes(self) -> list[str]: ...
    def observation(self, scene: Any) -> Any: ...
    def ground_truth(self, scene: Any) -> Any: ...
    def perceive(self, observation: Any, configuration: Any) -> Any: ...
    # optional: perceive(..., defer_6dof=True) and pose_objects(world_model, ids), demand-driven pose
    def match(self, world_model: Any, ground_truth: Any) -> dict[str, str]: ...
    def generate_spec(self, n_objects: int, seed: int) -> Any: ...
    def lpm_factory(self) -> Any: ...
    def sg_factory(self) -> Any: ...
    def check(self) -> None: ...


@dataclass(frozen=True)
class LPMFactory:
    """Builds an unfitted `LanguagePerceptionModel` for a seed (picklable, for joblib/Dask workers)."""

    beam_width: int = 4
    space: str = "full"

    def __call__(self, seed: int) -> Any:
        return _model_class("LanguagePerceptionModel", "lpm")(beam_width=self.beam_width, random_state=seed,
                                                              space=self.space)


@dataclass(frozen=True)
class SGFactory:
    """Builds an unfitted `SymbolGroundingModel` for a seed (picklable)."""

    beam_width: int = 4

    def __call__(self, seed: int) -> Any:
        return _model_class("SymbolGroundingModel", "sg")(beam_width=self.beam_width, random_state=seed)


def _model_class(name: str, module: str) -> Any:
    """`lpmtool.models.<name>` (the contract), or from its own module if the package does not re-export it."""
    package = importlib.import_module("lpmtool.models")
    if hasattr(package, name):
        return getattr(package, name)
    return getattr(importlib.import_module(f"lpmtool.models.{module}"), name)


class RealToolkit:
    """The shipped corpus, scenes, perception pipeline and models.

    Parameters
    ----------
    corpus_path : folder of the corpus (default `lpmtool.paths.corpus_dir()`).
    min_instructions : fewer instructions than this is a bad corpus for the experiments (the sweeps need
        at least a few to train and a few to test).
    space : the perceptual space, ``full`` (160 symbols: the corpus's gold) or ``paper`` (the paper's 124: the
        gold annotator re-annotates the same instructions with the paper's nouns, and perception reports cups,
        gears, cubes and balls as label ``other``).
    """

    def __init__(self, corpus_path: str | None = None, *, min_instructions: int = 10, space: str = "full") -> None:
        self.space = space
        self.corpus_path = corpus_path
        self.min_instructions = min_instructions
        self._instructions: list[Any] | None = None
        self._pipeline: Any = None

    # -- data -------------------------------------------------------------------------------------------------
    def instructions(self) -> list[Any]:
        if self._instructions is None:
            from lpmtool.corpus import load_corpus

            self._instructions = list(load_corpus(self.corpus_path).instructions)
            if self.space != "full":
                self._instructions = in_space(self._instructions, self.space, self.ground_truth)
        return self._instructions

    def scenes(self) -> list[str]:
        from lpmtool.world import list_scenes

        return list(list_scenes())

    def observation(self, scene: Any) -> Any:
        from lpmtool.world import get_observation

        return get_observation(scene)

    def ground_truth(self, scene: Any) -> Any:
        from lpmtool.world import get_ground_truth

        return get_ground_truth(scene)

    def generate_spec(self, n_objects: int, seed: int) -> Any:
        from lpmtool.world import generate_spec

        return generate_spec(n_objects, seed)

    def world_with_instructions(self, n_objects: int, k: int, seed: int) -> tuple[Any, list[Any]]:
        """A generated world of `n_objects` with `k` gold-annotated instructions grounded in it.

        Built by the corpus generator (`lpmtool.corpus.build.build_corpus`, one generated scene) into
        ``cache_dir()/experiments/scaling/`` and reused on the next run; returns (spec path, instructions).
        """
        from lpmtool.corpus import load_corpus
        from lpmtool.corpus.build import build_corpus
        from lpmtool.paths import cache_dir

        root = cache_dir() / "experiments" / "scaling" / f"n{n_objects:03d}-k{k}-s{seed}"
        if (root / "instructions.jsonl").exists():
            corpus = load_corpus(root, annotators=[])
        else:
            corpus = build_corpus(root, seed=seed, n_scenes=1, per_scene=k, n_objects=n_objects, force=True)
        instructions = list(corpus.instructions)
        spec = root / "scenes" / f"{instructions[0].scene}.json"
        return spec, instructions

    # -- perception -------------------------------------------------------------------------------------------
    @property
    def pipeline(self) -> Any:
        if self._pipeline is None:
            from lpmtool.perception import Pipeline

            self._pipeline = Pipeline(space=self.space)
        return self._pipeline

    def perceive(self, observation: Any, configuration: Any, *, defer_6dof: bool = False) -> Any:
        """The pipeline's world model; an empty configuration (the LPM inferred no symbol) still segments.
        `defer_6dof`: pd:6dof waits for `pose_objects` (demand-driven pose, `Pipeline.perceive`).

        The pipeline refuses an empty configuration as bad input; in an experiment it is a legitimate (wrong)
        inference whose cost is segmentation alone and whose Υ* is empty, so it is timed that way here.
        """
        if not isinstance(configuration, str) and len(configuration) == 0:
            import time

            from lpmtool.perception import segment
            from lpmtool.world_model import WorldModel

            start = time.perf_counter()
            seg = segment(observation, self.pipeline.segmentation_params)
            elapsed = time.perf_counter() - start
            return WorldModel(observation.scene_id, [], [], {"total_s": elapsed, "segmentation_s": elapsed},
                              candidates=len(seg.candidates))
        return self.pipeline.perceive(observation, configuration, defer_6dof=defer_6dof)

    def pose_objects(self, world_model: Any, ids: Any) -> Any:
        """`world_model` with its deferred pd:6dof run on the objects `ids` (`Pipeline.pose_objects`)."""
        return self.pipeline.pose_objects(world_model, ids)

    def match(self, world_model: Any, ground_truth: Any) -> dict[str, str]:
        from lpmtool.evaluation.matching import match_objects

        return dict(match_objects(world_model, ground_truth))

    # -- models -----------------------------------------------------------------------------------------------
    def lpm_factory(self) -> Any:
        return LPMFactory(space=self.space)

    def sg_factory(self) -> Any:
        return SGFactory()

    # -- up-front checks --------------------------------------------------------------------------------------
    def check(self) -> None:
        """Fail fast, with one line, on a missing/invalid corpus, scenes, or model code, before long work."""
        check_toolkit(self, self.min_instructions)
        try:
            _model_class("LanguagePerceptionModel", "lpm")
            _model_class("SymbolGroundingModel", "sg")
        except (ImportError, AttributeError) as exc:
            raise BadInput(f"the models are not available ({exc}); install lpmtool with its models") from exc
        _ = self.pipeline.label_model  # loaded (or trained, on a fresh checkout) now, not after the sweeps
        for scene in sorted({i.scene for i in self.instructions()}):
            self.observation(scene)  # renders (cached) now: a broken scene fails before the long work


def in_space(instructions: Sequence[Any], space: str, ground_truth: Any) -> list[Any]:
    """The instructions with gold node maps re-made by the gold annotator in another perceptual space (texts,
    trees and scenes unchanged; annotators' corrections, made in the full space, do not carry over)."""
    from dataclasses import replace

    from lpmtool.corpus.annotator import annotate

    out = []
    truths: dict[str, Any] = {}
    for ins in instructions:
        if ins.scene not in truths:
            truths[ins.scene] = ground_truth(ins.scene).objects
        a = annotate(ins.phrases, truths[ins.scene], space)
        out.append(replace(ins, perceptual=a.perceptual, task=a.task))
    return out


def check_toolkit(toolkit: Toolkit, min_instructions: int = 10) -> None:
    """The checks every toolkit must pass: a corpus big enough, every instruction's scene present."""
    instructions = toolkit.instructions()  # the corpus loader raises BadInput("file:line: ...") itself
    if len(instructions) < min_instructions:
        raise BadInput(f"the corpus has {len(instructions)} instructions; the experiments need at least "
                       f"{min_instructions} (run `lpmtool corpus build`)")
    known = set(toolkit.scenes())
    missing = sorted({i.scene for i in instructions} - known)
    if missing:
        raise BadInput(f"the corpus refers to scenes that do not exist: {', '.join(missing)} "
                       "(run `lpmtool scenes generate`)")
    empty = [i.id for i in instructions if not i.root_perceptual]
    if len(empty) == len(instructions):
        raise BadInput("no instruction of the corpus has root perceptual symbols; is the corpus annotated?")


TOOLKIT_ENV = "LPMTOOL_TOOLKIT"


def load_toolkit(spec: str | None = None, *, space: str = "full") -> Toolkit:
    """The toolkit named by ``module:callable`` (argument, else env ``LPMTOOL_TOOLKIT``), else `RealToolkit()`.

    This is the extension point for running the experiments on another perception stack or corpus without
    editing lpmtool: any object with the `Toolkit` methods will do (the tests plug in small fakes this way).
    """
    spec = spec or os.environ.get(TOOLKIT_ENV)
    if not spec:
        return RealToolkit(space=space)
    module_name, _, attr = spec.partition(":")
    if not attr:
        raise BadInput(f"{TOOLKIT_ENV}={spec!r}: expected 'module:callable'")
    try:
        factory = getattr(importlib.import_module(module_name), attr)
    except (ImportError, AttributeError) as exc:
        raise BadInput(f"{TOOLKIT_ENV}={spec!r}: cannot load it ({exc})") from exc
    return factory()
