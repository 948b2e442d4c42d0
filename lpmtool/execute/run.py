"""Ground an instruction, plan from the world model, run the arm, judge with the ground truth: `execute`.

The grounding is `lpmtool.grounder.Grounder.ground`, exactly what ``lpmtool ground`` runs. Status
``ambiguous`` or ``nothing``, or no constraint, means no motion, with the reason. The plan (`plan.plan`) sees
the world model and the constraints only; the arm (`arm.Arm`) sees the plan only; the ground truth enters
after the simulation, in `judge.judge`.
"""

from __future__ import annotations

import io
import time
from pathlib import Path
from typing import Any

from lpmtool.execute.arm import Arm
from lpmtool.execute.judge import judge
from lpmtool.execute.plan import PlanError, plan


def execute_constraints(spec, world_model, constraints: list[str], true_ids: dict[str, str | None] | None = None,
                        *, gif: Path | None = None) -> dict[str, Any]:
    """Plan `constraints` in `world_model`, carry them out in the scene of `spec`, judge them (when
    `true_ids`, world-model id -> true object id, is given; otherwise the checks are left out)."""
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    try:
        steps = plan(world_model, constraints)
    except PlanError as exc:
        timings["planning_s"] = time.perf_counter() - t0
        return {"success": False, "checks": [{"check": "plan", "ok": False, "kind": "grasp", "reason": str(exc)}],
                "constraints": constraints, "timings": timings, "steps": []}
    timings["planning_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    with Arm(spec, record_frames=gif is not None) as arm:
        run = arm.run(steps)
        body_index = {b: i for i, b in enumerate(arm.bodies)}
    for outcome in run.outcomes:
        if "body" in outcome:
            outcome["body_index"] = body_index.get(outcome.pop("body"))
    timings["simulation_s"] = time.perf_counter() - t0
    out: dict[str, Any] = {"constraints": constraints, "timings": timings,
                           "steps": [_step_dict(s) for s in steps], "outcomes": run.outcomes,
                           "simulated_steps": run.steps}
    if true_ids is not None:
        names = [o.id for o in spec.objects]
        index = {k: (names.index(v) if v in names else None) for k, v in true_ids.items()}
        checks = judge(steps, run, index, names)
        out["checks"] = checks
        out["success"] = all(c["ok"] for c in checks)
    if gif is not None:
        out["gif"] = str(write_gif(run.frames, gif))
    return out


def _step_dict(step) -> dict[str, Any]:
    d = {"action": step.action, "referent": step.referent, "constraint": step.constraint}
    if step.grasp is not None:
        d["grasp"] = [round(float(v), 4) for v in step.grasp]
    if step.target is not None:
        d["target"] = [round(float(v), 4) for v in step.target]
        d["relation"], d["landmark"] = step.relation, step.landmark
    if step.notes:
        d["notes"] = list(step.notes)
    return d


def write_gif(frames, path: Path) -> Path:
    """The frames as an animated GIF (about 24 frames per second of simulated time), written atomically."""
    from PIL import Image

    from lpmtool.atomic import atomic_write_bytes, check_output_file
    from lpmtool.execute.arm import FRAME_EVERY, TIME_STEP

    path = check_output_file(path, ".gif", "the animation", "--gif")
    images = [Image.fromarray(f) for f in frames] or [Image.new("RGB", (320, 240))]
    duration = int(round(1000 * FRAME_EVERY * TIME_STEP))
    buffer = io.BytesIO()
    images[0].save(buffer, format="GIF", save_all=True, append_images=images[1:], duration=duration, loop=0,
                   optimize=True)
    return atomic_write_bytes(path, buffer.getvalue())


def execute(grounder, scene: str, text: str, *, complete: bool = False, gif: Path | None = None,
            true_ids: Any = None) -> dict[str, Any]:
    """`lpmtool execute`: ground `text` in `scene` as `ground` does, then act and judge.

    `scene`: a scene id, a spec path, or an observation folder of a simulated scene (``scenes render --save``
    records which); the arm needs the scene's spec to simulate, so a real frame is `BadInput`. `true_ids`: the
    mapper that judges through the ground truth (default a new `TrueIds`; a caller running many instructions
    passes one, so each scene's ground truth is read once).
    """
    from lpmtool.errors import BadInput
    from lpmtool.evaluation.matching import TrueIds
    from lpmtool.world import load_spec

    t0 = time.perf_counter()
    source = grounder.observations.load(scene)  # unknown scene, bad folder -> BadInput
    if source.truth is None:
        raise BadInput(f"{scene}: shows no simulated scene (its camera.json names none), so the arm has no "
                       "world to act in; execute takes a scene id, a spec file or a folder written by "
                       "`lpmtool scenes render --save`")
    spec = load_spec(source.truth)
    result = grounder.ground(source, text, complete=complete, true_ids=true_ids or TrueIds())
    grounding_s = time.perf_counter() - t0
    base = {"scene": scene, "text": result.text, "mode": result.mode, "status": result.status,
            "perceptual_symbols": result.perceptual_symbols, "constraints": result.constraints,
            "true_ids": dict(result.true_ids)}
    if result.status != "grounded" or not result.constraints:
        why = result.message or result.clarification or "the instruction grounds to no planning constraint"
        return {**base, "success": False,
                "checks": [{"check": "grounding", "ok": False, "kind": "grounding",
                            "reason": f"status {result.status}: {why}; the arm does not move"}],
                "timings": {"grounding_s": grounding_s, "planning_s": 0.0, "simulation_s": 0.0,
                            "chain": result.timings}}
    out = execute_constraints(spec, result.world_model, result.constraints, result.true_ids, gif=gif)
    out["timings"] = {"grounding_s": grounding_s, **out["timings"], "chain": result.timings}
    return {**base, **out}
