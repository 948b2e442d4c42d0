"""The protocol of a run as data: the paper's full protocol, and the `--quick` cut for CI."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

from lpmtool.experiments.exp1_lpm_accuracy import PAPER_FRACTIONS

SCALING_SIZES = (5, 10, 20, 40, 70, 100, 200, 400)  # past 100 objects the frame grows with the table


@dataclass(frozen=True)
class EvalSettings:
    """How much work a run does.

    Attributes
    ----------
    fractions, trials : experiment 1's sweep (paper: 0.2..0.9 by 0.1, 15 trials each).
    folds : held-out predictions for experiment 2: None = leave-one-out (paper); K = K-fold (quick).
    repeats : timed runs per instruction and measurement (median kept).
    sg_folds : SG training: None = leave-one-scene-out; K = K folds of scenes (quick).
    timed_per_scene : instructions per scene in experiments 2 and 3 (None = all; quick: a few).
    seed : every random draw derives from it.
    scaling_sizes, scaling_instructions, scaling_repeats : the `--scaling` study.
    noise : depth-noise model of every observation (`lpmtool.world.noise`: none, kinect, realsense), seeded by
        ``seed``.
    """

    fractions: tuple[float, ...] = PAPER_FRACTIONS
    trials: int = 15
    folds: int | None = None
    repeats: int = 3
    sg_folds: int | None = None
    timed_per_scene: int | None = None
    seed: int = 0
    quick: bool = False
    scaling_sizes: tuple[int, ...] = SCALING_SIZES
    scaling_instructions: int = 5
    scaling_repeats: int = 3
    noise: str = "none"
    extra: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def full(cls, seed: int = 0) -> EvalSettings:
        return cls(seed=seed)

    @classmethod
    def quick_run(cls, seed: int = 0) -> EvalSettings:
        """Every experiment, cut: fractions 0.2/0.5/0.9 × 2 trials, 5-fold held-out predictions, 2 SG scene
        folds, 4 timed instructions per scene, 1 timed repeat."""
        return cls(fractions=(0.2, 0.5, 0.9), trials=2, folds=5, repeats=1, sg_folds=2, timed_per_scene=4,
                   seed=seed, quick=True, scaling_sizes=(5, 20, 50, 100), scaling_instructions=2,
                   scaling_repeats=1)

    @property
    def held_out_label(self) -> str:
        return "leave-one-out" if self.folds is None else f"{self.folds}-fold CV"

    @property
    def sg_label(self) -> str:
        return "leave-one-scene-out" if self.sg_folds is None else f"{self.sg_folds} folds of scenes"

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> EvalSettings:
        d = dict(d)
        for k in ("fractions", "scaling_sizes"):
            if k in d:
                d[k] = tuple(d[k])
        return cls(**{k: v for k, v in d.items() if k in cls.__dataclass_fields__})
