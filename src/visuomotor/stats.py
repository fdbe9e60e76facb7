"""Small statistics helpers for benchmark summaries."""

from __future__ import annotations

import math
from typing import Any, Iterable

import numpy as np


def wilson_interval(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson score 95 % interval of a success rate (well behaved at 0 and n)."""
    if n <= 0:
        return (float("nan"), float("nan"))
    p = successes / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return (max(0.0, centre - half), min(1.0, centre + half))


def describe(values: Iterable[float | None]) -> dict[str, float | None]:
    """Median, 95th percentile, mean, min and max of the finite values (``None`` if there are none)."""
    arr = np.array([v for v in values if v is not None and np.isfinite(v)], dtype=float)
    if arr.size == 0:
        return {"median": None, "p95": None, "mean": None, "min": None, "max": None, "n": 0}
    return {
        "median": float(np.median(arr)),
        "p95": float(np.percentile(arr, 95)),
        "mean": float(np.mean(arr)),
        "min": float(np.min(arr)),
        "max": float(np.max(arr)),
        "n": int(arr.size),
    }


def rate_with_ci(k: int, n: int) -> dict[str, Any]:
    """``k`` of ``n`` as a rate with its Wilson 95 % interval (``None`` for no trials)."""
    lo, hi = wilson_interval(k, n)
    return {"k": k, "n": n, "rate": k / n if n else None, "ci95": [lo, hi] if n else [None, None]}
