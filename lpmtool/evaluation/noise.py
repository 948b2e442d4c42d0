"""Perception under a depth-noise model, side by side with the clean renders (``perception eval --noise``).

Each scene is perceived twice in complete mode (plus ``pd:3dof`` alone, as in `perception.evaluate`): on the
exact render and on the same render through `lpmtool.world.noise.apply_noise(model, seed)`. Both are scored
against the same ground truth with `PerceptionScores`, so every figure of ``perception eval`` exists for both.

Timing (ARCHITECTURE.md, Measurements): one process, after a warm-up, sequentially, each scene's complete
perception repeated `repeats` times per condition, clean and noisy interleaved; the per-scene median
``total_s`` is kept, and the ratio is the sum of the noisy medians over the sum of the clean ones. The depth
filters' costs (`lpmtool.perception.segmentation.condition_depth`) are reported per filter, median over scenes.
"""

from __future__ import annotations

import statistics

from lpmtool.evaluation.perception import PerceptionScores


def evaluate_under_noise(scene_ids: list[str] | None = None, noise: str = "kinect", seed: int = 0,
                         pipeline=None, repeats: int = 3) -> dict:
    """``{"noise", "seed", "clean": table, "noisy": table, "timing": {...}}`` over the scenes (default: the
    corpus scenes); a table is what `PerceptionScores.table()` gives, plus its ``scenes``."""
    from lpmtool import world
    from lpmtool.perception import Pipeline
    from lpmtool.perception.segmentation import segment
    from lpmtool.world.noise import apply_noise, check_noise_model

    check_noise_model(noise)
    pipeline = pipeline or Pipeline()
    ids = scene_ids or world.list_scenes()
    scores = {"clean": PerceptionScores(), "noisy": PerceptionScores()}
    medians: dict[str, list[float]] = {"clean": [], "noisy": []}
    filters: dict[str, dict[str, list[float]]] = {"clean": {}, "noisy": {}}
    warmed = False
    for sid in ids:
        clean, truth = world.get_observation(sid), world.get_ground_truth(sid)
        observations = {"clean": clean, "noisy": apply_noise(clean, noise, seed)}
        if not warmed:  # imports, caches, lazy models: outside every measurement
            pipeline.perceive(clean, "complete")
            warmed = True
        times: dict[str, list[float]] = {"clean": [], "noisy": []}
        for r in range(max(1, repeats)):
            for cond, obs in observations.items():
                wm = pipeline.perceive(obs, "complete")
                times[cond].append(wm.timings["total_s"])
                if r == 0:
                    scores[cond].add_scene(wm, truth, obs.camera)
                    scores[cond].add_position_3dof(pipeline.perceive(obs, ["pd:3dof"]), truth)
                    for name, s in segment(obs, pipeline.segmentation_params).filter_timings.items():
                        filters[cond].setdefault(name, []).append(s)
        for cond in medians:
            medians[cond].append(statistics.median(times[cond]))
    out: dict = {"noise": noise, "seed": seed, "scenes": list(ids)}
    for cond, sc in scores.items():
        out[cond] = {**sc.table(), "scenes": sc.scenes}
    clean_s, noisy_s = sum(medians["clean"]), sum(medians["noisy"])
    out["timing"] = {
        "repeats": max(1, repeats),
        "complete_ms": {c: {"median": 1e3 * statistics.median(v), "sum": 1e3 * sum(v),
                            "per_scene": [1e3 * x for x in v]} for c, v in medians.items()},
        "ratio": noisy_s / clean_s if clean_s > 0 else None,
        "filters_ms": {c: {k: 1e3 * statistics.median(v) for k, v in f.items()} for c, f in filters.items()},
    }
    return out


class NoisyToolkit:
    """An experiments toolkit whose observations pass through a depth-noise model (``lpmtool eval --noise``).

    Everything else (corpus, ground truth, perception, models) is the wrapped toolkit's: only `observation`
    changes, so every experiment sees what the sensor would give (the SG models alone still train on the clean
    world models, `lpmtool.experiments.runner`: trained once, tested on the sensor's).
    """

    def __init__(self, toolkit, noise: str, seed: int = 0) -> None:  # noqa: ANN001 - any Toolkit
        from lpmtool.world.noise import check_noise_model

        check_noise_model(noise)
        self.toolkit, self.noise, self.noise_seed = toolkit, noise, seed

    def observation(self, scene):  # noqa: ANN001, ANN201
        from lpmtool.world.noise import apply_noise

        return apply_noise(self.toolkit.observation(scene), self.noise, self.noise_seed)

    def __getattr__(self, name: str):  # noqa: ANN204
        if name in ("toolkit", "noise", "noise_seed") or name.startswith("__"):
            raise AttributeError(name)  # not set yet (unpickling): never recurse
        return getattr(self.toolkit, name)
