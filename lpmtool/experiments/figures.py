"""Figure 4 (three panels, like the paper's) and the scaling plot, drawn from the tables' DataFrames.

Figures are built with the object-oriented Matplotlib API on a fresh `Figure` (no pyplot state), so they work
headless (Agg) and in notebooks alike; `png_bytes` renders one for an atomic write.
"""

from __future__ import annotations

import io

import numpy as np
import pandas as pd
from matplotlib.figure import Figure
from matplotlib.patches import Patch

from lpmtool.experiments import paper
from lpmtool.experiments.tables import MEAN_ROW

OURS, BASE = "#1f77b4", "#d62728"


def _err(values: pd.Series) -> np.ndarray:
    return np.nan_to_num(np.asarray(values, dtype=float), nan=0.0)


def figure4(accuracy: pd.DataFrame, table1: pd.DataFrame, table2: pd.DataFrame) -> Figure:
    """Left: LPM accuracy vs training fraction (95% CI; leave-one-out at k = 0.99, paper's points as marks).
    Middle: T4 vs T1+T2 per world complexity. Right: T5 vs T3 (per phrase) per world complexity."""
    fig = Figure(figsize=(15, 4.4), layout="constrained")
    ax_acc, ax_p, ax_sg = fig.subplots(1, 3)

    sweep = accuracy[accuracy["fraction"].notna()]
    ax_acc.errorbar(sweep["fraction"], 100 * sweep["accuracy"], yerr=_clipped(sweep), marker="o", capsize=3,
                    color=OURS, label="ours (mean ± 95% CI)")
    loo = accuracy[accuracy["fraction"].isna()]
    if len(loo):
        ax_acc.errorbar([paper.LOO_PLOT_FRACTION], 100 * loo["accuracy"], yerr=_clipped(loo),
                        marker="s", capsize=3, color=OURS, linestyle="none",
                        label=f"ours, {loo['label'].iloc[0]} (k = 0.99)")
    pk = sorted(paper.FIGURE4_ACCURACY)
    ax_acc.errorbar(pk + [paper.LOO_PLOT_FRACTION],
                    [100 * paper.FIGURE4_ACCURACY[k][0] for k in pk] + [100 * paper.LOO_ACCURACY],
                    yerr=[100 * paper.FIGURE4_ACCURACY[k][1] for k in pk] + [0.0], marker="^", capsize=3,
                    color=BASE, linestyle="none", label="paper (values given in the text)")
    ax_acc.set(xlabel="training fraction k", ylabel="root-level accuracy (%)", ylim=(0, 105),
               title="LPM inference accuracy")
    ax_acc.grid(alpha=0.3)
    ax_acc.legend(fontsize=8, loc="lower right")

    x = _bars(ax_p, table1, [("T4_s", "T4 complete", BASE), ("T1T2_s", "T1+T2 adaptive", OURS)],
              "run-time (s)", "Perception run-time")
    rows = _rows(table1, "T4_s")
    if "T1_s" in rows:  # the LPM's share of T1+T2, hatched inside its bar
        ax_p.bar(x + 0.2, rows["T1_s"], 0.4, fill=False, hatch="//", edgecolor="white", linewidth=0)
        handles, labels = ax_p.get_legend_handles_labels()
        handles.append(Patch(facecolor=OURS, hatch="//", edgecolor="white"))
        ax_p.legend(handles, [*labels, "of which T1 (LPM)"], fontsize=8)
    _bars(ax_sg, table2, [("T5_ms", "T5 on Υ", BASE), ("T3_ms", "T3 on Υ*", OURS)], "per-phrase SG run-time (ms)",
          "Symbol grounding run-time")
    return fig


def _clipped(rows: pd.DataFrame) -> np.ndarray:
    """Accuracy error bars (%) clipped to [0, 100]: a t interval on few trials can overshoot both ends."""
    m, h = 100 * np.asarray(rows["accuracy"], dtype=float), 100 * _err(rows["accuracy_ci"])
    return np.vstack([np.minimum(h, m), np.minimum(h, 100 - m)])


def _rows(table: pd.DataFrame, column: str) -> pd.DataFrame:
    return table[(table["world_complexity"] != MEAN_ROW) & table[column].notna()]


def _bars(ax, table: pd.DataFrame, series: list[tuple[str, str, str]], ylabel: str, title: str  # noqa: ANN001
          ) -> np.ndarray:
    rows = _rows(table, series[0][0])
    x = np.arange(len(rows))
    width = 0.8 / len(series)
    for i, (col, label, color) in enumerate(series):
        ax.bar(x + (i - (len(series) - 1) / 2) * width, rows[col], width, yerr=_err(rows[f"{col}_ci"]),
               capsize=3, label=label, color=color)
    ax.set_xticks(x, rows["world_complexity"])
    ax.set(xlabel="world complexity (objects)", ylabel=ylabel, title=title)
    ax.grid(axis="y", alpha=0.3)
    ax.legend(fontsize=8)
    return x


def scaling_figure(df: pd.DataFrame) -> Figure:
    """Perception (left) and per-phrase SG (right) run-time against the number of objects, complete vs adaptive."""
    fig = Figure(figsize=(11, 4.2), layout="constrained")
    ax_p, ax_sg = fig.subplots(1, 2)
    for ax, (complete, adaptive), unit, title in (
            (ax_p, ("T4_s", "T1T2_s"), "run-time (s)", "Perception"),
            (ax_sg, ("T5_ms", "T3_ms"), "per-phrase SG run-time (ms)", "Symbol grounding")):
        for col, label, color in ((complete, "complete", BASE), (adaptive, "adaptive", OURS)):
            ax.errorbar(df["objects"], df[col], yerr=_err(df[f"{col}_ci"]), marker="o", capsize=3, label=label,
                        color=color)
        ax.set(xlabel="objects in the world", ylabel=unit, title=f"{title} run-time vs world complexity")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    return fig


def png_bytes(fig: Figure, dpi: int = 120) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return buf.getvalue()
