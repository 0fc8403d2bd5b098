"""Small statistics shared by every evaluation (Go and robots)."""

from __future__ import annotations

import math


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """The Wilson score interval of ``k`` successes in ``n`` trials (95% by default)."""
    if n == 0:
        return float("nan"), float("nan")
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return max(0.0, c - h), min(1.0, c + h)  # clamped: rounding can step past 0 or 1 at k = 0 or n


def mean_interval(values, z: float = 1.96) -> tuple[float, float]:
    """The normal-approximation interval of a sample mean (95% by default); a single value gives it twice."""
    n = len(values)
    if n == 0:
        return float("nan"), float("nan")
    m = sum(values) / n
    if n == 1:
        return m, m
    sd = math.sqrt(sum((v - m) ** 2 for v in values) / (n - 1))
    return m - z * sd / math.sqrt(n), m + z * sd / math.sqrt(n)
