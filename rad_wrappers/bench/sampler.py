"""NeighbourhoodSampler against a numpy ``Generator`` implementation of the same draw.

The numpy baseline draws uniform offsets in the L∞ ball in the observation's
dtype, adds them and clips to the bounds: the straightforward vectorised way.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces

from rad_wrappers.bench.timing import per_call
from rad_wrappers.neighbourhood import NeighbourhoodSampler

# (N, K, D): one highway obs (5x5 = 25), a Hopper obs (11), a batch of Humanoid obs (376),
# a batch of Atari frame stacks (4x84x84 uint8).
SIZES = [(1, 10, 11), (1, 10, 25), (64, 10, 376), (8, 10, 4 * 84 * 84)]


def numpy_linf_uniform(rng: np.random.Generator, obs: np.ndarray, eps: float, k: int, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """The baseline: ``[N, K, D]`` uniform L∞ samples with numpy."""
    n, d = obs.shape
    if obs.dtype == np.uint8:
        e = int(np.floor(eps * 255))
        offsets: np.ndarray = rng.integers(-e, e + 1, size=(n, k, d), dtype=np.int16)
        return np.clip(obs[:, None, :].astype(np.int16) + offsets, 0, 255).astype(np.uint8)
    offsets = rng.random((n, k, d), dtype=obs.dtype)
    offsets *= 2 * eps
    offsets -= eps
    offsets += obs[:, None, :]
    return np.clip(offsets, low, high, out=offsets)


def numpy_linf_uniform_into(rng: np.random.Generator, obs: np.ndarray, eps: float, low: np.ndarray, high: np.ndarray, out: np.ndarray) -> np.ndarray:
    """The baseline writing into a reused buffer ``out`` ``[N, K, D]`` (float dtypes)."""
    rng.random(out=out, dtype=out.dtype)
    out *= 2 * eps
    out -= eps
    out += obs[:, None, :]
    return np.clip(out, low, high, out=out)


def run() -> list[dict[str, Any]]:
    """Times both at each size; returns one row per size."""
    rows = []
    for n, k, d in SIZES:
        image = d == 4 * 84 * 84
        dtype = np.uint8 if image else np.float32
        space = spaces.Box(0, 255, (d,), np.uint8) if image else spaces.Box(-10.0, 10.0, (d,), np.float32)
        gen = np.random.default_rng(0)
        obs = gen.integers(0, 256, (n, d), dtype=np.uint8) if image else gen.uniform(-1, 1, (n, d)).astype(np.float32)
        eps = 3 / 255
        sampler = NeighbourhoodSampler(space, eps=eps, k=k, seed=0)
        low, high = space.low.astype(dtype), space.high.astype(dtype)
        rng = np.random.default_rng(0)
        t_np = per_call(lambda: numpy_linf_uniform(rng, obs, eps, k, low, high))
        t_rs = per_call(lambda: sampler.sample(obs))
        row: dict[str, Any] = {"N": n, "K": k, "D": d, "dtype": np.dtype(dtype).name, "numpy_us": t_np * 1e6, "rad_us": t_rs * 1e6, "speedup": t_np / t_rs}
        if not image:
            # Both sides writing into a buffer reused across calls (no fresh memory per call).
            buf_np, buf_rs = np.empty((n, k, d), dtype), np.empty((n, k, d), dtype)
            t_np_buf = per_call(lambda: numpy_linf_uniform_into(rng, obs, eps, low, high, buf_np))
            t_rs_buf = per_call(lambda: sampler.sample(obs, out=buf_rs))
            row.update(numpy_buf_us=t_np_buf * 1e6, rad_buf_us=t_rs_buf * 1e6, speedup_buf=t_np_buf / t_rs_buf)
        rows.append(row)
    return rows
