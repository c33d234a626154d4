"""`occbench regress`: guard a completion model against getting worse as occlusion grows.

A fixed small study: `count` held-out vehicles (experiments.completion_benchmark's scans, the
same for every run) at one density, completed with the given weights and sampler by each of
the config's methods: "pfnet", the model alone (what the weights themselves do), and
"symmetric", the default completion (the model fused with the mirror image, told the sensor's
position and the ground, as `completion.complete` is by a caller who knows them). Per method
and occlusion bin it averages Pred->GT and GT->Pred (normalised units) and the length and
width errors of the footprint a planner fits to the partial with the prediction
(experiments.clearance.footprint, metres), and compares them with a baseline JSON: a bin fails
when an error exceeds the baseline's by more than the tolerance (relative; a footprint's also
by more than FOOTPRINT_SLACK, so that a change within a scan's range noise passes a bin whose
error is a few millimetres). `--write-baseline` records the current figures as the new
baseline.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from storage.atomic import written_whole
from storage.json_files import read_json

DEFAULT_BASELINE = Path(__file__).parent / "baselines" / "regress_default.json"
FORMAT = "occbench-regress-2"  # 1: PF-Net alone, no footprints
METHODS = ("pfnet", "symmetric")
FOOTPRINT_SLACK = 0.01  # m a footprint error may grow by beyond the tolerance (range noise)


@dataclass(frozen=True)
class RegressConfig:
    count: int = 48
    density: int = 2048
    sampler: str = "cell_ifps"
    bins: tuple[float, ...] = (0.0, 0.6, 0.7, 0.8, 0.9)
    tolerance: float = 0.10  # relative worsening allowed per bin and error
    methods: tuple[str, ...] = METHODS


@dataclass(frozen=True)
class Bin:
    """One method's mean errors over the vehicles of one occlusion bin (lo, hi]."""

    method: str
    lo: float
    hi: float
    count: int
    pred_gt: float  # normalised units, as experiments.metrics.errors
    gt_pred: float
    length: float  # m, |footprint length - true length| of the partial with the prediction
    width: float  # m, the same across


def measure(config: RegressConfig, weights: str | Path | None = None) -> list[Bin]:
    """The per-method, per-bin mean errors of the fixed study (module docstring)."""
    from completion import Completer
    from experiments.clearance import footprint
    from experiments.completion_benchmark import held_out_samples, predict
    from experiments.metrics import errors
    from lidar.sensors import sensor

    completer = Completer.from_pretrained(weights)
    samples = held_out_samples("held-out", config.density, config.count)
    edges = [*config.bins, 1.0]
    bins = []
    for method in config.methods:
        scored = []
        for s in samples:
            # the samples' vehicles stand on the ground at z = 0 of their frame; PF-Net alone
            # is told nothing
            name = f"pfnet/{config.sampler}" if method == "pfnet" else method
            context = {
                "sensor": s["sensor_position"],
                "ground": 0.0,
                "top_elevation": sensor(str(s["sensor"])).top_elevation,
            }
            missing = predict(completer, name, s["partial"], context, sampler=config.sampler)
            e = errors(missing, s["complete"][~s["visible"]], s["complete"])
            fp = footprint(np.concatenate([s["partial"], missing]))
            length, width = abs(fp.length - s["dims"][0]), abs(fp.width - s["dims"][1])
            scored.append((float(s["occlusion"]), e.pred_gt, e.gt_pred, length, width))
        for lo, hi in itertools.pairwise(edges):
            inside = np.array([x[1:] for x in scored if lo < x[0] <= hi or (lo == 0.0 and x[0] == 0.0)])
            if len(inside):
                bins.append(Bin(method, lo, hi, len(inside), *(float(v) for v in inside.mean(axis=0))))
    return bins


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def write_baseline(path: Path, config: RegressConfig, bins: list[Bin], weights: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    data = {
        "format": FORMAT,
        "config": asdict(config),
        "weights_sha256": _digest(weights),
        "bins": [asdict(b) for b in bins],
    }
    with written_whole(path) as tmp:
        tmp.write_text(json.dumps(data, indent=1) + "\n")
    return path


def _check_baseline(config: RegressConfig, bins: list[Bin]) -> None:
    """ValueError unless the baseline can fail: a gate with no bin, or a NaN or infinite
    tolerance or figure (every comparison with NaN is false), would pass whatever it measured."""
    if not bins:
        raise ValueError("it has no bins: it would check nothing")
    if not (math.isfinite(config.tolerance) and config.tolerance >= 0):
        raise ValueError(f"its tolerance must be a finite number >= 0, got {config.tolerance}")
    unknown = sorted({*config.methods, *(b.method for b in bins)} - set(METHODS))
    if unknown or not config.methods:
        raise ValueError(f"its methods must be some of {METHODS}, got {unknown or list(config.methods)}")
    for b in bins:
        figures = (b.lo, b.hi, b.pred_gt, b.gt_pred, b.length, b.width)
        if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in figures):
            raise ValueError(
                f"bin {b.method} {b.lo}-{b.hi} has a figure that is not a finite number: {figures}"
            )


def read_baseline(path: Path) -> tuple[RegressConfig, list[Bin], str]:
    try:
        data = read_json(path)
        if not isinstance(data, dict):
            raise ValueError("not a JSON object")
        if data.get("format") != FORMAT:
            raise ValueError(
                f"format {data.get('format')!r}, expected {FORMAT!r}; record it again with --write-baseline"
            )
        given = data["config"]
        config = RegressConfig(**{**given, "bins": tuple(given["bins"]), "methods": tuple(given["methods"])})
        bins = [Bin(**b) for b in data["bins"]]
        _check_baseline(config, bins)
        return config, bins, data.get("weights_sha256", "")
    except (OSError, KeyError, TypeError, ValueError) as error:
        raise ValueError(f"{path}: not a readable regression baseline ({error})") from None


def compare(baseline: list[Bin], current: list[Bin], tolerance: float) -> tuple[bool, str]:
    """(passed, a Markdown table of every method and bin with its verdict)."""
    now = {(b.method, b.lo, b.hi): b for b in current}
    lines = [
        "| method | occlusion | vehicles | Pred->GT base | now | GT->Pred base | now "
        "| length base | now | width base | now | verdict |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    passed = True
    for b in baseline:
        c = now.get((b.method, b.lo, b.hi))
        base = (1e3 * b.pred_gt, 1e3 * b.gt_pred, b.length, b.width)
        if c is None:
            cells = " | ".join(f"{v:.3f} | -" for v in base)
            lines.append(f"| {b.method} | {b.lo:g}-{b.hi:g} | 0 | {cells} | EMPTY |")
            passed = False
            continue
        checks = (
            ("Pred->GT", b.pred_gt, c.pred_gt, 0.0),
            ("GT->Pred", b.gt_pred, c.gt_pred, 0.0),
            ("length", b.length, c.length, FOOTPRINT_SLACK),
            ("width", b.width, c.width, FOOTPRINT_SLACK),
        )
        worse = [name for name, old, new, slack in checks if new > old * (1 + tolerance) + slack]
        passed &= not worse
        verdict = "ok" if not worse else "WORSE: " + ", ".join(worse)
        cells = " | ".join(
            f"{old:.3f} | {new:.3f}"
            for old, new in zip(base, (1e3 * c.pred_gt, 1e3 * c.gt_pred, c.length, c.width), strict=True)
        )
        lines.append(f"| {b.method} | {b.lo:g}-{b.hi:g} | {c.count} | {cells} | {verdict} |")
    return passed, "\n".join(lines)


def regress(baseline: Path = DEFAULT_BASELINE, weights: str | Path | None = None) -> tuple[bool, str]:
    """Runs the baseline's study with `weights` (default: the shipped ones) and compares."""
    config, bins, _ = read_baseline(baseline)
    passed, table = compare(bins, measure(config, weights), config.tolerance)
    header = (
        f"errors x 1000 (normalised units) and footprint errors (m) per method and occlusion bin, "
        f"{config.count} held-out vehicles at {config.density} points, {config.sampler}; tolerance "
        f"{config.tolerance:.0%} (footprints: and {100 * FOOTPRINT_SLACK:g} cm)"
    )
    return passed, header + "\n\n" + table
