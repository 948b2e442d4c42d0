"""The paper's reported numbers (Section 5, Tables 1-3, Figure 4), as data, to print beside ours.

Only what the paper states in numbers is here: Figure 4's accuracy curve is given in the text for k = 0.2
(39.25% ± 5) and for leave-one-out (84%, plotted at k = 0.99); the other points exist only as a plot.
The paper's "Mean" rows of Tables 1 and 2 are reproduced as printed. Units: seconds for Table 1, ms for Table 2.
"""

from __future__ import annotations

# world complexity (objects in the scene) -> (mean, 95% CI half-width)
TABLE1_T4_S: dict[int, tuple[float, float]] = {
    15: (4.40, 0.05), 16: (4.99, 0.02), 17: (5.40, 0.06), 18: (5.82, 0.18), 20: (4.17, 0.05),
}
TABLE1_T1T2_S: dict[int, tuple[float, float]] = {
    15: (0.96, 0.07), 16: (1.33, 0.34), 17: (1.11, 0.11), 18: (1.51, 0.26), 20: (1.11, 0.25),
}
TABLE1_MEAN_T4_S = (5.03, 0.07)
TABLE1_MEAN_T1T2_S = (1.20, 0.21)

TABLE2_T5_MS: dict[int, tuple[float, float]] = {
    15: (167, 12), 16: (191, 16), 17: (222, 12), 18: (245, 12), 20: (325, 10),
}
TABLE2_T3_MS: dict[int, tuple[float, float]] = {
    15: (21, 2), 16: (23, 5), 17: (22, 3), 18: (27, 4), 20: (20, 5),
}
TABLE2_MEAN_T5_MS = (214, 12)
TABLE2_MEAN_T3_MS = (23, 4)

# Table 3: per-instruction perception time T_P (s), SG time T_SG (ms; the paper's values equal Table 2's
# per-phrase means), SG accuracy (fraction of instructions whose root constraints equal the gold ones).
TABLE3 = {
    "adaptive": {"T_P_s": (1.20, 0.21), "T_SG_ms": (23, 4), "sg_accuracy": 0.66},
    "complete": {"T_P_s": (5.03, 0.07), "T_SG_ms": (214, 12), "sg_accuracy": 0.63},
    "ratio": {"T_P_s": 4.19, "T_SG_ms": 9.30},
}

# Figure 4 (left): LPM root-level accuracy (fraction) by training fraction; "loo" plotted at k = 0.99.
FIGURE4_ACCURACY: dict[float, tuple[float, float]] = {0.2: (0.3925, 0.05)}
LOO_ACCURACY = 0.84
LOO_PLOT_FRACTION = 0.99

MACHINE = "2.2 GHz Intel Core i7, 16 GB RAM"
