"""Rerun recordings of a study: scenes, scans, each target's clouds, and the errors against density.

World z up, metres. Entity paths, for situation S (the timeline "density" orders a target's
densities; "frame" holds the scenario's frame index of the target data):
  S/road                   LineStrips3D: lane centres (static)
  S/vehicles               Boxes3D: every actor's box (static)
  S/vehicles/labels        Points3D: one label per actor, above its roof
  S/vehicles/<id>/mesh     Mesh3D: the actor's mesh at its pose
  S/scan                   Points3D: the ego's revolution, coloured by the actor hit
  S/targets/<id>           Transform3D: the target's vehicle frame in the world (static)
  S/targets/<id>/partial   Points3D: the partial cloud, vehicle frame, per density
  S/targets/<id>/ground_truth: the complete surface (static); .../missing: the hidden part
  S/targets/<id>/predicted/<method>: each method's missing region, in the method's colour
  S/metrics/<id>/<method>/pred_gt, .../gt_pred: Scalars (normalised units x 1000)
Over the whole study, written by results():
  errors/pred_gt/<method>, errors/gt_pred/<method>: the mean over targets, per density
  errors/pred_gt/paper_<algorithm>, ...: the paper's Table 2, for comparison
  report/table2, report/clearance: TextDocument (markdown) of the report's tables
and the blueprint of experiments.recording_layout, so the viewer opens on a layout made for it.
"""

from __future__ import annotations

import colorsys
import functools
from dataclasses import replace
from pathlib import Path

import numpy as np

from experiments.method_colours import method_rgb
from experiments.recording_layout import ERRORS, SituationLayout, eye_on, study_blueprint

GROUND_GREY = (95, 95, 95)  # dimmer than the vehicles' returns, which are what a user looks for
MISS_COLOUR = (40, 40, 40)
LABEL_CLEARANCE = 0.8  # m above the roof, so that neighbouring labels do not sit on the boxes
PAPER_GREY = (160, 160, 160)


def _colour(i: int) -> tuple[int, int, int]:
    r, g, b = colorsys.hsv_to_rgb((0.13 + 0.61803 * i) % 1.0, 0.75, 0.95)
    return int(255 * r), int(255 * g), int(255 * b)


def _path(part: str) -> str:
    import rerun as rr

    return rr.escape_entity_path_part(part)


class Recorder:
    """Writes one .rrd file: scene() once per situation, target() for each target's clouds,
    results() once with every row, then close()."""

    def __init__(self, path: str | Path) -> None:
        import rerun as rr

        self._rr = rr
        self.path = Path(path)
        self.stream = rr.RecordingStream("occbench")
        self.stream.save(str(self.path))
        self.stream.log("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        self._frame: dict[str, int] = {}
        self._layouts: dict[str, SituationLayout] = {}
        self._methods: list[str] = []
        # the targets' clouds and errors, held until results() has written the study's errors
        # and tables: a viewer streams a file in order, and the plots should not come last
        self._pending: list[tuple[int, int, str, object]] = []

    def close(self) -> None:
        self._write_pending()
        self.stream.flush()
        self.stream.disconnect()

    def _later(self, situation: str, density: int, path: str, archetype) -> None:
        self._pending.append((self._frame[situation], density, path, archetype))

    def _write_pending(self) -> None:
        for frame, density, path, archetype in self._pending:
            self.stream.set_time("frame", sequence=frame)
            self.stream.set_time("density", sequence=density)
            self.stream.log(path, archetype)
        self._pending.clear()

    def scene(self, situation: str, scenario, frame_index: int, revolution) -> None:
        """The situation's studied frame, static: the road, every vehicle (box, label, mesh)
        and the scan coloured by the actor each ray hit."""
        root = _path(situation)
        self._frame[situation] = frame_index
        frame = scenario.frames[frame_index]
        lanes = [
            np.column_stack([np.asarray(lane.centre), np.zeros(len(lane.centre))])
            for lane in scenario.road.lanes
        ]
        self.stream.log(f"{root}/road", self._rr.LineStrips3D(lanes, colors=[(200, 200, 200)]), static=True)
        actors = (frame.ego, *frame.others)
        colours = {a.id: _colour(i) for i, a in enumerate(actors)}
        self._vehicles(root, actors, colours)
        self._scan(root, revolution, colours)
        eye, look = eye_on(frame)
        title = f"{situation}: frame {frame_index} (t = {frame.time:.1f} s)"
        self._layouts[situation] = SituationLayout(root, title, eye, look, ())

    def _vehicles(self, root: str, actors, colours: dict) -> None:
        """Each actor's box and roof label in world coordinates, and its mesh where it has one."""
        rr, rec = self._rr, self.stream
        rec.log(
            f"{root}/vehicles",
            rr.Boxes3D(
                centers=[(a.x, a.y, a.height / 2) for a in actors],
                half_sizes=[(a.length / 2, a.width / 2, a.height / 2) for a in actors],
                rotation_axis_angles=[rr.RotationAxisAngle(axis=(0, 0, 1), radians=a.yaw) for a in actors],
                colors=[colours[a.id] for a in actors],
            ),
            static=True,
        )
        rec.log(
            f"{root}/vehicles/labels",
            rr.Points3D(
                [(a.x, a.y, a.height + LABEL_CLEARANCE) for a in actors],
                labels=[a.id for a in actors],
                colors=[colours[a.id] for a in actors],
                radii=0.05,
                show_labels=True,
            ),
            static=True,
        )
        from scene.vehicles import resolve_mesh

        for a in actors:
            if not a.mesh_id:
                continue
            mesh = resolve_mesh(a.mesh_id)
            rec.log(
                f"{root}/vehicles/{_path(a.id)}/mesh",
                rr.Mesh3D(
                    vertex_positions=a.to_world(mesh.vertices),
                    triangle_indices=mesh.faces,
                    albedo_factor=(*colours[a.id], 120),
                ),
                static=True,
            )

    def _scan(self, root: str, revolution, colours: dict) -> None:
        """The revolution's hits in world coordinates, in the colour of what each ray hit."""
        hit = np.isfinite(revolution.range)
        scan_colours = np.array(
            [
                colours.get(lab, GROUND_GREY if lab == "ground" else MISS_COLOUR)
                for lab in revolution.label[hit]
            ],
            dtype=np.uint8,
        )
        self.stream.log(
            f"{root}/scan",
            self._rr.Points3D(revolution.points_world[hit], colors=scan_colours, radii=0.02),
            static=True,
        )

    def target(
        self, situation: str, actor, density: int, clouds, predictions: dict, rows: list[dict]
    ) -> None:
        """One target at one density: its clouds (vehicle frame, metres) and its errors."""
        rr, rec = self._rr, self.stream
        root = f"{_path(situation)}/targets/{_path(actor.id)}"
        layout = self._layouts[situation]
        first = root not in dict(layout.targets)
        if first:
            rec.log(
                root,
                rr.Transform3D(
                    translation=(actor.x, actor.y, 0.0),
                    rotation=rr.RotationAxisAngle(axis=(0, 0, 1), radians=actor.yaw),
                ),
                static=True,
            )
            targets = (*layout.targets, (root, f"{situation}/{actor.id}"))
            self._layouts[situation] = replace(layout, targets=targets)
        later = functools.partial(self._later, situation, density)
        later(f"{root}/partial", rr.Points3D(clouds.partial, colors=[(255, 255, 255)], radii=0.02))
        if first:  # the complete surface is the same at every density: logged once
            rec.log(
                f"{root}/ground_truth",
                rr.Points3D(clouds.complete, colors=[(90, 200, 90)], radii=0.01),
                static=True,
            )
        # the true hidden part faint and thin, so that a prediction drawn over it stays visible
        later(f"{root}/missing", rr.Points3D(clouds.missing, colors=[(60, 140, 255, 110)], radii=0.01))
        for method, points in predictions.items():
            if method not in self._methods:
                self._methods.append(method)
            later(
                f"{root}/predicted/{_path(method)}",
                rr.Points3D(points, colors=[method_rgb(method)], radii=0.03),
            )
        for row in rows:
            if row["method"] == "ground_truth":
                continue
            base = f"{_path(situation)}/metrics/{_path(actor.id)}/{_path(row['method'])}"
            later(f"{base}/pred_gt", rr.Scalars(1e3 * row["pred_gt"]))
            later(f"{base}/gt_pred", rr.Scalars(1e3 * row["gt_pred"]))

    def results(self, rows: list[dict]) -> None:
        """The study's errors against density, its tables as text, and the blueprint."""
        import pandas as pd

        from experiments.paper_figures import TABLE2
        from experiments.report import (
            clearance_table,
            errors_by_density,
            markdown_table,
            table2,
            with_targets,
        )

        rr, rec = self._rr, self.stream
        rec.reset_time()
        if rows:
            frame = with_targets(pd.DataFrame(rows))
            means = errors_by_density(frame)
            for key, _ in ERRORS:
                for method in means.index.unique("method"):
                    self._series(f"errors/{key}/{_path(method)}", method, method_rgb(method))
                    for density, value in means.loc[method, key].items():
                        rec.set_time("density", sequence=int(density))
                        rec.log(f"errors/{key}/{_path(method)}", rr.Scalars(value))
                for algorithm in ("original", "improved"):
                    path = f"errors/{key}/paper_{algorithm}"
                    self._series(path, f"paper {algorithm}", PAPER_GREY)
                    for density, paper in TABLE2.items():
                        rec.set_time("density", sequence=int(density))
                        rec.log(path, rr.Scalars(paper[algorithm][0 if key == "pred_gt" else 1]))
            texts = {
                "report/table2": "## Table 2: Pred->GT / GT->Pred (normalised units x 1000)\n\n"
                + markdown_table(table2(frame)),
                "report/clearance": "## Collision clearance by density\n\n"
                + markdown_table(clearance_table(frame)),
            }
            for path, text in texts.items():
                rec.log(path, rr.TextDocument(text, media_type=rr.MediaType.MARKDOWN), static=True)
        densities = sorted({int(row["density"]) for row in rows})
        rec.send_blueprint(study_blueprint(list(self._layouts.values()), self._methods, densities))
        rec.reset_time()
        self._write_pending()

    def _series(self, path: str, name: str, colour: tuple[int, int, int]) -> None:
        rr = self._rr
        self.stream.log(path, rr.SeriesLines(colors=[colour], names=[name], widths=[2.0]), static=True)
        self.stream.log(path, rr.SeriesPoints(colors=[colour], names=[name], marker_sizes=[4.0]), static=True)
