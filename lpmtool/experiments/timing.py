"""Timing discipline shared by experiments 2 and 3: warm up, repeat, take the median.

The paper's timings are per instruction; here each is the median of `repeats` runs in the main process, with
nothing else of ours running in parallel (the sweeps have finished), after one untimed warm-up call so that
imports, caches and lazy model loading do not land in the first measurement.
"""

from __future__ import annotations

import gc
import statistics
import time
from collections.abc import Callable, Sequence
from typing import Any, TypeVar

T = TypeVar("T")


def timed(fn: Callable[..., T], *args: Any) -> tuple[T, float]:
    """Call ``fn(*args)`` and return its result with the wall-clock seconds it took (perf_counter).

    The cyclic garbage collector is paused during the call, as `timeit` does, so a collection triggered by
    earlier allocations does not land in one side's measurement.
    """
    enabled = gc.isenabled()
    gc.disable()
    try:
        start = time.perf_counter()
        out = fn(*args)
        return out, time.perf_counter() - start
    finally:
        if enabled:
            gc.enable()


def median(values: Sequence[float]) -> float:
    return float(statistics.median(values)) if values else float("nan")


def reported_seconds(timings: dict[str, Any] | None, key: str, fallback: float) -> float:
    """A component's own timing (e.g. a world model's ``total_s``), or our wall clock when it has none."""
    if timings and key in timings:
        v = timings[key]
        if isinstance(v, dict):
            v = list(v.values())
        if isinstance(v, (list, tuple)):
            return float(sum(v) / len(v)) if v else fallback
        return float(v)
    return fallback
