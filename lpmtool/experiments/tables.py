"""Tables 1-3 from the per-instruction records, each with the paper's numbers in columns beside ours.

Every table is a pandas DataFrame with numeric columns (what goes to CSV) and a Markdown rendering in the
paper's "mean ± CI" notation. Rows are the world complexities of our scenes and of the paper's (the union, so a
reader sees both even where they differ; a side without data shows "—"), then a ``mean`` row.

The ``mean`` row of ours is the mean over all instructions with its 95% CI (not the mean of the group means);
the paper's is as printed. Table 3's T_SG is per phrase, like the paper's (its values equal Table 2's means).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import pandas as pd

from lpmtool.experiments import paper
from lpmtool.experiments.exp2_perception import PerceptionRecord
from lpmtool.experiments.exp3_grounding import GroundingRecord
from lpmtool.experiments.stats import MeanCI, mean_ci, ratio

MEAN_ROW = "mean"
DASH = "—"


def _grouped(records: Sequence[Any], value: Callable[[Any], float], complexities: Sequence[int]
             ) -> dict[int | str, MeanCI]:
    out: dict[int | str, MeanCI] = {}
    for c in complexities:
        out[c] = mean_ci([value(r) for r in records if r.complexity == c])
    out[MEAN_ROW] = mean_ci([value(r) for r in records])
    return out


def _side_by_side(records: Sequence[Any], ours: dict[str, Callable[[Any], float]],
                  theirs: dict[str, tuple[dict[int, tuple[float, float]], tuple[float, float]]]) -> pd.DataFrame:
    keys = sorted({r.complexity for r in records} | {c for table, _ in theirs.values() for c in table})
    ours_stats = {name: _grouped(records, fn, keys) for name, fn in ours.items()}
    rows = []
    for key in [*keys, MEAN_ROW]:
        row: dict[str, Any] = {"world_complexity": str(key),
                               "instructions": sum(1 for r in records if key == MEAN_ROW or r.complexity == key)}
        for name, stats in ours_stats.items():
            row[name], row[f"{name}_ci"] = stats[key].mean, stats[key].half_width
        for name, (table, mean_row) in theirs.items():
            m, h = mean_row if key == MEAN_ROW else table.get(key, (math.nan, math.nan))  # type: ignore[call-overload]
            row[f"paper_{name}"], row[f"paper_{name}_ci"] = m, h
        rows.append(row)
    return pd.DataFrame(rows)


def table1(records: Sequence[PerceptionRecord]) -> pd.DataFrame:
    """Table 1: T4 (complete perception) and T1+T2 (LPM + adaptive perception) in seconds per complexity."""
    df = _side_by_side(records, {"T4_s": lambda r: r.t4_s, "T1T2_s": lambda r: r.t1t2_s},
                       {"T4_s": (paper.TABLE1_T4_S, paper.TABLE1_MEAN_T4_S),
                        "T1T2_s": (paper.TABLE1_T1T2_S, paper.TABLE1_MEAN_T1T2_S)})
    for name, fn in (("T1_s", lambda r: r.t1_s), ("T2_s", lambda r: r.t2_s)):
        df[name] = [mean_ci([fn(r) for r in records if k == MEAN_ROW or str(r.complexity) == k]).mean
                    for k in df["world_complexity"]]
    return df


def table2(records: Sequence[GroundingRecord]) -> pd.DataFrame:
    """Table 2: per-phrase SG time on Υ (T5) and on Υ* (T3), in ms per complexity."""
    return _side_by_side(records, {"T5_ms": lambda r: 1000 * r.t5_phrase_s, "T3_ms": lambda r: 1000 * r.t3_phrase_s},
                         {"T5_ms": (paper.TABLE2_T5_MS, paper.TABLE2_MEAN_T5_MS),
                          "T3_ms": (paper.TABLE2_T3_MS, paper.TABLE2_MEAN_T3_MS)})


def table3(perception: Sequence[PerceptionRecord], grounding: Sequence[GroundingRecord]) -> pd.DataFrame:
    """Table 3: average perception time T_P (s), per-phrase SG time T_SG (ms), SG accuracy; and the ratios."""
    tp = {"adaptive": mean_ci([r.t1t2_s for r in perception]), "complete": mean_ci([r.t4_s for r in perception])}
    tsg = {"adaptive": mean_ci([1000 * r.t3_phrase_s for r in grounding]),
           "complete": mean_ci([1000 * r.t5_phrase_s for r in grounding])}
    acc = {"adaptive": _fraction([r.adaptive_correct for r in grounding]),
           "complete": _fraction([r.complete_correct for r in grounding])}
    rows = []
    for kind in ("adaptive", "complete"):
        p = paper.TABLE3[kind]
        rows.append({"type": kind, "T_P_s": tp[kind].mean, "T_P_s_ci": tp[kind].half_width,
                     "paper_T_P_s": p["T_P_s"][0], "paper_T_P_s_ci": p["T_P_s"][1],
                     "T_SG_ms": tsg[kind].mean, "T_SG_ms_ci": tsg[kind].half_width,
                     "paper_T_SG_ms": p["T_SG_ms"][0], "paper_T_SG_ms_ci": p["T_SG_ms"][1],
                     "sg_accuracy": acc[kind], "paper_sg_accuracy": p["sg_accuracy"]})
    rows.append({"type": "ratio", "T_P_s": ratio(tp["complete"].mean, tp["adaptive"].mean), "T_P_s_ci": math.nan,
                 "paper_T_P_s": paper.TABLE3["ratio"]["T_P_s"], "paper_T_P_s_ci": math.nan,
                 "T_SG_ms": ratio(tsg["complete"].mean, tsg["adaptive"].mean), "T_SG_ms_ci": math.nan,
                 "paper_T_SG_ms": paper.TABLE3["ratio"]["T_SG_ms"], "paper_T_SG_ms_ci": math.nan,
                 "sg_accuracy": math.nan, "paper_sg_accuracy": math.nan})
    return pd.DataFrame(rows)


def _fraction(flags: Sequence[bool]) -> float:
    return sum(flags) / len(flags) if flags else math.nan


# -- Markdown ---------------------------------------------------------------------------------------------------
def _pm(mean: float, ci: float, digits: int) -> str:
    if isinstance(mean, float) and math.isnan(mean):
        return DASH
    return MeanCI(float(mean), float(ci), 0).format(digits)


def _pct(x: float) -> str:
    return DASH if math.isnan(x) else f"{100 * x:.0f}%"


def _pm_column(df: pd.DataFrame, key: str, digits: int) -> list[str]:
    """``mean ± CI`` strings from the columns `key` and `key_ci`."""
    return [_pm(m, c, digits) for m, c in zip(df[key], df[f"{key}_ci"], strict=True)]


def _by_complexity_markdown(df: pd.DataFrame, columns: dict[str, tuple[str, int]], caption: str) -> str:
    """Tables 1 and 2: one row per world complexity, ours beside the paper's (label -> (column, digits))."""
    out = pd.DataFrame({"World complexity": df["world_complexity"], "n": df["instructions"],
                        **{label: _pm_column(df, key, digits) for label, (key, digits) in columns.items()}})
    return _md(out, caption)


def table1_markdown(df: pd.DataFrame) -> str:
    return _by_complexity_markdown(
        df, {"T4 (s) ours": ("T4_s", 2), "T4 (s) paper": ("paper_T4_s", 2),
             "T1+T2 (s) ours": ("T1T2_s", 3), "T1+T2 (s) paper": ("paper_T1T2_s", 2)},
        "Table 1: complete perception (T4) vs LPM inference + adaptive perception (T1+T2), "
        "seconds per instruction, mean ± 95% CI.")


def table2_markdown(df: pd.DataFrame) -> str:
    return _by_complexity_markdown(
        df, {"T5 (ms) ours": ("T5_ms", 1), "T5 (ms) paper": ("paper_T5_ms", 0),
             "T3 (ms) ours": ("T3_ms", 1), "T3 (ms) paper": ("paper_T3_ms", 0)},
        "Table 2: per-phrase symbol grounding time on the complete world model (T5) vs the "
        "adaptive one (T3), ms, mean ± 95% CI.")


def table3_markdown(df: pd.DataFrame) -> str:
    rows = []
    for r in df.to_dict("records"):
        is_ratio = r["type"] == "ratio"
        rows.append({
            "Perception": r["type"],
            "T_P (s) ours": f"{r['T_P_s']:.2f}" if is_ratio else _pm(r["T_P_s"], r["T_P_s_ci"], 3),
            "T_P (s) paper": f"{r['paper_T_P_s']:.2f}" if is_ratio else _pm(r["paper_T_P_s"], r["paper_T_P_s_ci"], 2),
            "T_SG (ms/phrase) ours": f"{r['T_SG_ms']:.2f}" if is_ratio else _pm(r["T_SG_ms"], r["T_SG_ms_ci"], 1),
            "T_SG (ms/phrase) paper": (f"{r['paper_T_SG_ms']:.2f}" if is_ratio
                                       else _pm(r["paper_T_SG_ms"], r["paper_T_SG_ms_ci"], 0)),
            "SG acc. ours": _pct(r["sg_accuracy"]), "SG acc. paper": _pct(r["paper_sg_accuracy"]),
        })
    return _md(pd.DataFrame(rows), "Table 3: perception time per instruction (T_P), SG time per phrase (T_SG) "
                                   "and SG accuracy; ratio = complete / adaptive.")


def accuracy_markdown(df: pd.DataFrame) -> str:
    out = pd.DataFrame({"Training fraction": df["label"], "trials": df["trials"], "n train": df["n_train"],
                        "LPM root accuracy": [_pm(100 * m, 100 * c, 1) + " %"
                                              for m, c in zip(df["accuracy"], df["accuracy_ci"], strict=True)]})
    return _md(out, "Experiment 1: LPM root-level accuracy (exact set match), mean ± 95% CI over trials.")


def _md(df: pd.DataFrame, caption: str) -> str:
    return f"{caption}\n\n{df.to_markdown(index=False, disable_numparse=True)}\n"
