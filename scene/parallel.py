"""Many scenarios at once, each simulation in a process of its own.

libsumo runs one simulation per process, so parallel scenarios need separate processes: a
pool of workers started with "spawn" (no simulator state is inherited), each running its
scenarios one after the other.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor
from typing import Any

from scene.generate import make_scenario
from scene.model import Scenario


def _run(job: Mapping[str, Any]) -> Scenario:
    return make_scenario(**job)


def make_scenarios(jobs: Sequence[Mapping[str, Any]], *, processes: int | None = None) -> list[Scenario]:
    """make_scenario(**job) for every job, in parallel; results in the jobs' order.

    processes: worker count, default one per core up to the number of jobs. A job's error is
    raised here as it would be by make_scenario.
    """
    if not jobs:
        return []
    workers = min(len(jobs), os.cpu_count() or 1) if processes is None else processes
    if workers < 1:
        raise ValueError(f"processes must be at least 1, got {processes}")
    if workers == 1:
        return [_run(job) for job in jobs]
    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        return list(pool.map(_run, jobs))
