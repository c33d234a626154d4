"""Slow, obviously correct numpy versions of the samplers, which the native core is held to;
and the check that a long command stops cleanly on a signal."""

from __future__ import annotations

import numpy as np
import pytest


def numpy_ifps(points: np.ndarray, k: int, start: int = 0) -> np.ndarray:
    """Exact FPS in the input's precision: ((dx*dx + dy*dy) + dz*dz), first index of the maximum."""
    p = np.asarray(points)
    dist = np.full(len(p), np.inf, dtype=p.dtype)
    chosen = [start]
    with np.errstate(over="ignore"):  # huge coordinates square to inf, as in the native code
        for _ in range(1, k):
            last = p[chosen[-1]]
            dist[chosen[-1]] = -1
            d = (p[:, 0] - last[0]) ** 2 + (p[:, 1] - last[1]) ** 2
            d = d + (p[:, 2] - last[2]) ** 2
            np.minimum(dist, d, out=dist)
            chosen.append(int(np.argmax(dist)))
    return np.array(chosen, dtype=np.int64)


def numpy_cell_sample(points: np.ndarray, cell_size: float, representative: str = "centre") -> np.ndarray:
    """One point per cell of the grid at the bounding-box minimum, cells in first-seen order."""
    p = np.asarray(points)
    dtype = p.dtype.type
    lo = p.min(axis=0)
    rel = p - lo
    inv = dtype(1.0 / cell_size)
    dims = np.floor((p.max(axis=0).astype(np.float64) - lo) / cell_size).astype(np.int64) + 1
    ijk = np.minimum((rel * inv).astype(np.int64), dims - 1)
    keys = ijk[:, 0] + dims[0] * (ijk[:, 1] + dims[1] * ijk[:, 2])
    _, first = np.unique(keys, return_index=True)
    reps = []
    for i in np.sort(first):
        members = np.flatnonzero(keys == keys[i])
        if representative == "centre":
            target = (ijk[i].astype(dtype) + dtype(0.5)) * dtype(cell_size)
        else:
            target = rel[members].astype(np.float64).mean(axis=0)
        diff = rel[members] - target.astype(p.dtype)
        d = (diff[:, 0] * diff[:, 0] + diff[:, 1] * diff[:, 1]) + diff[:, 2] * diff[:, 2]
        reps.append(members[int(np.argmin(d))])
    return np.array(reps, dtype=np.int64)


def numpy_fps_continue(points: np.ndarray, chosen: np.ndarray, k: int) -> np.ndarray:
    """Continues FPS from the already chosen indices until there are k (float64 distances)."""
    p = np.asarray(points, dtype=np.float64)
    dist = np.full(len(p), np.inf)
    for i in chosen:
        np.minimum(dist, ((p - p[i]) ** 2).sum(axis=1), out=dist)
    out = list(chosen)
    dist[out] = -1
    while len(out) < k:
        j = int(np.argmax(dist))
        out.append(j)
        np.minimum(dist, ((p - p[j]) ** 2).sum(axis=1), out=dist)
        dist[out] = -1
    return np.array(out, dtype=np.int64)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(1234)


class Reference:
    """The numpy references, handed to tests as the `reference` fixture."""

    ifps = staticmethod(numpy_ifps)
    cell_sample = staticmethod(numpy_cell_sample)
    fps_continue = staticmethod(numpy_fps_continue)


@pytest.fixture
def reference() -> type[Reference]:
    return Reference


@pytest.fixture
def start_in_own_group():
    """start(command, **popen_args): the command in a process group of its own, as a terminal
    starts a job, with Ctrl-C's default action: a shell's background job (CI started with `&`)
    inherits SIGINT ignored, Python then leaves it ignored, and the command would not stop."""
    import signal
    import subprocess

    def start(command, **popen_args) -> subprocess.Popen:
        def default_interrupt() -> None:
            signal.signal(signal.SIGINT, signal.SIG_DFL)

        return subprocess.Popen(command, start_new_session=True, preexec_fn=default_interrupt, **popen_args)

    return start


@pytest.fixture
def stops_cleanly():
    """check(process, sig): sends `sig` to the process group of a command started by
    start_in_own_group (as a terminal's Ctrl-C reaches the whole group) and asserts that it
    stops within 10 s with exit 130 and one "stopped" line, no traceback, and leaves no
    process of its group (workers, multiprocessing's tracker) behind."""
    import os
    import signal
    import time

    def check(process, sig: str) -> None:
        os.killpg(process.pid, getattr(signal, sig))
        start = time.monotonic()
        _, err = process.communicate(timeout=60)
        assert time.monotonic() - start < 10
        assert process.returncode == 130 and "stopped" in err and "Traceback" not in err
        gone = time.monotonic() + 5
        while time.monotonic() < gone:
            try:
                os.killpg(process.pid, 0)
            except ProcessLookupError:
                break
            time.sleep(0.1)
        with pytest.raises(ProcessLookupError):
            os.killpg(process.pid, 0)

    return check
