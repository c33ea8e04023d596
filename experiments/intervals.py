"""Confidence intervals for rates measured on a finite number of trials (collision rates, shares of safe
fits): the Wilson score interval, which stays inside [0, 1] and is honest at 0 and n successes, and the
exact McNemar test of two configurations flown on the same trials."""

from __future__ import annotations

import math

from scipy.stats import binom, norm


def wilson(k: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval (lo, hi) of a proportion with ``k`` successes in ``n`` trials."""
    if not (isinstance(n, int) and n >= 1 and isinstance(k, int) and 0 <= k <= n):
        raise ValueError(f"wilson k = {k!r}, n = {n!r}: must be integers with 0 <= k <= n and n >= 1")
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"wilson confidence = {confidence!r}: must be in (0, 1)")
    z = float(norm.ppf(0.5 + confidence / 2.0))
    p = k / n
    den = 1.0 + z * z / n
    mid = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1.0 - p) / n + z * z / (4 * n * n)) / den
    lo = 0.0 if k == 0 else max(0.0, mid - half)   # exact at the ends (no round-off off 0 or 1)
    hi = 1.0 if k == n else min(1.0, mid + half)
    return lo, hi


def mcnemar_exact(only_a: int, only_b: int) -> float:
    """Two-sided exact McNemar p-value of paired binary outcomes: ``only_a`` pairs where only A failed,
    ``only_b`` where only B did (the pairs where both or neither failed carry no information). Under
    "A and B fail alike" each discordant pair is A's with probability 1/2: p = min(1, 2 P[X <= min]),
    X ~ Binomial(only_a + only_b, 1/2)."""
    for name, v in (("only_a", only_a), ("only_b", only_b)):
        if not (isinstance(v, int) and v >= 0):
            raise ValueError(f"mcnemar_exact {name} = {v!r}: must be an integer >= 0")
    n = only_a + only_b
    if n == 0:
        return 1.0
    return min(1.0, 2.0 * float(binom.cdf(min(only_a, only_b), n, 0.5)))
