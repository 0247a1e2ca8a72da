"""Small timing helpers shared by the benchmarks."""

from __future__ import annotations

import time
from typing import Callable


def per_call(fn: Callable[[], object], min_time: float = 0.2, repeats: int = 7) -> float:
    """Fastest of ``repeats`` rounds (the least disturbed by other work) of the mean seconds per call; each round lasts about ``min_time / 4``."""
    fn()
    n = 1
    while True:
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        if time.perf_counter() - t0 >= min_time / 4 or n >= 1 << 20:
            break
        n *= 2
    n = max(1, int(n * (min_time / max(time.perf_counter() - t0, 1e-9)) / 4))
    rounds = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        rounds.append((time.perf_counter() - t0) / n)
    return min(rounds)
