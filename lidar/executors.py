"""Where independent jobs run: here, in parallel processes, or as Ray tasks on a cluster.

`completed(function, jobs, ...)` calls `function(*args)` for every `(key, args)` of `jobs`
and yields `(key, result)` as each finishes, in whatever order they finish; callers record
each result as it comes, so an interrupted run keeps everything yielded before.
- "local": one job at a time in this process when `workers` is 1 (no start-up), else a
  pool of `workers` spawned processes (libsumo and pybullet hold one simulation per
  process, so jobs never share one);
- "ray": Ray tasks of one CPU each, on the cluster at `address`, or on a local one started
  here with `workers` CPUs (the `ray` extra: pip install 'occbench[ray]').
The long commands of lidar (`occbench dataset`) and experiments (`occbench sweep`) both run
through it.
"""

from __future__ import annotations

import logging
import os
import signal
import socket
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from multiprocessing import get_context
from pathlib import Path
from typing import Any

EXECUTORS = ("local", "ray")


def default_workers() -> int:
    """The cores this process may use."""
    return len(os.sched_getaffinity(0))


def completed(
    function: Callable[..., Any],
    jobs: Sequence[tuple[Any, tuple]],
    *,
    workers: int | None = None,
    executor: str = "local",
    address: str | None = None,
) -> Iterator[tuple[Any, Any]]:
    """(key, function(*args)) of every (key, args) in jobs, as each finishes (module
    docstring). ValueError for an unknown executor; ImportError naming the extra when Ray is
    asked for and missing."""
    if executor not in EXECUTORS:
        raise ValueError(f"unknown executor {executor!r}; choose from {EXECUTORS}")
    if not jobs:
        return
    workers = max(1, min(workers or default_workers(), len(jobs)))
    if executor == "ray":
        yield from _on_ray(function, jobs, workers, address)
    elif workers == 1:
        for key, args in jobs:
            yield key, function(*args)
    else:
        yield from _in_processes(function, jobs, workers)


def _ignore_interrupts() -> None:
    """In a worker: Ctrl-C (or a SIGTERM sent to the process group) reaches every process, but
    stopping is the parent's call. A worker that died first would leave the parent writing
    into a closed pipe, and `occbench` lets SIGPIPE end a process (for `| head`)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)


def _in_processes(function, jobs, workers: int) -> Iterator[tuple[Any, Any]]:
    """The local pool. Whatever stops the caller (Ctrl-C, SIGTERM made KeyboardInterrupt, an
    error, the caller leaving the loop) ends the workers too: none is left to keep writing."""
    pool = ProcessPoolExecutor(workers, mp_context=get_context("spawn"), initializer=_ignore_interrupts)
    try:
        futures = {pool.submit(function, *args): key for key, args in jobs}
        for future in as_completed(futures):
            yield futures[future], future.result()
    except BaseException:
        processes = list((pool._processes or {}).values())  # no public handle on the workers
        pool.shutdown(wait=False, cancel_futures=True)
        for process in processes:
            process.kill()  # they ignore SIGTERM; a shard half-written is a temporary file
        for process in processes:
            process.join(timeout=5)
        raise
    pool.shutdown()


def _check_reachable(address: str, timeout: float = 3.0) -> None:
    """ValueError unless something listens at HOST:PORT: Ray itself retries a dead address
    for minutes, printing warnings."""
    host, _, port = address.rpartition(":")
    if not host or not port.isdigit():
        raise ValueError(f"Ray address {address!r}: expected HOST:PORT")
    try:
        socket.create_connection((host, int(port)), timeout=timeout).close()
    except OSError as error:
        raise ValueError(f"no Ray cluster answers at {address} ({error})") from None


def _on_ray(function, jobs, workers: int, address: str | None) -> Iterator[tuple[Any, Any]]:
    try:
        import ray
    except ImportError:
        raise ImportError("--executor ray needs Ray: pip install 'occbench[ray]'") from None
    if address and address not in ("auto", "local") and not address.startswith("ray://"):
        _check_reachable(address)
    started_here = not ray.is_initialized()
    here = Path.cwd()
    if started_here:
        # Ray puts the driver's working directory on its workers' import path: from a source
        # checkout they would import its unbuilt packages instead of the installed ones
        os.chdir(Path.home())
        cpus = {} if address else {"num_cpus": workers}  # a running cluster has its own
        # WARNING: Ray's INFO lines ("Started a local Ray instance", ...) would land inside
        # the caller's progress bar
        ray.init(
            address=address,
            include_dashboard=False,
            log_to_driver=False,
            logging_level=logging.WARNING,
            **cpus,
        )
    try:
        task = ray.remote(num_cpus=1)(function)
        pending = {task.remote(*args): key for key, args in jobs}
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                yield pending.pop(ref), ray.get(ref)
    finally:
        if started_here:
            ray.shutdown()
            os.chdir(here)
