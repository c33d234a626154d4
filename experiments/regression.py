"""`occbench regress`: guard a completion model against getting worse as occlusion grows.

A fixed small study: `count` held-out vehicles (experiments.completion_benchmark's scans, the
same for every run) at one density, completed by PF-Net with the given weights and sampler.
Pred->GT and GT->Pred (normalised units) are averaged per occlusion bin and compared with a
baseline JSON: a bin fails when an error exceeds the baseline's by more than the tolerance
(relative). `--write-baseline` records the current figures as the new baseline.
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
FORMAT = "occbench-regress-1"


@dataclass(frozen=True)
class RegressConfig:
    count: int = 48
    density: int = 2048
    sampler: str = "cell_ifps"
    bins: tuple[float, ...] = (0.0, 0.6, 0.7, 0.8, 0.9)
    tolerance: float = 0.10  # relative worsening allowed per bin and error


@dataclass(frozen=True)
class Bin:
    lo: float
    hi: float
    count: int
    pred_gt: float
    gt_pred: float


def measure(config: RegressConfig, weights: str | Path | None = None) -> list[Bin]:
    """The per-bin mean errors of the fixed study (module docstring)."""
    from completion import Completer
    from experiments.completion_benchmark import held_out_samples
    from experiments.metrics import errors

    completer = Completer.from_pretrained(weights)
    scored = []
    for s in held_out_samples("held-out", config.density, config.count):
        result = completer.complete(s["partial"], sampler=config.sampler)
        e = errors(result.missing, s["complete"][~s["visible"]], s["complete"])
        scored.append((float(s["occlusion"]), e.pred_gt, e.gt_pred))
    bins = []
    edges = [*config.bins, 1.0]
    for lo, hi in itertools.pairwise(edges):
        inside = [x for x in scored if lo < x[0] <= hi or (lo == 0.0 and x[0] == 0.0)]
        if inside:
            bins.append(
                Bin(
                    lo,
                    hi,
                    len(inside),
                    float(np.mean([x[1] for x in inside])),
                    float(np.mean([x[2] for x in inside])),
                )
            )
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
    for b in bins:
        figures = (b.lo, b.hi, b.pred_gt, b.gt_pred)
        if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in figures):
            raise ValueError(f"bin {b.lo}-{b.hi} has a figure that is not a finite number: {figures}")


def read_baseline(path: Path) -> tuple[RegressConfig, list[Bin], str]:
    try:
        data = read_json(path)
        if not isinstance(data, dict):
            raise ValueError("not a JSON object")
        if data.get("format") != FORMAT:
            raise ValueError(f"format {data.get('format')!r}, expected {FORMAT!r}")
        config = RegressConfig(**{**data["config"], "bins": tuple(data["config"]["bins"])})
        bins = [Bin(**b) for b in data["bins"]]
        _check_baseline(config, bins)
        return config, bins, data.get("weights_sha256", "")
    except (OSError, KeyError, TypeError, ValueError) as error:
        raise ValueError(f"{path}: not a readable regression baseline ({error})") from None


def compare(baseline: list[Bin], current: list[Bin], tolerance: float) -> tuple[bool, str]:
    """(passed, a Markdown table of every bin with its verdict)."""
    now = {(b.lo, b.hi): b for b in current}
    lines = [
        "| occlusion | vehicles | Pred->GT base | now | GT->Pred base | now | verdict |",
        "|---|---|---|---|---|---|---|",
    ]
    passed = True
    for b in baseline:
        c = now.get((b.lo, b.hi))
        if c is None:
            lines.append(
                f"| {b.lo:g}-{b.hi:g} | 0 | {1e3 * b.pred_gt:.3f} | - | {1e3 * b.gt_pred:.3f} | - | EMPTY |"
            )
            passed = False
            continue
        pairs = (("Pred->GT", b.pred_gt, c.pred_gt), ("GT->Pred", b.gt_pred, c.gt_pred))
        worse = [name for name, old, new in pairs if new > old * (1 + tolerance)]
        passed &= not worse
        verdict = "ok" if not worse else "WORSE: " + ", ".join(worse)
        lines.append(
            f"| {b.lo:g}-{b.hi:g} | {c.count} | {1e3 * b.pred_gt:.3f} | {1e3 * c.pred_gt:.3f} | "
            f"{1e3 * b.gt_pred:.3f} | {1e3 * c.gt_pred:.3f} | {verdict} |"
        )
    return passed, "\n".join(lines)


def regress(baseline: Path = DEFAULT_BASELINE, weights: str | Path | None = None) -> tuple[bool, str]:
    """Runs the baseline's study with `weights` (default: the shipped ones) and compares."""
    config, bins, _ = read_baseline(baseline)
    passed, table = compare(bins, measure(config, weights), config.tolerance)
    header = (
        f"errors x 1000 (normalised units) per occlusion bin, {config.count} held-out vehicles at "
        f"{config.density} points, {config.sampler}; tolerance {config.tolerance:.0%}"
    )
    return passed, header + "\n\n" + table
