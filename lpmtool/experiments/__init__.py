"""Experiments 1-3 of the paper (Tables 1-3, Figure 4) and a scaling study, as used by `lpmtool eval`.

    >>> from lpmtool.experiments import EvalSettings, RealToolkit, run_eval, write_results
    >>> results = run_eval(RealToolkit(), EvalSettings.quick_run(), jobs=2)   # doctest: +SKIP
    >>> write_results(results, "results/")                                   # doctest: +SKIP

Modules: `stats` (mean ± 95% CI), `paper` (the paper's numbers), `exp1_lpm_accuracy`, `exp2_perception`,
`exp3_grounding`, `scaling`, `tables`, `figures`, `runner` (orchestration and `results/`), `toolkit` (the seam to
the other areas), `parallel` (joblib / Dask), `timing`, `progress`, `atomic`, `machine`, `settings`.
"""

from __future__ import annotations

from lpmtool.experiments.runner import EvalResults, render_files, run_eval, summary_markdown, write_results
from lpmtool.experiments.settings import EvalSettings
from lpmtool.experiments.stats import MeanCI, mean_ci
from lpmtool.experiments.toolkit import RealToolkit, Toolkit, load_toolkit

__all__ = ["EvalResults", "EvalSettings", "MeanCI", "RealToolkit", "Toolkit", "mean_ci", "render_files",
           "load_toolkit", "run_eval", "summary_markdown", "write_results"]
