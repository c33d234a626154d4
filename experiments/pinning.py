"""Timing on one core: the benchmarks' side-by-side measurements run pinned to one CPU core
with one torch thread, and give both back afterwards."""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator


@contextlib.contextmanager
def one_core() -> Iterator[str]:
    """Runs the block on the lowest core this process may use, with one torch thread;
    restores the affinity and the thread count after. Yields a description for reports."""
    import torch

    threads = torch.get_num_threads()
    affinity = os.sched_getaffinity(0) if hasattr(os, "sched_setaffinity") else None
    torch.set_num_threads(1)
    if affinity:
        os.sched_setaffinity(0, {min(affinity)})
    try:
        yield f"pinned to core {min(affinity)}" if affinity else "not pinned (no sched_setaffinity)"
    finally:
        torch.set_num_threads(threads)
        if affinity:
            os.sched_setaffinity(0, affinity)
