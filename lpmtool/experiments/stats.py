"""Mean and 95% confidence interval with Student's t distribution, as the paper reports every number.

The paper's deviation measures are "95% confidence interval values": the half-width
``t_{0.975, n-1} * s / sqrt(n)`` with ``s`` the sample standard deviation (ddof=1). With one sample the interval
is undefined (NaN), with none the mean is NaN too; formatting shows both as "n/a" rather than a made-up 0.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class MeanCI:
    """A sample mean with the half-width of its confidence interval and the sample size."""

    mean: float
    half_width: float
    n: int

    @property
    def low(self) -> float:
        return self.mean - self.half_width

    @property
    def high(self) -> float:
        return self.mean + self.half_width

    def scaled(self, factor: float) -> MeanCI:
        """The same statistic in other units (e.g. seconds -> ms)."""
        return MeanCI(self.mean * factor, self.half_width * factor, self.n)

    def format(self, digits: int = 2) -> str:
        """``"4.40 ± 0.05"``, the paper's notation (``n/a`` for an undefined part)."""
        m = "n/a" if math.isnan(self.mean) else f"{self.mean:.{digits}f}"
        h = "n/a" if math.isnan(self.half_width) else f"{self.half_width:.{digits}f}"
        return f"{m} ± {h}"


def mean_ci(values: Iterable[float], confidence: float = 0.95) -> MeanCI:
    """Mean and t-based confidence half-width of `values` (NaNs are ignored).

    Examples
    --------
    >>> r = mean_ci([1.0, 2.0, 3.0])
    >>> round(r.mean, 3), round(r.half_width, 3)
    (2.0, 2.484)
    """
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1), got {confidence}")
    x = np.asarray([v for v in values], dtype=float)
    x = x[~np.isnan(x)]
    n = int(x.size)
    if n == 0:
        return MeanCI(math.nan, math.nan, 0)
    mean = float(x.mean())
    if n == 1:
        return MeanCI(mean, math.nan, 1)
    sem = float(x.std(ddof=1)) / math.sqrt(n)
    # imported here: scipy.stats costs about 0.6 s CPU to import, and every eval worker imports this module
    from scipy import stats

    t = float(stats.t.ppf(0.5 + confidence / 2.0, df=n - 1))
    return MeanCI(mean, t * sem, n)


def ratio(numerator: float, denominator: float) -> float:
    """numerator / denominator, NaN when the denominator is 0 or either is NaN."""
    if denominator == 0 or math.isnan(numerator) or math.isnan(denominator):
        return math.nan
    return numerator / denominator
