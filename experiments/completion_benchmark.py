"""`occbench bench completion`: accuracy against the baselines and latency against PF-Net's
own sampler, measured side by side in one run.

Accuracy: held-out vehicles (seeds the training data never used) scanned as the training
data is (lidar.dataset's random viewpoints), at each of the paper's five densities; and the
sumo-data car meshes scanned the same way (real meshes our generator did not make). Every
method completes the same partial clouds; the table gives mean Pred->GT and GT->Pred in the
paper's normalised units (experiments.metrics), times 1000.

Latency: one vehicle of n = 10048 points on one core, t1 + t2 of the same weights with
Cell-IFPS and with PF-Net's original sampler, alternating, median of `repeats`; and the
vehicles per second of complete_batch over a frame's worth of vehicles.
"""

from __future__ import annotations

import statistics
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from completion import Completer, complete
from experiments.metrics import errors
from experiments.pinning import one_core
from lidar.dataset import DatasetConfig, make_sample
from lidar.targets import DENSITIES

METHODS = ("pfnet/cell_ifps", "pfnet/ifps", "mirror", "box", "none")
TEST_SEED = 10_000  # training data uses small seeds; these vehicles are new
SAMPLER_TOLERANCE = 0.03  # Cell-IFPS within 3% of exact IFPS
LATENCY_RATIO = 30.0
LATENCY_MS = 20.0


@dataclass(frozen=True)
class AccuracyRow:
    vehicles: str  # "held-out" or "sumo-data"
    density: int
    count: int
    pred_gt: dict[str, float]  # method -> mean Pred->GT, normalised units
    gt_pred: dict[str, float]


@dataclass(frozen=True)
class Latency:
    n: int
    cell_ms: float
    cell_t1_ms: float
    cell_t2_ms: float
    reference_ms: float
    batch_size: int
    vehicles_per_s: float

    @property
    def ratio(self) -> float:
        return self.reference_ms / self.cell_ms


def held_out_samples(vehicles: str, density: int, count: int) -> list[dict]:
    """`count` scans of held-out vehicles ("held-out": generated with seeds training never
    uses; "sumo-data": the sumo-data meshes) at `density` points, as lidar.dataset samples;
    the same scans on every call."""
    builtin = vehicles == "sumo-data"
    config = DatasetConfig(
        samples=count,
        seed=TEST_SEED + density + (1 if builtin else 0),
        points=density,
        vehicles="builtin" if builtin else "procedural",
    )
    return [make_sample(config, i) for i in range(count)]


def _predict(completer: Completer, method: str, partial: np.ndarray) -> np.ndarray:
    if method.startswith("pfnet/"):
        return completer.complete(partial, sampler=method.split("/")[1]).missing
    return complete(partial, method=method).missing


def accuracy(completer: Completer, vehicles: str, density: int, count: int) -> AccuracyRow:
    scores = {m: ([], []) for m in METHODS}
    for s in held_out_samples(vehicles, density, count):
        missing = s["complete"][~s["visible"]]
        for method in METHODS:
            e = errors(_predict(completer, method, s["partial"].astype(np.float64)), missing, s["complete"])
            scores[method][0].append(e.pred_gt)
            scores[method][1].append(e.gt_pred)
    return AccuracyRow(
        vehicles,
        density,
        count,
        {m: float(np.mean(v[0])) for m, v in scores.items()},
        {m: float(np.mean(v[1])) for m, v in scores.items()},
    )


def latency(completer: Completer, repeats: int, batch_size: int = 8) -> Latency:
    partial = held_out_samples("held-out", DENSITIES[-1], 1)[0]["partial"].astype(np.float64)
    with one_core():
        cell, reference = [], []
        for i in range(repeats + 1):
            a = completer.complete(partial, sampler="cell_ifps")
            b = completer.complete(partial, sampler="ifps_reference")
            if i:  # the first pair warms up
                cell.append(a)
                reference.append(b)
        clouds = [s["partial"] for s in held_out_samples("held-out", DENSITIES[0], batch_size)]
        completer.complete_batch(clouds)
        per_vehicle = statistics.median(
            sum(r.t_total_ms for r in completer.complete_batch(clouds)) / len(clouds) for _ in range(5)
        )
    median = lambda rs, f: statistics.median(f(r) for r in rs)  # noqa: E731
    return Latency(
        len(partial),
        median(cell, lambda r: r.t_total_ms),
        median(cell, lambda r: r.t_sample_ms),
        median(cell, lambda r: r.t_generate_ms),
        median(reference, lambda r: r.t_total_ms),
        batch_size,
        1e3 / per_vehicle,
    )


def run_completion_benchmark(
    *,
    weights=None,
    count: int = 16,
    sumo_count: int = 8,
    densities: Sequence[int] = DENSITIES,
    repeats: int = 15,
    progress: Callable[[str], None] | None = None,
) -> tuple[list[AccuracyRow], Latency]:
    completer = Completer.from_pretrained(weights)
    rows = []
    for vehicles, n in (("held-out", count), ("sumo-data", sumo_count)):
        for density in densities:
            if progress:
                progress(f"{vehicles} vehicles at {density} points")
            rows.append(accuracy(completer, vehicles, density, n))
    if progress:
        progress("latency at 10048 points on one core")
    return rows, latency(completer, repeats)


def check(rows: Sequence[AccuracyRow]) -> list[tuple[str, bool]]:
    """The issue's accuracy targets, one (description, met) per density and vehicle set."""
    out = []
    for r in rows:
        cell, exact, mirror = "pfnet/cell_ifps", "pfnet/ifps", "mirror"
        if r.vehicles == "held-out":
            beats = r.pred_gt[cell] < r.pred_gt[mirror] and r.gt_pred[cell] < r.gt_pred[mirror]
            out.append((f"{r.density}: Cell-IFPS PF-Net beats mirror on both errors", beats))
            close = max(
                abs(r.pred_gt[cell] / r.pred_gt[exact] - 1), abs(r.gt_pred[cell] / r.gt_pred[exact] - 1)
            )
            out.append(
                (f"{r.density}: Cell-IFPS within 3% of exact IFPS ({close:.1%})", close <= SAMPLER_TOLERANCE)
            )
        else:
            out.append(
                (f"{r.density} sumo-data: beats mirror on GT->Pred", r.gt_pred[cell] < r.gt_pred[mirror])
            )
    return out


def _verdict(ok: bool) -> str:
    return "met" if ok else "MISSED"


def format_report(rows: Sequence[AccuracyRow], lat: Latency) -> str:
    lines = [
        "Mean Pred->GT / GT->Pred, normalised units x 1000 (lower is better)",
        "",
        "| vehicles | n | count | " + " | ".join(METHODS) + " |",
        "|---|---|---|" + "---|" * len(METHODS),
    ]
    for r in rows:
        cells = " | ".join(f"{1e3 * r.pred_gt[m]:.2f} / {1e3 * r.gt_pred[m]:.2f}" for m in METHODS)
        lines.append(f"| {r.vehicles} | {r.density} | {r.count} | {cells} |")
    lines += ["", "Targets:"]
    lines += [f"- {text}: {_verdict(ok)}" for text, ok in check(rows)]
    lines += [
        "",
        f"Latency, one vehicle of {lat.n} points, one core (median): Cell-IFPS {lat.cell_ms:.2f} ms "
        f"(t1 {lat.cell_t1_ms:.2f} + t2 {lat.cell_t2_ms:.2f}), PF-Net's sampler {lat.reference_ms:.1f} ms: "
        f"{lat.ratio:.1f}x (target >= {LATENCY_RATIO:.0f}x: {_verdict(lat.ratio >= LATENCY_RATIO)}; "
        f"<= {LATENCY_MS:.0f} ms: {_verdict(lat.cell_ms <= LATENCY_MS)})",
        f"complete_batch of {lat.batch_size} vehicles (2048 points each), one core: "
        f"{lat.vehicles_per_s:.0f} vehicles/s",
    ]
    return "\n".join(lines)
