"""The exact-count point samplers: IFPS, cell sampling and Cell-IFPS, on the native core.

Every sampler takes one cloud ``(n, 3)``, a stacked batch ``(b, n, 3)`` or a list of clouds,
float32 or float64 in any units, and returns int64 indices into the input, in selection order:
``(k,)`` for one cloud, ``(b, k)`` for a stacked batch, a list for a list. A batch is sampled in
one call that releases the GIL and spreads the clouds over ``threads`` threads (default: one
per cloud, up to the cores).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from completion.sampling import clouds as _clouds


def _installed_native():
    """The compiled module of the installed occbench, or None. Python started in the
    repository root imports the source tree, which shadows the installed package and has no
    compiled module of its own; pip's record of the installed files says where it is."""
    import sys
    from importlib import metadata, util

    try:
        files = metadata.distribution("occbench").files or []
    except metadata.PackageNotFoundError:
        return None
    for file in files:
        if file.parts[:2] == ("completion", "sampling") and file.name.startswith("_native."):
            spec = util.spec_from_file_location(f"{__package__}._native", file.locate())
            if spec is None:
                return None
            module = util.module_from_spec(spec)
            spec.loader.exec_module(module)
            sys.modules[spec.name] = module
            return module
    return None


try:
    from completion.sampling import _native
except ImportError as error:  # a source checkout: the installed build, else none at all
    _native = _installed_native()
    if _native is None:
        raise ImportError(
            "occbench's native sampler is not built: install the package with `pip install .` "
            "from the repository root (it compiles completion/sampling/native)"
        ) from error


def _start_indices(batch: _clouds.Batch, start: Any, seed: Any) -> list[int]:
    if start is not None and seed is not None:
        raise ValueError("give either start or seed, not both")
    if start is not None:
        if isinstance(start, (bool, np.bool_)) or not isinstance(start, (int, np.integer)):
            raise TypeError(f"start must be an integer index, got {type(start).__name__} {start!r}")
        for i, c in enumerate(batch.clouds):
            if not 0 <= start < c.shape[0]:
                where = "the cloud" if batch.form == "single" else f"cloud {i}"
                raise ValueError(f"start={start} is outside {where} ({c.shape[0]} points)")
        return [int(start)] * len(batch.clouds)
    if seed is not None:
        rng = np.random.default_rng(seed)
        return [int(rng.integers(c.shape[0])) for c in batch.clouds]
    return [0] * len(batch.clouds)


def ifps(
    points: Any,
    k: int,
    *,
    start: int | None = None,
    seed: int | np.random.Generator | None = None,
    threads: int | None = None,
) -> np.ndarray | list[np.ndarray]:
    """Exact iterative farthest point sampling.

    points: (n, 3), (b, n, 3) or a list of (n_i, 3); float32 or float64, any units.
    k: number of samples, 1 <= k <= n.
    start: index of the first sample. Else it is drawn from ``seed`` (an int or a
        numpy Generator; one draw per cloud), else 0.
    Returns int64 indices in selection order: each next index is the point farthest (squared
    Euclidean distance, in the input's precision) from those chosen before it, the lowest
    index among ties. Identical points still give distinct indices.
    """
    batch = _clouds.as_batch(points)
    k = _clouds.check_count(k)
    _clouds.check_k_fits(batch, k)
    starts = _start_indices(batch, start, seed)
    native = getattr(_native, f"ifps_{batch.dtype_suffix}")
    results = native(batch.clouds, k, starts, _clouds.thread_count(threads, batch))
    return _clouds.shape_result(batch, results)


def cell_sample(
    points: Any, cell_size: float, *, representative: str = "centre", threads: int | None = None
) -> np.ndarray | list[np.ndarray]:
    """The paper's cell sampling: one point per occupied cell of a cubic grid.

    The grid starts at the cloud's bounding-box minimum with cubes of edge ``cell_size`` (in
    the cloud's units). Each occupied cell contributes one point: with ``representative=
    "centre"`` (the paper's rule) the point nearest the cell's centre, with ``"centroid"`` the
    point nearest the mean of the cell's points; the lowest index among ties. The count
    follows from the cell size. Indices come in the order in which the cells are first met in
    the input; a batch gives a list, since counts differ.
    """
    batch = _clouds.as_batch(points)
    cell_size = _clouds.check_number(cell_size, "cell_size")
    native = getattr(_native, f"cell_sample_{batch.dtype_suffix}")
    # the native core checks the values (a finite positive size, a known representative)
    results = native(batch.clouds, cell_size, str(representative), _clouds.thread_count(threads, batch))
    return results[0] if batch.form == "single" else results


@dataclass(frozen=True)
class CellIfpsResult:
    """One Cell-IFPS run in detail.

    indices: (k,) int64, the cell representatives first, then the points added by farthest
        point steps.
    cell_size: the chosen cell edge, in the cloud's units.
    cells: how many points came from cell sampling.
    added: how many farthest point steps completed the count (k - cells).
    passes: counting passes spent choosing the cell size.
    tries: candidate floors the farthest point steps took (1 usually; a floor set too high is
        lowered and the steps go on; 0 when none were added).
    phases_us: wall time of each phase of the call (CELL_IFPS_PHASES, in order), microseconds.
    """

    indices: np.ndarray
    cell_size: float
    cells: int
    added: int
    passes: int
    tries: int
    phases_us: dict[str, float]


# The phases of a Cell-IFPS call (native/cell_ifps.hpp): the cloud read into relative
# coordinates, the cell size search, the cells numbered at the chosen size, each cell's
# representative (and every point's distance to it), the farthest point steps.
CELL_IFPS_PHASES = ("read", "size_search", "numbering", "representatives", "farthest_steps")


def _grid_shifts(batch: _clouds.Batch, seed: Any, stages: int) -> list[tuple[float, float, float]]:
    """One shift per stage and cloud, stage by stage: the first stage's draws are cell_ifps's."""
    if seed is None:
        return [(0.0, 0.0, 0.0)] * (len(batch.clouds) * stages)
    rng = np.random.default_rng(seed)
    return [tuple(float(v) for v in rng.random(3)) for _ in range(stages) for _ in batch.clouds]


# The share of k that cell sampling provides by default; farthest point steps add the rest.
# 0.75 keeps coverage within 10% and Chamfer within 5% of exact IFPS on LiDAR-like scans and
# box surfaces at every size (occbench bench sampling measures it; 0.9 let the Chamfer of a
# ring-structured scan drift to 1.06); 1.0 is closest to the paper's procedure.
DEFAULT_FILL = 0.75


def _check_stages(ks: Any) -> list[int]:
    if isinstance(ks, (str, bytes)) or not isinstance(ks, Sequence) or len(ks) == 0:
        raise TypeError(f"ks must be a non-empty sequence of counts, got {ks!r}")
    counts = [_clouds.check_count(k, f"ks[{s}]") for s, k in enumerate(ks)]
    for s in range(1, len(counts)):
        if counts[s] > counts[s - 1]:
            raise ValueError(
                f"each stage samples the one before: ks[{s}]={counts[s]} is more than "
                f"ks[{s - 1}]={counts[s - 1]}"
            )
    return counts


def _cell_ifps_native(
    points: Any, ks: list[int], seed: Any, threads: int | None, fill: float, representative: str
):
    batch = _clouds.as_batch(points)
    _clouds.check_k_fits(batch, ks[0])
    fill = _clouds.check_number(fill, "fill")
    native = getattr(_native, f"cell_ifps_{batch.dtype_suffix}")
    # the native core checks the values (fill in (0, 1], a known representative, the shifts)
    indices, infos = native(
        batch.clouds,
        ks,
        fill,
        str(representative),
        _grid_shifts(batch, seed, len(ks)),
        _clouds.thread_count(threads, batch),
    )
    return batch, indices, infos


def cell_ifps(
    points: Any,
    k: int,
    *,
    seed: int | np.random.Generator | None = None,
    fill: float = DEFAULT_FILL,
    representative: str = "centroid",
    threads: int | None = None,
) -> np.ndarray | list[np.ndarray]:
    """The paper's Cell-IFPS: cell sampling corrected to exactly k points by IFPS steps.

    points: (n, 3), (b, n, 3) or a list of (n_i, 3); float32 or float64, any units.
    k: number of samples, 1 <= k <= n; the result always holds exactly k distinct indices.
    seed: shifts the grid by a random fraction of a cell on each axis (one draw per cloud);
        None keeps the grid at the bounding-box minimum, so the result is deterministic.
    fill: the share of k that cell sampling provides, in (0, 1]; the rest comes from farthest
        point steps. Lower is closer to IFPS and slower.
    representative: "centroid" (default: the point nearest the mean of its cell, which keeps
        to the surface) or "centre" (the paper's rule: the point nearest the cell's centre).

    How it works (native/cell_ifps.hpp and native/farthest_steps.hpp have the details): a few
    counting passes (on a subsample of a large cloud) choose the cell size whose occupied-cell
    count lands in [fill*k - k/8, fill*k] by a power-law secant search; cell sampling at that
    size gives one point per cell; the missing points are then added by exact farthest point
    steps from the remainder, each the point farthest from all chosen so far. Only points far
    enough from their own cell's representative to be picked are compared, bucket by bucket.
    The count never overshoots k, so the removal correction of the paper never has to run.
    """
    k = _clouds.check_count(k)
    batch, indices, _ = _cell_ifps_native(points, [k], seed, threads, fill, representative)
    return _clouds.shape_result(batch, [stages[0] for stages in indices])


def cell_ifps_stages(
    points: Any,
    ks: Sequence[int],
    *,
    seed: int | np.random.Generator | None = None,
    fill: float = DEFAULT_FILL,
    representative: str = "centroid",
    threads: int | None = None,
) -> list[np.ndarray] | list[list[np.ndarray]]:
    """Cell-IFPS in stages, each sampling the points of the one before (PF-Net's input pyramid,
    n -> 1024 -> 512: ks = (1024, 512)), in one call.

    points, seed, fill, representative, threads: as cell_ifps. ks: non-increasing counts, the
    first at most n. Returns one result per stage, each shaped as cell_ifps's for that count
    ((k,), (b, k) or a list) and holding indices into `points` itself. Stage s is cell_ifps of
    the previous stage's points, so without a seed stage 2 equals
    ``first[cell_ifps(points[first], ks[1])]``; with one, the first stage's grid shifts are
    cell_ifps's for the same seed, and each later stage draws its own after them. A batch
    runs every stage of a cloud on one thread, the previous stage's points still in its cache.
    """
    counts = _check_stages(ks)
    batch, indices, _ = _cell_ifps_native(points, counts, seed, threads, fill, representative)
    return [_clouds.shape_result(batch, [stages[s] for stages in indices]) for s in range(len(counts))]


def cell_ifps_details(
    points: np.ndarray,
    k: int,
    *,
    seed: int | np.random.Generator | None = None,
    fill: float = DEFAULT_FILL,
    representative: str = "centroid",
) -> CellIfpsResult:
    """cell_ifps of one (n, 3) cloud, with the cell size, the split between cells and steps, and
    where the call's time went (CellIfpsResult.phases_us)."""
    if not isinstance(points, np.ndarray) or points.ndim != 2:
        what = f"shape {points.shape}" if isinstance(points, np.ndarray) else type(points).__name__
        raise ValueError(
            f"cell_ifps_details takes one cloud of shape (n, 3), got {what}; use cell_ifps for a batch"
        )
    _, indices, infos = _cell_ifps_native(points, [_clouds.check_count(k)], seed, 1, fill, representative)
    cell_size, cells, added, passes, tries, phase_ns = infos[0][0]
    phases = {name: ns / 1e3 for name, ns in zip(CELL_IFPS_PHASES, phase_ns, strict=True)}
    return CellIfpsResult(indices[0][0], cell_size, cells, added, passes, tries, phases)


def fps_kernel() -> str:
    """The exact-FPS kernel this CPU runs: "avx2" or "scalar" (same indices either way)."""
    return _native.fps_kernel()
