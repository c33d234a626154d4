"""Validation and batching of the clouds handed to the samplers.

A sampler accepts one cloud ``(n, 3)``, a stacked batch ``(b, n, 3)`` or a list of ``(n_i, 3)``
clouds, float32 or float64, contiguous or not. This module turns any of them into a list of
C-contiguous arrays of one dtype for the native core, and shapes the results back.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

_DTYPES = (np.dtype(np.float32), np.dtype(np.float64))


@dataclass(frozen=True)
class Batch:
    """Clouds ready for the native core.

    clouds: list of (n_i, 3) C-contiguous arrays, all float32 or all float64.
    form: how the caller passed them: "single" (one (n, 3) array), "stacked" ((b, n, 3)) or
        "list".
    """

    clouds: list[np.ndarray]
    form: str

    @property
    def dtype_suffix(self) -> str:
        return "f32" if self.clouds[0].dtype == np.float32 else "f64"


def _check_array(points: Any, where: str) -> np.ndarray:
    if not isinstance(points, np.ndarray):
        raise TypeError(f"{where} must be a numpy array, got {type(points).__name__}")
    if points.dtype not in _DTYPES:
        raise TypeError(f"{where} must be float32 or float64, got dtype {points.dtype}")
    return points


def _check_cloud(points: np.ndarray, where: str) -> np.ndarray:
    if points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"{where} must have shape (n, 3), got {points.shape}")
    if points.shape[0] == 0:
        raise ValueError(f"{where} is empty (0 points)")
    return np.ascontiguousarray(points)


def as_batch(points: Any) -> Batch:
    """Checks shape and dtype of one cloud, a stacked batch or a list of clouds.

    Raises TypeError for a non-array or a dtype other than float32/float64, and ValueError for
    a wrong shape or an empty cloud. Finiteness is checked by the native core, which reads
    every coordinate anyway.
    """
    if isinstance(points, np.ndarray):
        _check_array(points, "points")
        if points.ndim == 2:
            return Batch([_check_cloud(points, "points")], "single")
        if points.ndim == 3:
            if points.shape[0] == 0:
                raise ValueError("points is an empty batch (shape (0, n, 3))")
            return Batch([_check_cloud(c, f"points[{i}]") for i, c in enumerate(points)], "stacked")
        raise ValueError(f"points must have shape (n, 3) or (b, n, 3), got {points.shape}")
    if isinstance(points, Sequence) and not isinstance(points, (str, bytes)):
        if len(points) == 0:
            raise ValueError("points is an empty list of clouds")
        clouds = [_check_array(c, f"points[{i}]") for i, c in enumerate(points)]
        dtype = np.result_type(*clouds)
        clouds = [_check_cloud(c.astype(dtype, copy=False), f"points[{i}]") for i, c in enumerate(clouds)]
        return Batch(clouds, "list")
    raise TypeError(f"points must be a numpy array or a list of arrays, got {type(points).__name__}")


def check_count(k: Any, name: str = "k") -> int:
    """k as a Python int; a bool, float or other type is a TypeError, k <= 0 a ValueError."""
    if type(k) is int and k > 0:  # the common case, checked first: samplers run per vehicle
        return k
    if isinstance(k, (bool, np.bool_)) or not isinstance(k, (int, np.integer)):
        raise TypeError(f"{name} must be an integer, got {type(k).__name__} {k!r}")
    if k <= 0:
        raise ValueError(f"{name} must be positive, got {name}={k}")
    return int(k)


def check_number(value: Any, name: str) -> float:
    """value as a float; a bool, string or other non-number is a TypeError."""
    if type(value) is float:
        return value
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name} must be a number, got {type(value).__name__} {value!r}")
    return float(value)


def check_k_fits(batch: Batch, k: int) -> None:
    for i, c in enumerate(batch.clouds):
        if k > c.shape[0]:
            where = "the cloud" if batch.form == "single" else f"cloud {i}"
            raise ValueError(f"k={k} is larger than {where} ({c.shape[0]} points)")


MAX_THREADS_PER_CORE = 4


def check_threads(threads: int) -> int:
    """A thread count in 1..MAX_THREADS_PER_CORE x the cores this process may use, else a
    ValueError: more only slows the work down, and enough of them exhaust the machine."""
    cores = len(os.sched_getaffinity(0))
    limit = MAX_THREADS_PER_CORE * cores
    if not 1 <= threads <= limit:
        raise ValueError(
            f"threads must lie in 1..{limit} on this machine's {cores} cores, got {threads} "
            "(more slow the work down or crash it)"
        )
    return threads


def thread_count(threads: int | None, batch: Batch) -> int:
    """Threads for a batch: as asked (no more than the clouds: each is one thread's work),
    else one per cloud up to the machine's cores (check_threads bounds what is asked)."""
    if threads is None:
        if len(batch.clouds) == 1:  # no need to ask the system for the cores
            return 1
        return max(1, min(len(batch.clouds), len(os.sched_getaffinity(0))))
    threads = check_threads(check_count(threads, "threads"))
    return max(1, min(threads, len(batch.clouds)))


def shape_result(batch: Batch, results: list[np.ndarray]) -> np.ndarray | list[np.ndarray]:
    """One array for a single cloud, (b, k) for a stacked batch of equal-length results, else a list."""
    if batch.form == "single":
        return results[0]
    if batch.form == "stacked" and len({len(r) for r in results}) == 1:
        return np.stack(results)
    return results
