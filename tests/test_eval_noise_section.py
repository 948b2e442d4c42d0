"""`lpmtool eval --noise`: the summary puts the clean and the noisy headline side by side."""

from __future__ import annotations

from lpmtool.commands.experiments import _append_noise_section


class _Run:
    def __init__(self, **headline: float) -> None:
        self._h = headline

    def headline(self) -> dict[str, float]:
        return self._h


def test_the_summary_gains_a_clean_and_noisy_table(tmp_path):
    summary = tmp_path / "summary.md"
    summary.write_text("# lpmtool eval — summary\n", encoding="utf-8")
    clean = _Run(perception_ratio=2.13, sg_ratio=2.30, lpm_loo_accuracy=0.95, sg_accuracy_adaptive=0.95,
                 sg_accuracy_complete=0.96)
    noisy = _Run(perception_ratio=1.96, sg_ratio=2.30, lpm_loo_accuracy=0.95, sg_accuracy_adaptive=0.93,
                 sg_accuracy_complete=0.93)
    _append_noise_section(summary, clean, noisy, "kinect")
    text = summary.read_text(encoding="utf-8")
    assert text.startswith("# lpmtool eval — summary\n")  # the run's own summary is kept
    assert "| headline | clean | kinect | paper's paper |" in text
    assert "| perception ratio T4/(T1+T2) | 2.13 | 1.96 | 4.19 |" in text
    assert "| SG accuracy on Υ* | 95.0% | 93.0% | 66% |" in text
    assert "| SG accuracy on Υ | 96.0% | 93.0% | 63% |" in text
