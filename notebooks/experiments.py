# ---
# jupyter:
#   jupytext:
#     formats: ipynb,py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # Language-guided adaptive perception: Tables 1–3 and Figure 4
#
# This report rebuilds the paper's three experiments with `lpmtool.experiments`, the same code as
# `lpmtool eval`; every table is computed here from the raw per-instruction measurements, never copied.
#
# - **Experiment 1**: how accurately the language–perception model (LPM) infers the root perceptual symbols,
#   as the training fraction grows, and with leave-one-out.
# - **Experiment 2**: LPM inference + adaptive perception (T1 + T2) against complete perception (T4).
# - **Experiment 3**: symbol grounding per phrase on the adaptive world model Υ* (T3) against the complete Υ (T5),
#   and its accuracy on both.
#
# Where the numbers come from: `LPMTOOL_RESULTS` (a `results.json` written by `lpmtool eval`) if set, else
# `results/results.json` if it exists, else the experiments run now (`LPMTOOL_QUICK=1` for the quick protocol,
# `LPMTOOL_JOBS=N` workers).

# %%
import os
from pathlib import Path

from IPython.display import Image, Markdown, display

from lpmtool.experiments import EvalResults, EvalSettings, load_toolkit, run_eval
from lpmtool.experiments.figures import png_bytes, scaling_figure
from lpmtool.paths import project_root

source = os.environ.get("LPMTOOL_RESULTS") or project_root() / "results" / "results.json"
if Path(source).exists() and not os.environ.get("LPMTOOL_RUN"):
    results = EvalResults.load(source)
    origin = f"loaded from `{source}`"
else:
    quick = bool(os.environ.get("LPMTOOL_QUICK"))
    settings = EvalSettings.quick_run() if quick else EvalSettings.full()
    jobs = int(os.environ.get("LPMTOOL_JOBS", "-1"))
    results = run_eval(load_toolkit(), settings, jobs=jobs, with_scaling=bool(os.environ.get("LPMTOOL_SCALING")))
    origin = f"run now ({'quick' if quick else 'full'} protocol)"
m = results.machine
display(Markdown(f"Results {origin}: {len(results.perception)} instructions; {m.get('cpu')} "
                 f"({m.get('cores')} cores), Python {m.get('python')}, {m.get('date')}; "
                 f"the run took {results.wall_time_s / 60:.1f} min."))


# %%
def styled(df, fmt):
    """A pandas Styler with one number format per column, NaN shown as a dash, no index."""
    return df.style.format(fmt, na_rep="—").hide(axis="index")


# %% [markdown]
# ## Experiment 1 — LPM root-level accuracy
#
# An instruction is correct when the set of inferred root symbols equals the gold set exactly.
# Mean ± 95% CI (t distribution) over the trials of each training fraction; the paper starts at 39.25% ± 5
# for k = 0.2 and reaches 84% with leave-one-out.

# %%
accuracy = results.accuracy_table()
display(styled(accuracy.drop(columns=["fraction"]), {"accuracy": "{:.1%}", "accuracy_ci": "± {:.1%}"}))

# %% [markdown]
# ## Table 1 — perception run-time per instruction (s)
#
# Ours beside the paper's, per world complexity (objects in the scene). The paper's scenes hold 15–20 objects.

# %%
t1 = results.table1()
cols = ["world_complexity", "instructions", "T4_s", "T4_s_ci", "paper_T4_s", "paper_T4_s_ci",
        "T1T2_s", "T1T2_s_ci", "paper_T1T2_s", "paper_T1T2_s_ci"]
display(styled(t1[cols], {c: "{:.3f}" for c in cols[2:]}))

# %% [markdown]
# ## Table 2 — symbol grounding run-time per phrase (ms)

# %%
t2 = results.table2()
cols = ["world_complexity", "instructions", "T5_ms", "T5_ms_ci", "paper_T5_ms", "paper_T5_ms_ci",
        "T3_ms", "T3_ms_ci", "paper_T3_ms", "paper_T3_ms_ci"]
display(styled(t2[cols], {c: "{:.2f}" for c in cols[2:]}))

# %% [markdown]
# ## Table 3 — the gains, and what they cost in accuracy
#
# Ratio = complete / adaptive. The paper: 4.19× in perception, 9.30× in grounding, SG accuracy 66% / 63%.

# %%
t3 = results.table3()
fmt = {c: "{:.3f}" for c in t3.columns if c.endswith(("_s", "_s_ci"))}
fmt |= {c: "{:.2f}" for c in t3.columns if c.endswith(("_ms", "_ms_ci"))}
fmt |= {"sg_accuracy": "{:.0%}", "paper_sg_accuracy": "{:.0%}"}
display(styled(t3, fmt))
h = results.headline()
display(Markdown(f"**Perception ratio** {h['perception_ratio']:.2f} (paper 4.19) · **SG ratio** "
                 f"{h['sg_ratio']:.2f} (paper 9.30) · **LPM held-out accuracy** {h['lpm_loo_accuracy']:.0%} "
                 f"(paper 84%) · **SG accuracy** {h['sg_accuracy_adaptive']:.0%} on Υ*, "
                 f"{h['sg_accuracy_complete']:.0%} on Υ (paper 66% / 63%)"))

# %% [markdown]
# ## Figure 4
#
# Left: accuracy against the training fraction (leave-one-out plotted at k = 0.99, as in the paper).
# Middle: T4 against T1 + T2. Right: T5 against T3. Error bars are 95% confidence intervals.

# %%
display(Image(png_bytes(results.figure4(), dpi=90)))

# %% [markdown]
# ## Beyond the paper: scaling to 100 objects
#
# Shown when the results include the scaling study (`lpmtool eval --scaling`).

# %%
if results.scaling:
    scaling = results.scaling_table()
    display(styled(scaling, {c: "{:.3f}" for c in scaling.columns if c not in ("objects", "instructions")}))
    display(Image(png_bytes(scaling_figure(scaling), dpi=90)))
else:
    display(Markdown("_No scaling study in these results._"))

# %% [markdown]
# ## Beyond the paper: Table 4 — from grounding to action
#
# Each timed instruction is grounded by the production models, carried out by a simulated Franka Panda with a
# suction cup (planning from the world model only) and judged by the simulator's ground truth: success when the
# constraints equal the gold ones and every check passes; failures by kind (perception, grounding, grasp,
# place). Shown when the results include it (`lpmtool eval`, unless `--no-execution`); the frames are
# `table4_frames.png` beside `results.json`.

# %%
if results.execution:
    from lpmtool.experiments.exp4_task_success import table4_markdown

    t4 = results.table4()
    display(styled(t4, {"success_rate": "{:.0%}", "success_rate_ci": "± {:.0%}", "seconds": "{:.2f}",
                        "seconds_ci": "± {:.2f}", "grounding_s": "{:.2f}", "planning_s": "{:.3f}",
                        "simulation_s": "{:.2f}", "success_when_grounded": "{:.0%}"}))
    failures = table4_markdown(t4, results.execution).partition("Failures:")[2]
    display(Markdown("**Failures**" + (failures or "\n\nnone")))
    frames = Path(source).parent / "table4_frames.png" if Path(source).suffix == ".json" else None
    if frames is not None and frames.exists():
        display(Markdown(next((n for n in results.notes if n.startswith("table4_frames.png")), "")))
        display(Image(frames.read_bytes()))
else:
    display(Markdown("_No Table 4 in these results._"))
