"""`occbench bench completion`: accuracy against the baselines and latency against PF-Net's
own sampler, measured side by side in one run.

Accuracy: held-out vehicles (seeds the training data never used) scanned as the training
data is (lidar.dataset's random viewpoints), at each of the paper's five densities; and the
sumo-data car meshes scanned the same way (real meshes our generator did not make). Every
method completes the same partial clouds; the table gives mean Pred->GT and GT->Pred in the
paper's normalised units (experiments.metrics), times 1000.

Real cars (experiments.real_cars): every real mesh available here (sumo-data's, and
trigger-rally-data's where installed) in self-occluded views and behind occluders, at
`real_densities`; per view, density and occlusion bin every method's Pred->GT, GT->Pred
(cm^2), CD-L1, F-score, share of points more than 10 cm outside the true box, and the
footprint length / width / centre errors of partial + prediction beside the raw partial's.
Beside them, in the same views, the control group: `procedural_per_body` held-out cars of
each procedural body type (real_cars.procedural_mesh_ids), so that the errors the step to
real meshes adds can be told from the model's errors on its own generator's cars.
"symmetric" is the default completion with what the scan shows (sensor, ground, the other
returns); "symmetric-blind" the same without them. Beside them, as a reference and not a
method, "ideal-exterior" (experiments.real_cars.ideal_exterior): 512 points of the true hidden
exterior, what a completion that knew every surface a sensor could see would score.
Which real-car views (RealViews, `real_per_mesh`): by default the first two of each mesh,
view kind and density (real_cars.make_view's index), the ones the completion was developed
on; later ones it never saw. Each view can also be shown in a frame turned by a heading
error, as a detector's box gives it, the prediction turned back before it is scored; with
`align`, every method then completes aligned to the partial's own footprint
(completion.heading); with `crop`, every method is given what a box cut out of the scan holds
(the car's returns and the road's beside and under it, `box_crop`), while the footprint
figures stay those of the car's own returns and the prediction; with `strays`, that many of the
partial's points are given twice, once pushed on along their rays as a mixed pixel at a
silhouette's edge is (`with_strays`).

Latency: one vehicle of n = 10048 points on one core, t1 + t2 of the same weights with
Cell-IFPS and with PF-Net's original sampler, alternating, median of `repeats`; and the
vehicles per second of complete_batch over a frame's worth of vehicles.
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from completion import Completer, complete
from experiments.metrics import errors
from experiments.pinning import one_core
from lidar.dataset import DatasetConfig, make_sample
from lidar.targets import DENSITIES

METHODS = ("symmetric", "pfnet/cell_ifps", "pfnet/ifps", "mirror", "box", "none")
REAL_METHODS = ("symmetric", "symmetric-blind", "pfnet/cell_ifps", "pfnet/ifps", "mirror")
IDEAL = "ideal-exterior"  # the reference row of the real-car table, scored like the methods
REAL_ROWS = (*REAL_METHODS, IDEAL)
REAL_DENSITIES = (2048, 10048)
OCCLUSION_BINS = (0.0, 0.6, 0.7, 0.8, 1.0)
TEST_SEED = 10_000  # training data uses small seeds; these vehicles are new
SAMPLER_TOLERANCE = 0.03  # Cell-IFPS within 3% of exact IFPS
LATENCY_RATIO = 30.0
LATENCY_MS = 20.0
# m: an extent (length or width) whose raw footprint error is at most this is one the partial
# spans, and there the completed footprint may be at most SPANNED_WORSE worse (issue 10)
SPANNED = 0.10
SPANNED_WORSE = 0.05
MAX_CROP = 2.0  # m: the widest box crop's margin (RealViews.crop)
STRAY_REACH = (0.3, 1.5)  # m past the return a stray of RealViews.strays lies, along its ray
STRAY_SEED = 30_000  # + the view's index: the strays' draw


@dataclass(frozen=True)
class RealViews:
    """Which real-car views are scored, and how they are shown: views first .. first +
    per_mesh - 1 of each mesh, view kind and density (real_cars.make_view's index), each in a
    frame turned by heading_error degrees (one way for even indices, the other for odd), the
    prediction turned back into the view's frame before it is scored; `align`: every method
    completes aligned to the partial's own footprint (completion.heading); `crop` (metres, or
    None): every method completes the scan's returns inside the car's true box widened by that
    much (`box_crop`), the road's among them, not the car's returns alone; `strays`: that many
    stray returns added to what every method completes (`with_strays`); `ground_told`: whether
    "symmetric" is told the ground's height, or only the sensor, the scan's other returns and
    its highest beam (then it takes the ground those returns show,
    completion.ground.ground_from_scan, as a caller with a raw scan gets it)."""

    per_mesh: int = 2
    first: int = 0
    heading_error: float = 0.0  # degrees
    align: bool = False
    crop: float | None = None  # m
    strays: int = 0
    ground_told: bool = True

    def __post_init__(self) -> None:
        if self.per_mesh < 0 or self.first < 0:
            raise ValueError(
                f"views per mesh and the first view must be >= 0, got {self.per_mesh} and {self.first}"
            )
        if not abs(self.heading_error) < 90:
            raise ValueError(f"the heading error must be within (-90, 90) degrees, got {self.heading_error}")
        if self.crop is not None and not 0 <= self.crop <= MAX_CROP:
            raise ValueError(f"the crop's margin must be 0 to {MAX_CROP} m, got {self.crop}")
        if self.strays < 0:
            raise ValueError(f"the stray returns a view must be >= 0, got {self.strays}")

    def describe(self) -> str:
        """One line for the report: which views, how they were shown."""
        last = self.first + self.per_mesh - 1
        which = f"view {self.first}" if last == self.first else f"views {self.first} to {last}"
        line = f"{which} of each mesh, view kind and density"
        if self.heading_error:
            line += f", each in a frame turned {self.heading_error:g} degrees off (alternately either way)"
        if self.align:
            line += ", completed aligned to the partial's fitted footprint"
        if self.crop is not None:
            line += f", each a box crop of the scan {self.crop:g} m wider than the car (the road in it)"
        if self.strays:
            reach = f"{STRAY_REACH[0]:g}-{STRAY_REACH[1]:g} m on along their rays"
            line += f", {self.strays} stray returns added to each ({reach})"
        if not self.ground_told:
            line += ", symmetric not told the ground (it takes the one the scan's other returns show)"
        return line


def with_strays(v, points: np.ndarray, count: int, seed: int) -> np.ndarray:
    """points (n, 3) followed by `count` stray returns: points of real-car view v's partial
    drawn at random (seeded), each pushed on along its ray from v.sensor by STRAY_REACH metres
    (uniform), as a LiDAR's mixed pixels trail a silhouette's edge. Metres, vehicle frame."""
    rng = np.random.default_rng(seed)
    picked = v.partial[rng.choice(len(v.partial), count)]
    rays = picked - v.sensor
    rays /= np.linalg.norm(rays, axis=1, keepdims=True)
    return np.concatenate([points, picked + rays * rng.uniform(*STRAY_REACH, (count, 1))])


def box_crop(v, margin: float) -> tuple[np.ndarray, np.ndarray]:
    """(crop, rest): real-car view v's partial followed by the scan's other returns (v.context)
    inside the car's true box widened by `margin` metres across and along (up to its roof), as a
    detector's box with its bottom on the road cuts them out; and the scan's returns outside it.
    Metres, the view's vehicle frame."""
    inside = np.all((v.context[:, :2] >= v.lo[:2] - margin) & (v.context[:, :2] <= v.hi[:2] + margin), axis=1)
    inside &= v.context[:, 2] <= v.hi[2]
    return np.concatenate([v.partial, v.context[inside]]), v.context[~inside]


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
    symmetric_ms: float  # t1 + t2 of the default completion (Cell-IFPS, fused with the mirror)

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


def predict(
    completer: Completer,
    method: str,
    partial: np.ndarray,
    context: dict | None = None,
    sampler: str | None = None,
    align: bool = False,
) -> np.ndarray:
    """One method's predicted missing region (p, 3) of a partial (n, 3), its frame: "pfnet/S"
    is PF-Net alone with sampler S; "symmetric" the default completion, told `context` (the
    keyword arguments sensor, ground, scan, top_elevation) when one is given, with `sampler` (default: the
    weights'); "symmetric-blind" the same told nothing; any other a baseline's. `align`:
    completed aligned to the partial's fitted footprint (completion.heading)."""
    if method.startswith("pfnet/"):
        return completer.complete(partial, sampler=method.split("/")[1], align=align).missing
    if method in ("symmetric", "symmetric-blind"):
        known = context if method == "symmetric" and context is not None else {}
        return completer.complete(partial, sampler=sampler, symmetric=True, align=align, **known).missing
    return complete(partial, method=method, align=align).missing


@dataclass(frozen=True)
class WorseExtent:
    """One extent of a real-car view that the partial spans and the default completion makes
    more than SPANNED_WORSE worse: which view (real_cars.make_view's arguments) and by how much
    (footprint errors, metres)."""

    mesh_id: str
    view: str
    density: int
    index: int
    extent: str  # "length" or "width"
    raw: float  # the raw partial's footprint error
    completed: float  # partial + the default completion's

    def describe(self) -> str:
        return (
            f"{self.mesh_id} {self.view} {self.density} view {self.index}: {self.extent} "
            f"{self.raw:.3f} -> {self.completed:.3f} m"
        )


@dataclass(frozen=True)
class RealRow:
    """Mean scores (experiments.real_cars.Score) per method over the views of one group."""

    view: str
    density: int
    occlusion: str  # the bin, "0.6-0.7"
    count: int
    scores: dict[str, dict[str, float]]  # method -> Score field -> mean
    raw: dict[str, float]  # the raw partial's footprint errors
    meshes: str = "real"  # "real", or "procedural": the control group (real_cars.procedural_mesh_ids)
    spanned: int = 0  # extents of the views that the partial spans (`spanned_extents`)
    worse: tuple[WorseExtent, ...] = ()  # of those, the ones the default completion makes worse
    views: RealViews = RealViews()  # which views, and how they were shown

    @property
    def spanned_worse(self) -> int:
        return len(self.worse)


def _mean(values: Sequence[float]) -> float:
    finite = [v for v in values if not math.isnan(v)]
    return float(np.mean(finite)) if finite else math.nan


def spanned_extents(raw: dict[str, float], completed: dict[str, float]) -> tuple[list[str], list[str]]:
    """Of one view's length and width: those the raw partial spans (its footprint error within
    SPANNED, metres) and those of them the completed cloud's footprint gets more than
    SPANNED_WORSE worse, by name ("length", "width"). raw, completed: footprint errors by name
    ("length_error", "width_error"), metres."""
    spanned = [e for e in ("length", "width") if raw[f"{e}_error"] <= SPANNED]
    worse = [e for e in spanned if completed[f"{e}_error"] > raw[f"{e}_error"] + SPANNED_WORSE]
    return spanned, worse


def real_car_rows(
    completer: Completer,
    densities: Sequence[int],
    per_mesh: int | RealViews,
    procedural_per_body: int = 0,
    mesh_ids: Sequence[str] | None = None,
) -> list[RealRow]:
    """The real-car evaluation (module docstring), grouped by view, density and occlusion bin;
    then, with `procedural_per_body`, the same of the procedural control group
    (real_cars.procedural_mesh_ids), its rows marked meshes="procedural". per_mesh: the views
    per mesh, view kind and density (the first ones), or the RealViews to score. mesh_ids: the
    real meshes to score (scene.vehicles mesh ids; a user's own: scene.vehicles.mesh_id_for),
    by default every one available here (real_cars.real_mesh_ids)."""
    from experiments import real_cars

    views = per_mesh if isinstance(per_mesh, RealViews) else RealViews(per_mesh)
    ids = real_cars.real_mesh_ids() if mesh_ids is None else list(mesh_ids)
    if not ids:
        raise ValueError("no real meshes to score")
    rows = _view_rows(completer, ids, densities, views, "real")
    if procedural_per_body:
        ids = real_cars.procedural_mesh_ids(procedural_per_body)
        rows += _view_rows(completer, ids, densities, views, "procedural")
    return rows


def shown_prediction(completer: Completer, method: str, v, views: RealViews, index: int) -> np.ndarray:
    """One method's prediction (p, 3) of real-car view v (real_cars.View), in the view's frame:
    completed as `views` shows it (a box crop and stray returns where it says; turned by its
    heading error, either way by `index`; aligned where it says), then turned back."""
    from completion.consistency import ScanContext
    from completion.heading import Turn

    partial, scan = (v.partial, v.context) if views.crop is None else box_crop(v, views.crop)
    if views.strays:
        partial = with_strays(v, partial, views.strays, STRAY_SEED + index)
    context = {"sensor": v.sensor, "scan": scan, "top_elevation": v.top_elevation}
    if views.ground_told:
        context["ground"] = 0.0
    if not views.heading_error:  # the view's own frame, to the bit
        return predict(completer, method, partial, context, align=views.align)
    sign = 1.0 if index % 2 == 0 else -1.0
    turn = Turn(math.radians(sign * views.heading_error), np.array([*(v.lo[:2] + v.hi[:2]) / 2, 0.0]))
    turned = turn.context(ScanContext.of(**context))
    context = {**context, "sensor": turned.sensor, "scan": turned.scan}
    return turn.back(predict(completer, method, turn.forward(partial), context, align=views.align))


@dataclass(frozen=True)
class _Scored:
    """One real-car view's scores: per method (Score fields), the raw partial's footprint
    errors, how many extents it spans, and those of them made worse."""

    scores: dict[str, dict[str, float]]
    raw: dict[str, float]
    spanned: int
    worse: tuple[WorseExtent, ...]


def _view_rows(
    completer: Completer, mesh_ids: Sequence[str], densities: Sequence[int], views: RealViews, meshes: str
) -> list[RealRow]:
    from dataclasses import asdict

    from experiments import real_cars

    groups: dict[tuple, list] = {}
    for mesh_id in mesh_ids:
        for view in real_cars.VIEWS:
            for density in densities:
                for i in range(views.first, views.first + views.per_mesh):
                    v = real_cars.make_view(mesh_id, view, density, i)
                    scores = {
                        m: asdict(real_cars.score(shown_prediction(completer, m, v, views, i), v))
                        for m in REAL_METHODS
                    }
                    ideal = real_cars.ideal_exterior(v, completer.config.detail)
                    scores[IDEAL] = (
                        asdict(real_cars.score(ideal, v))
                        if ideal is not None
                        else dict.fromkeys(scores[REAL_METHODS[0]], math.nan)
                    )
                    raw = dict(
                        zip(
                            ("length_error", "width_error", "centre_error"),
                            real_cars.footprint_errors(v.partial, v),
                            strict=True,
                        )
                    )
                    b = int(np.searchsorted(OCCLUSION_BINS, v.occlusion, side="right")) - 1
                    b = min(max(b, 0), len(OCCLUSION_BINS) - 2)
                    spanned, worse = spanned_extents(raw, scores["symmetric"])
                    made_worse = tuple(
                        WorseExtent(
                            mesh_id, view, density, i, e, raw[f"{e}_error"], scores["symmetric"][f"{e}_error"]
                        )
                        for e in worse
                    )
                    scored = _Scored(scores, raw, len(spanned), made_worse)
                    groups.setdefault((view, density, b), []).append(scored)
    rows = []
    for (view, density, b), items in sorted(groups.items()):
        # a view with nothing of its exterior hidden has no exterior errors (NaN): left out
        mean = {m: {k: _mean([i.scores[m][k] for i in items]) for k in items[0].scores[m]} for m in REAL_ROWS}
        raw = {k: float(np.mean([i.raw[k] for i in items])) for k in items[0].raw}
        rows.append(
            RealRow(
                view,
                density,
                f"{OCCLUSION_BINS[b]}-{OCCLUSION_BINS[b + 1]}",
                len(items),
                mean,
                raw,
                meshes,
                sum(i.spanned for i in items),
                tuple(w for i in items for w in i.worse),
                views,
            )
        )
    return rows


def real_totals(rows: Sequence[RealRow]) -> dict[tuple[str, int], RealRow]:
    """The groups of each (view, density) merged over occlusion bins, weighted by count (rows
    of one set of meshes)."""
    if len({r.meshes for r in rows}) > 1:
        raise ValueError("real_totals merges the rows of one set of meshes; got real and procedural")
    out = {}
    for key in sorted({(r.view, r.density) for r in rows}):
        part = [r for r in rows if (r.view, r.density) == key]
        n = sum(r.count for r in part)
        scores = {
            m: {k: sum(r.scores[m][k] * r.count for r in part) / n for k in part[0].scores[m]}
            for m in REAL_ROWS
        }
        raw = {k: sum(r.raw[k] * r.count for r in part) / n for k in part[0].raw}
        spanned, worse = sum(r.spanned for r in part), tuple(w for r in part for w in r.worse)
        first = part[0]
        out[key] = RealRow(key[0], key[1], "all", n, scores, raw, first.meshes, spanned, worse, first.views)
    return out


def accuracy(completer: Completer, vehicles: str, density: int, count: int) -> AccuracyRow:
    scores = {m: ([], []) for m in METHODS}
    for s in held_out_samples(vehicles, density, count):
        missing = s["complete"][~s["visible"]]
        for method in METHODS:
            e = errors(predict(completer, method, s["partial"].astype(np.float64)), missing, s["complete"])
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
        cell, reference, symmetric = [], [], []
        for i in range(repeats + 1):
            a = completer.complete(partial, sampler="cell_ifps")
            b = completer.complete(partial, sampler="ifps_reference")
            c = completer.complete(partial, sampler="cell_ifps", symmetric=True)
            if i:  # the first round warms up
                cell.append(a)
                reference.append(b)
                symmetric.append(c)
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
        median(symmetric, lambda r: r.t_total_ms),
    )


def run_completion_benchmark(
    *,
    weights=None,
    count: int = 16,
    sumo_count: int = 8,
    densities: Sequence[int] = DENSITIES,
    repeats: int = 15,
    real_densities: Sequence[int] = REAL_DENSITIES,
    real_per_mesh: int | RealViews = 2,
    procedural_per_body: int = 1,
    progress: Callable[[str], None] | None = None,
    real_meshes: Sequence[str] | None = None,
) -> tuple[list[AccuracyRow], list[RealRow], Latency]:
    """The benchmark (module docstring); real_per_mesh: the real-car views per mesh, view kind
    and density (0: none), or the RealViews to score; real_meshes: the real meshes' ids
    (real_car_rows' mesh_ids)."""
    completer = Completer.from_pretrained(weights)
    rows = []
    for vehicles, n in (("held-out", count), ("sumo-data", sumo_count)):
        for density in densities:
            if progress:
                progress(f"{vehicles} vehicles at {density} points")
            rows.append(accuracy(completer, vehicles, density, n))
    if progress:
        progress("real cars (and the procedural control group), self-occluded and behind occluders")
    real = []
    views = real_per_mesh if isinstance(real_per_mesh, RealViews) else RealViews(real_per_mesh)
    if views.per_mesh:
        real = real_car_rows(completer, real_densities, views, procedural_per_body, real_meshes)
    if progress:
        progress("latency at 10048 points on one core")
    return rows, real, latency(completer, repeats)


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


def real_checks(rows: Sequence[RealRow]) -> list[tuple[str, bool]]:
    """Issue 10's targets on the real-car views, per (view, density) over all bins."""
    out = []
    for (view, density), r in real_totals(rows).items():
        s, m = r.scores["symmetric"], r.scores["mirror"]
        out.append(
            (
                f"{view} {density}: symmetric beats mirror on both errors",
                s["pred_gt_cm2"] < m["pred_gt_cm2"] and s["gt_pred_cm2"] < m["gt_pred_cm2"],
            )
        )
        out.append(
            (
                f"{view} {density}: {s['outside']:.1%} of points > 10 cm outside the box (<= 5%)",
                s["outside"] <= 0.05,
            )
        )
        out.append(
            (
                f"{view} {density}: footprint never more than {100 * SPANNED_WORSE:.0f} cm worse than the "
                f"partial's where it spans the car ({r.spanned_worse} of the {r.spanned} lengths and widths "
                f"it spans within {100 * SPANNED:.0f} cm are)",
                r.spanned_worse == 0,
            )
        )
        if view != "self-occluded":
            ratio = max(
                s["length_error"] / max(r.raw["length_error"], 1e-9),
                s["width_error"] / max(r.raw["width_error"], 1e-9),
            )
            out.append(
                (
                    f"{view} {density}: footprint errors at most 0.4x the partial's ({ratio:.2f}x)",
                    ratio <= 0.4,
                )
            )
    return out


def format_real(rows: Sequence[RealRow], mesh_ids: Sequence[str] | None = None) -> list[str]:
    """The real-car table: per group, each method's errors and the footprint beside the raw one;
    then the same of the procedural control group, where the rows hold one. mesh_ids: the real
    meshes scored, where they are not the ones available here (real_car_rows' mesh_ids)."""
    real = [r for r in rows if r.meshes == "real"]
    procedural = [r for r in rows if r.meshes == "procedural"]
    title = "Real cars (experiments.real_cars)" if mesh_ids is None else f"Real cars ({', '.join(mesh_ids)})"
    lines = _format_views(real, title, "Real-car targets") if real else []
    if procedural:
        lines += _format_views(
            procedural,
            "Held-out procedural cars in the same views, the control group (real_cars.procedural_mesh_ids)",
            "The same targets on the control group",
        )
    return lines


def _format_views(rows: Sequence[RealRow], title: str, targets: str) -> list[str]:
    lines = [
        f"{title}: Pred->GT / GT->Pred cm^2, the same against the hidden "
        "exterior alone, CD-L1 cm, F-score, share > 10 cm outside the box, footprint length / width / "
        f"centre error m (partial + prediction); {rows[0].views.describe()}",
        "",
        "| view | n | occlusion | count | method | Pred->GT | GT->Pred | exterior P->G / G->P | CD-L1 | F "
        "| outside | footprint L / W / C |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    totals = real_totals(rows)
    for r in [*rows, *totals.values()]:
        for m in REAL_ROWS:
            s = r.scores[m]
            lines.append(
                f"| {r.view} | {r.density} | {r.occlusion} | {r.count} | {m} | {s['pred_gt_cm2']:.0f} | "
                f"{s['gt_pred_cm2']:.0f} | {s['pred_gt_exterior_cm2']:.0f} / "
                f"{s['gt_pred_exterior_cm2']:.0f} | "
                f"{s['cd_l1_cm']:.1f} | {s['fscore']:.2f} | {s['outside']:.1%} | "
                f"{s['length_error']:.2f} / {s['width_error']:.2f} / {s['centre_error']:.2f} |"
            )
        raw = r.raw
        lines.append(
            f"| {r.view} | {r.density} | {r.occlusion} | {r.count} | raw partial | | | | | | | "
            f"{raw['length_error']:.2f} / {raw['width_error']:.2f} / {raw['centre_error']:.2f} |"
        )
    lines += [
        "",
        f"GT->Pred of the default against {IDEAL} (the true hidden exterior itself), cm^2: the part "
        "of the whole truth's that the surfaces no ray reaches cost any completion of a scan",
    ]
    for (view, density), r in totals.items():
        s, ideal = r.scores["symmetric"], r.scores[IDEAL]
        lines.append(
            f"- {view} {density}: whole truth {s['gt_pred_cm2']:.0f} against {ideal['gt_pred_cm2']:.0f}, "
            f"exterior alone {s['gt_pred_exterior_cm2']:.0f} against {ideal['gt_pred_exterior_cm2']:.0f}"
        )
    lines += ["", f"{targets}:"]
    lines += [f"- {text}: {_verdict(ok)}" for text, ok in real_checks(rows)]
    worse = [w for r in totals.values() for w in r.worse]
    if worse:
        lines += [
            "",
            f"The spanned extents the default completion makes more than {100 * SPANNED_WORSE:.0f} cm "
            "worse (raw partial -> completed footprint error; the view: real_cars.make_view(mesh, kind, "
            "n, index)):",
        ]
        lines += [f"- {w.describe()}" for w in worse]
    return ["", *lines]


def format_report(
    rows: Sequence[AccuracyRow],
    lat: Latency,
    real: Sequence[RealRow] = (),
    real_meshes: Sequence[str] | None = None,
) -> str:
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
    lines += format_real(real, real_meshes)
    lines += [
        "",
        f"Latency, one vehicle of {lat.n} points, one core (median): Cell-IFPS {lat.cell_ms:.2f} ms "
        f"(t1 {lat.cell_t1_ms:.2f} + t2 {lat.cell_t2_ms:.2f}), PF-Net's sampler {lat.reference_ms:.1f} ms: "
        f"{lat.ratio:.1f}x (target >= {LATENCY_RATIO:.0f}x: {_verdict(lat.ratio >= LATENCY_RATIO)}; "
        f"<= {LATENCY_MS:.0f} ms: {_verdict(lat.cell_ms <= LATENCY_MS)})",
        f"The default completion (symmetric: the same, fused with the mirror): {lat.symmetric_ms:.2f} ms "
        f"(target <= {LATENCY_MS:.0f} ms: {_verdict(lat.symmetric_ms <= LATENCY_MS)})",
        f"complete_batch of {lat.batch_size} vehicles (2048 points each), one core: "
        f"{lat.vehicles_per_s:.0f} vehicles/s",
    ]
    return "\n".join(lines)
