"""`occbench bench lidar`: scanning a frame's targets against scanning a whole revolution.

For one frame of each of the paper's situations (SUMO, seed 0, middle frame), the sensor's
own rays are cast twice, alternately in one process: all of one revolution, and only those
pointing into a target's angular window (lidar.windows). Each time is the median of
`repeats` runs after a warm-up. The two must give the same returns on every target (checked
on every run), so the ratio is a speedup for the same answer.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from lidar.casters import CASTERS, open_world
from lidar.scan import Scan, scan
from lidar.sensors import sensor as preset
from scene.generate import make_scenario
from scene.situations import SITUATIONS

TARGET_MS = 50.0  # issue 4: a frame's targets at HDL-64E resolution


@dataclass(frozen=True)
class Row:
    situation: str
    caster: str
    targets: int
    rays_full: int
    rays_window: int
    target_hits: int
    ms_full: float
    ms_window: float

    @property
    def speedup(self) -> float:
        return self.ms_full / self.ms_window


def _same_target_returns(full: Scan, window: Scan, targets: Sequence[str]) -> bool:
    on_full = np.isin(full.label, targets)
    on_window = np.isin(window.label, targets)
    return np.array_equal(full.ray[on_full], window.ray[on_window]) and np.allclose(
        full.points_world[on_full], window.points_world[on_window], equal_nan=True
    )


def available_casters() -> list[str]:
    try:
        import embreex  # noqa: F401
    except ImportError:
        return ["pybullet"]
    return list(CASTERS)


def run_lidar_benchmark(
    *, sensor_name: str = "hdl64", casters: Sequence[str] | None = None, repeats: int = 7, progress=None
) -> list[Row]:
    spec = preset(sensor_name)
    rows = []
    for situation in SITUATIONS:
        scenario = make_scenario("sumo", situation, seed=0)
        frame = scenario.frames[len(scenario.frames) // 2]
        targets = [a.id for a in frame.others]
        for caster in casters or available_casters():
            if progress:
                progress(f"{situation} on {caster}")
            full_ms, window_ms = [], []
            with open_world(caster) as world:
                for i in range(repeats + 1):  # the first pair is the warm-up
                    t0 = time.perf_counter()
                    full = scan(world, frame, spec, seed=i)
                    t1 = time.perf_counter()
                    window = scan(world, frame, spec, seed=i, targets=targets)
                    t2 = time.perf_counter()
                    if not _same_target_returns(full, window, targets):
                        raise RuntimeError(f"{situation}/{caster}: the window scan changed the returns")
                    if i:
                        full_ms.append(1e3 * (t1 - t0))
                        window_ms.append(1e3 * (t2 - t1))
            rows.append(
                Row(
                    situation,
                    caster,
                    len(targets),
                    len(full.ray),
                    len(window.ray),
                    int(np.isin(window.label, targets).sum()),
                    statistics.median(full_ms),
                    statistics.median(window_ms),
                )
            )
    return rows


def format_report(rows: Sequence[Row], sensor_name: str = "hdl64") -> str:
    lines = [
        f"Targets of one frame vs one whole revolution, {sensor_name}, median ms (same target returns)",
        "",
        "| situation | caster | targets | rays full | rays window | target hits | full ms | window ms "
        "| speedup |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r.situation} | {r.caster} | {r.targets} | {r.rays_full} | {r.rays_window} | {r.target_hits} "
            f"| {r.ms_full:.1f} | {r.ms_window:.1f} | {r.speedup:.1f}x |"
        )
    worst = max(r.ms_window for r in rows if r.caster == "pybullet") if rows else float("nan")
    verdict = "met" if worst <= TARGET_MS else "MISSED"
    lines += [
        "",
        f"slowest frame's targets on pybullet (the default): {worst:.1f} ms; "
        f"target <= {TARGET_MS:.0f} ms: {verdict}",
    ]
    return "\n".join(lines)
