"""Batched first-hit ray casting in a pybullet world, within pybullet's batch limit."""

from __future__ import annotations

import os
import sys

import numpy as np

# pybullet's MAX_RAY_INTERSECTION_BATCH_SIZE is 16384, but a batch of exactly 16384 returns
# nothing for numpy input (design.md): stay one below.
BATCH = 16383


def pybullet_module():
    """pybullet, imported without the build banner it prints on stderr (it lands inside the
    long commands' progress bars)."""
    if "pybullet" in sys.modules:
        return sys.modules["pybullet"]
    sys.stderr.flush()
    saved, quiet = os.dup(2), os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(quiet, 2)
        import pybullet
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(quiet)
    return pybullet


def cast_rays(client: int, starts: np.ndarray, ends: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """First hits of the segments starts -> ends ((n, 3) float64, metres, world frame).

    Returns (body, fraction): (n,) int64 body ids (-1: no hit) and (n,) float64 fractions of the
    segment at the hit (1 where none).
    """
    p = pybullet_module()

    starts = np.ascontiguousarray(starts, dtype=np.float64)
    ends = np.ascontiguousarray(ends, dtype=np.float64)
    if starts.shape != ends.shape or starts.ndim != 2 or starts.shape[1] != 3:
        raise ValueError(f"starts and ends must both be (n, 3), got {starts.shape} and {ends.shape}")
    n = len(starts)
    body = np.full(n, -1, dtype=np.int64)
    fraction = np.ones(n)
    for lo in range(0, n, BATCH):
        hi = min(n, lo + BATCH)
        results = p.rayTestBatch(starts[lo:hi], ends[lo:hi], physicsClientId=client)
        body[lo:hi] = [r[0] for r in results]
        fraction[lo:hi] = [r[2] for r in results]
    fraction[body < 0] = 1.0
    return body, fraction
